"""The options every study command shares, declared once, and the one way a study command ends.

- :func:`execution_options` and :func:`with_runner`: where and how the runs of a study execute
  (``--store``, ``--jobs``, limits), collected into one :class:`~cavitybench.studies.base.Runner`;
- :func:`scene_options` and :func:`scene_fields`: the study's scene beyond Ra, from the options
  and a scene file;
- :func:`out_option`, :func:`name_option`, :func:`name_from_options`: where reports go, and
  under which name;
- :func:`run_and_write`: run a study, print its answer, write its report.
"""

from __future__ import annotations

import functools
import hashlib
import re
from dataclasses import fields
from pathlib import Path

import click

from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S
from cavitybench.api.scene import HORIZONTAL_WALLS, Scene, load_scene
from cavitybench.base.errors import InputError
from cavitybench.base.paths import writable_directory
from cavitybench.cli.grammar import parse_number, parse_numbers
from cavitybench.cli.options import (ALLOW_LARGE_HELP, CHECKPOINT_HELP, DEFAULT_OUT, DEFAULT_STORE,
                                     DIRECTORY, ESTIMATE_HELP, given)
from cavitybench.report.model import write_report
from cavitybench.studies.base import AutoName, Runner, run_study
from cavitybench.studies.scenes import STUDY_FIELDS


def execution_options(f, jobs=1):
    """--jobs, --executor, --scheduler, --hard-timeout, --time-budget, --force, --store,
    --allow-large, --checkpoint-every, --estimate. ``jobs``: the default of --jobs, a number
    or :func:`~cavitybench.api.cost.machine_cores` (a study whose answer is no timing)."""
    f = click.option("--estimate/--no-estimate", default=True, show_default=True,
                     help=ESTIMATE_HELP)(f)
    f = click.option("--checkpoint-every", type=float, default=DEFAULT_INTERVAL_S,
                     show_default=True, help=CHECKPOINT_HELP)(f)
    f = click.option("--allow-large", is_flag=True, help=ALLOW_LARGE_HELP)(f)
    f = click.option("--force", is_flag=True, help="Rerun cases the store already has.")(f)
    f = click.option("--time-budget", type=float, default=None,
                     help="Seconds each run may take (cooperative: status timeout with the "
                          "state reached).")(f)
    f = click.option("--memory-limit", type=float, default=None,
                     help="Address-space cap of each run's child process in MB (a MemoryError "
                          "is a recorded row).")(f)
    f = click.option("--hard-timeout", type=float, default=None,
                     help="Seconds after which a run's child process is terminated, then "
                          "killed (recorded as a timeout row).")(f)
    f = click.option("--scheduler", default=None,
                     help="Dask scheduler address for --executor dask.")(f)
    f = click.option("--executor", type=click.Choice(["local", "dask"]), default="local",
                     show_default=True, help="Where runs execute.")(f)
    f = click.option("--jobs", type=int, default=jobs,
                     show_default="this machine's cores" if callable(jobs) else True,
                     help="Runs at once (local executor; together they hold at most the "
                          "machine's memory by their cost models). Timings under parallel "
                          "load are not comparable to serial ones.")(f)
    f = click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
                     show_default=True, help="Result store (finished runs are reused).")(f)
    return f


def with_runner(f=None, *, jobs=1):
    """Collect the execution options into one ``runner`` argument (a study Runner);
    ``@with_runner(jobs=machine_cores)`` sets the default of --jobs."""
    if f is None:
        return functools.partial(with_runner, jobs=jobs)

    @functools.wraps(f)
    def wrapper(*args, **kw):
        runner = Runner(**{fl.name: kw.pop(fl.name) for fl in fields(Runner)})
        return f(*args, runner=runner, **kw)
    return execution_options(wrapper, jobs)


def scene_options(f):
    """--scene, --pr, --aspect, --walls: the study's scene beyond Ra (the literature's scene by
    default): a scene file (or preset) gives the base, the options given override it."""
    f = click.option("--walls", "walls", type=click.Choice(list(HORIZONTAL_WALLS)),
                     default="adiabatic", show_default=True,
                     help="Horizontal walls: adiabatic or perfectly conducting.")(f)
    f = click.option("--aspect", "aspect_text", default="1", show_default=True,
                     help="Height over width of the cavity.")(f)
    f = click.option("--pr", "pr_text", default="0.71", show_default=True,
                     help="Prandtl number.")(f)
    f = click.option("--scene", "scene_spec", default=None,
                     help="A scene file (TOML) or preset whose Pr, aspect ratio and walls the "
                          "study takes (and its Ra where --ra is not given); --pr, --aspect, "
                          "--walls given as well override it.")(f)
    return f


def study_base(scene_spec: str | None) -> dict:
    """The fields :data:`STUDY_FIELDS` of a study's base scene file, checked: a scene file
    whose mode, outputs or steady-state tolerance differ from a study's (steady, the
    defaults) is refused, since a study sets those itself. Empty without a file."""
    if scene_spec is None:
        return {}
    scene = load_scene(scene_spec)
    default = Scene()
    for key in ("mode", "outputs", "steady_tol"):
        if getattr(scene, key) != getattr(default, key):
            raise InputError(f"--scene {scene_spec}: {key}", getattr(scene, key),
                             f"{getattr(default, key)!r} (a study sets Ra, Pr, the aspect "
                             "ratio and the walls of its scenes; run a scene with other "
                             "settings with `cavitybench run`)")
    return scene.to_dict()


def scene_fields(pr_text: str, aspect_text: str, walls: str,
                 scene_spec: str | None = None) -> dict:
    """The scene fields of :func:`scene_options`, parsed (Scene checks their ranges): the
    scene file's, overridden by the options given on the command line."""
    base = study_base(scene_spec)
    out = {k: v for k, v in base.items() if k in STUDY_FIELDS}
    values = {"pr": ("pr_text", lambda: parse_number(pr_text, "--pr")),
              "aspect": ("aspect_text", lambda: parse_number(aspect_text, "--aspect")),
              "horizontal_walls": ("walls", lambda: walls)}
    for key, (param, value) in values.items():
        if scene_spec is None or given(param):
            out[key] = value()
    return out


def study_ra(ra_text: str, scene_spec: str | None) -> float:
    """The one Ra of a study: ``--ra`` where given on the command line or without a scene
    file, else the scene file's."""
    if scene_spec is None or given("ra_text"):
        return parse_number(ra_text, "--ra", 0)
    return float(study_base(scene_spec)["ra"])


def scene_ras(ra_text: str | None, scene_spec: str | None, default: list, field="--ra",
              param="ra_text"):
    """The Ra list of a study: ``--ra`` (the option of parameter ``param``) where given, or
    where there is no scene file; else the scene file's Ra, else ``default``."""
    if ra_text is not None and (scene_spec is None or given(param)):
        return parse_numbers(ra_text, field, 0)
    if scene_spec is not None:
        return [float(study_base(scene_spec)["ra"])]
    return list(default)


def out_option(f):
    return click.option("--out", type=DIRECTORY, default=DEFAULT_OUT,
                        show_default=True, help="Where the report files go.")(f)


def name_option(f):
    return click.option("--name", default=None,
                        help="Name of the stored study and its report files (default: from "
                             "the study's kind and parameters).")(f)


def name_from_options(kind: str, options: tuple) -> str | None:
    """The name of a study whose command was given some of ``options`` (parameter names)
    explicitly: ``kind`` and each given option's name and value, file-safe (``sweep-ra-1e3-1e5-
    3-log-solvers-fd``); None when every one took its default (the study's plain name). A name
    longer than :data:`MAX_AUTO_NAME` is the kind and 8 hex digits of its hash. It is an
    :class:`~cavitybench.studies.base.AutoName`: a default, never a name the user chose."""
    ctx = click.get_current_context()
    parts = [kind]
    for name in options:
        if given(name):
            value = ctx.params[name]
            text = ",".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
            label = next(o for p in ctx.command.params if p.name == name
                         for o in p.opts).lstrip("-")
            parts += [label, re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-.")]
    if len(parts) == 1:
        return None
    full = "-".join(p for p in parts if p)
    if len(full) > MAX_AUTO_NAME:  # short beats complete: the report's header has it all
        full = f"{kind}-{hashlib.sha256(full.encode()).hexdigest()[:8]}"
    return AutoName(full)


#: The longest automatic study name spelled out; a longer one becomes the kind and a digest.
MAX_AUTO_NAME = 48


def run_and_write(study, runner, out: str, name: str | None = None, lines=None,
                  say_where: bool = True) -> None:
    """Run a study, print its answer, write its report and say where (unless
    ``say_where`` is False: a JSON answer is all its output). ``out`` and ``name`` are
    checked before any run. ``lines(record, report, store)`` gives what to print, the study's
    own :meth:`~cavitybench.studies.base.Study.summary` by default."""
    writable_directory(out, "--out")
    record, report = run_study(study, runner, name)
    md, html = write_report(report, Path(out), record.stem)
    for line in (lines or study.summary)(record, report, runner.result_store()):
        click.echo(line)
    if say_where:
        click.echo(f"wrote {md} and {html}")
