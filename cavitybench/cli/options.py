"""What every command shares: the path types, the default folders, the help texts used twice,
and :func:`given`, the one test of whether the user typed an option. The options of the
studies are in :mod:`.study_options`."""

from __future__ import annotations

import click

#: The path types of the options, made once: click.Path looks its name up in gettext's
#: catalogues when it is made (a dozen stat calls each), and most commands take a path.
DIRECTORY = click.Path(file_okay=False)
FILE = click.Path(dir_okay=False)

DEFAULT_STORE = "results"
#: Reports go beside the default store (git-ignored), so that running the main job in a clone
#: leaves the committed example reports in reports/ as they are.
DEFAULT_OUT = "results/reports"

ALLOW_LARGE_HELP = ("Run a case even when its solver's cost model estimates more memory than "
                    "this machine has (refused otherwise, before any run).")

CHECKPOINT_HELP = ("Seconds of wall time between the saved states of a marching run "
                   "(Lagrangian ISPH, grid ISPH marching): a run killed or timed out resumes "
                   "from its last one when run again, with the same result.")

ESTIMATE_HELP = ("Give every steady run the discretisation error of each value, from a companion "
                 "run with h doubled and, for a deterministic solver, one with h x 4 that "
                 "checks the order (stored runs of their own; 8-28 % more time in the "
                 "estimate benchmark at Ra = 1e3 to 1e6, 14-23 % for Lagrangian ISPH at "
                 "Ra = 1e6, whose companions start there from the run's fields: README).")


def given(param: str) -> bool:
    """Whether the option whose parameter is ``param`` was typed on the command line, as
    opposed to taking its default. Outside a command (a call from Python) every value counts
    as given."""
    ctx = click.get_current_context(silent=True)
    return ctx is None or ctx.get_parameter_source(param) is \
        click.core.ParameterSource.COMMANDLINE
