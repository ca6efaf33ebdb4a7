"""The ``cavitybench`` group and its entry point.

Each command lives in the module that :data:`COMMANDS` names and is imported when it is
invoked, so that a small run loads neither the studies nor the report machinery. Bad input
(any :class:`~cavitybench.base.errors.InputError`) is reported in one line naming the field,
the value and what is allowed, with exit code 2 and no traceback; click's own usage errors
exit with 2 as well.
"""

from __future__ import annotations

import errno
import importlib
import os
import signal
import sys
import threading
from pathlib import Path

import click

from cavitybench.base.errors import InputError
from cavitybench.cli.options import FILE
from cavitybench.harness.startup import defer_unused_numpy_submodules, freeze_at_exit
from cavitybench.plugins import registry

#: Command -> "module:attribute", in the order ``--help`` lists them.
COMMANDS = {
    "compare": "cavitybench.cli.studies:compare_cmd",
    "coverage": "cavitybench.cli.studies:coverage_cmd",
    "cycle": "cavitybench.cli.studies:cycle_cmd",
    "dashboard": "cavitybench.cli.render:dashboard_cmd",
    "export": "cavitybench.cli.render:export_cmd",
    "hopf": "cavitybench.cli.studies:hopf_cmd",
    "onset": "cavitybench.cli.studies:onset_cmd",
    "plan": "cavitybench.cli.studies:plan_cmd",
    "reference": "cavitybench.cli.studies:reference_cmd",
    "refine": "cavitybench.cli.studies:refine_cmd",
    "report": "cavitybench.cli.render:report_cmd",
    "run": "cavitybench.cli.run:run_cmd",
    "solvers": "cavitybench.cli.run:solvers_cmd",
    "stability": "cavitybench.cli.studies:stability_cmd",
    "sweep": "cavitybench.cli.studies:sweep_cmd",
    "tradeoff": "cavitybench.cli.studies:tradeoff_cmd",
    "transient": "cavitybench.cli.studies:transient_cmd",
}


class LazyGroup(click.Group):
    """A group whose commands are imported from :data:`COMMANDS` when first asked for."""

    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in self.commands and name in COMMANDS:
            module, attr = COMMANDS[name].split(":")
            self.add_command(getattr(importlib.import_module(module), attr), name)
        return self.commands.get(name)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cavitybench")
@click.option("--solvers-file", type=FILE, default=None,
              help="A TOML file registering external programs as solvers (the command "
                   "protocol; also the environment variable CAVITYBENCH_SOLVERS_FILE). Never "
                   "read from the current folder unless named.")
def cli(solvers_file):
    """Benchmark solvers for the differentially heated square cavity."""
    if solvers_file is not None:
        # a solvers file is read only when one is named
        from cavitybench.plugins.command import SOLVERS_FILE_ENV, load_solvers_file

        load_solvers_file(solvers_file)  # a bad file is an input error before any work
        # the runs' child processes read the same file
        os.environ[SOLVERS_FILE_ENV] = str(Path(solvers_file).resolve())
        registry.forget_loaded()


#: Exit code of a command that stopped because the disk (or the user's quota) is full.
EXIT_DISK_FULL = 5

#: Errors of a full disk or quota: one line naming the file, nothing written half.
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)


def _terminated(signum, frame):
    """SIGTERM ends a command as Ctrl-C does (its runs stop and save, nothing is written
    half), with the exit code of SIGTERM."""
    global _signal_exit
    _signal_exit = 128 + signum
    raise KeyboardInterrupt


_signal_exit = 130


def main(argv=None):
    """Entry point: InputError -> one line on stderr, exit code 2; a full disk -> one line,
    exit code :data:`EXIT_DISK_FULL`; Ctrl-C and SIGTERM -> the runs stopped, 130 and 143."""
    defer_unused_numpy_submodules()
    freeze_at_exit()
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminated)
    try:
        code = cli.main(args=argv, prog_name="cavitybench", standalone_mode=False)
        if isinstance(code, int) and code:  # click returns an Exit's code without standalone
            sys.exit(code)
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except OSError as exc:
        if exc.errno not in DISK_FULL:
            raise
        click.echo(f"error: {exc.strerror} writing {exc.filename or 'a file'}; nothing was "
                   "written half, and finished runs are kept: free space and repeat the "
                   "command", err=True)
        sys.exit(EXIT_DISK_FULL)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(_signal_exit)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":  # pragma: no cover
    main()
