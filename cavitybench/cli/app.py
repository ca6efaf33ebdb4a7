"""The command line: ``cavitybench compare | report | run | solvers | refine | sweep | ...``.

Every study command is parse, run, render: its options go through the one grammar
(:mod:`cavitybench.cli.grammar`) into a study (:mod:`cavitybench.studies.base`), which runs and renders
exactly as it would from Python. Bad input (any :class:`~cavitybench.base.errors.InputError`) is
reported in one line naming the field, the value and what is allowed, with exit code 2 and no
traceback; click's own usage errors exit with 2 as well.
"""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path

import click

from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S
from cavitybench.base.errors import InputError
from cavitybench.cli.grammar import (ResolutionSpec, parse_number, parse_numbers, parse_options,
                                     parse_solvers)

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


def execution_options(f):
    """--jobs, --executor, --scheduler, --hard-timeout, --time-budget, --force, --store,
    --allow-large, --checkpoint-every."""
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
    f = click.option("--jobs", type=int, default=1, show_default=True,
                     help="Runs at once (local executor). Timings under parallel load are "
                          "not comparable to serial ones.")(f)
    f = click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
                     show_default=True, help="Result store (finished runs are reused).")(f)
    return f


def with_runner(f):
    """Collect the execution options into one ``runner`` argument (a study Runner)."""
    from dataclasses import fields

    @functools.wraps(f)
    def wrapper(*args, **kw):
        from cavitybench.studies.base import Runner

        runner = Runner(**{fl.name: kw.pop(fl.name) for fl in fields(Runner)})
        return f(*args, runner=runner, **kw)
    return execution_options(wrapper)


def scene_options(f):
    """--scene, --pr, --aspect, --walls: the study's scene beyond Ra (the literature's scene by
    default): a scene file (or preset) gives the base, the options given override it."""
    f = click.option("--walls", "walls", type=click.Choice(["adiabatic", "conducting"]),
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


def scene_fields(pr_text: str, aspect_text: str, walls: str,
                 scene_spec: str | None = None) -> dict:
    """The scene fields of :func:`scene_options`, parsed (Scene checks their ranges): the
    scene file's (:data:`STUDY_FIELDS`), overridden by the options given on the command line.
    A scene file whose mode, outputs or steady-state tolerance differ from a study's (steady,
    the defaults) is refused: a study sets those itself."""
    from cavitybench.studies.reference import STUDY_FIELDS

    given = {"pr": ("pr_text", lambda: parse_number(pr_text, "--pr")),
             "aspect": ("aspect_text", lambda: parse_number(aspect_text, "--aspect")),
             "horizontal_walls": ("walls", lambda: walls)}
    fields = {}
    if scene_spec is not None:
        fields = {k: v for k, v in _study_base(scene_spec).items() if k in STUDY_FIELDS}
    ctx = click.get_current_context(silent=True)
    for key, (param, value) in given.items():
        explicit = ctx is None or ctx.get_parameter_source(param) is \
            click.core.ParameterSource.COMMANDLINE
        if scene_spec is None or explicit:
            fields[key] = value()
    return fields


def _study_base(scene_spec: str) -> dict:
    """The key fields of a study's base scene file, checked (:func:`scene_fields`)."""
    from cavitybench.api.scene import Scene, load_scene

    scene = load_scene(scene_spec)
    default = Scene()
    for key in ("mode", "outputs", "steady_tol"):
        if getattr(scene, key) != getattr(default, key):
            raise InputError(f"--scene {scene_spec}: {key}", getattr(scene, key),
                             f"{getattr(default, key)!r} (a study sets Ra, Pr, the aspect "
                             "ratio and the walls of its scenes; run a scene with other "
                             "settings with `cavitybench run`)")
    return scene.to_dict()


def _study_ra(ra_text: str, scene_spec: str | None) -> float:
    """The one Ra of a study: ``--ra`` where given on the command line or without a scene
    file, else the scene file's."""
    ctx = click.get_current_context()
    if scene_spec is None or ctx.get_parameter_source("ra_text") is \
            click.core.ParameterSource.COMMANDLINE:
        return parse_number(ra_text, "--ra", 0)
    return float(_study_base(scene_spec)["ra"])


def scene_ras(ra_text: str | None, scene_spec: str | None, default: list, field="--ra"):
    """The Ra list of a study: ``--ra`` where given, else the scene file's Ra, else
    ``default``."""
    if ra_text is not None:
        return parse_numbers(ra_text, field, 0)
    if scene_spec is not None:
        return [float(_study_base(scene_spec)["ra"])]
    return list(default)


def out_option(f):
    return click.option("--out", type=DIRECTORY, default=DEFAULT_OUT,
                        show_default=True, help="Where the report files go.")(f)


def name_from_options(kind: str, options: tuple) -> str | None:
    """The name of a study whose command was given some of ``options`` (parameter names)
    explicitly: ``kind`` and each given option's name and value, file-safe (``sweep-ra-1e3-1e5-
    3-log-solvers-fd``); None when every one took its default (the study's plain name). Long
    names are cut, with 8 hex digits of the full name's hash, to 100 characters."""
    import hashlib
    import re

    ctx = click.get_current_context()
    parts = [kind]
    for name in options:
        if ctx.get_parameter_source(name) is click.core.ParameterSource.COMMANDLINE:
            value = ctx.params[name]
            text = ",".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)
            label = next(o for p in ctx.command.params if p.name == name
                         for o in p.opts).lstrip("-")
            parts += [label, re.sub(r"[^A-Za-z0-9.]+", "-", text).strip("-.")]
    if len(parts) == 1:
        return None
    full = "-".join(p for p in parts if p)
    if len(full) > 100:
        full = full[:91].rstrip("-.") + "-" + hashlib.sha256(full.encode()).hexdigest()[:8]
    return full


def name_option(f):
    return click.option("--name", default=None,
                        help="Name of the stored study and its report files (default: from "
                             "the study's kind and parameters).")(f)


def run_and_write(study, runner, out: str, name: str | None = None) -> None:
    """Run a study, write its report and say where (``out`` and ``name`` checked before any
    run)."""
    from cavitybench.report.model import write_report
    from cavitybench.studies.base import run_study

    from cavitybench.base.paths import writable_directory

    writable_directory(out, "--out")
    record, report = run_study(study, runner, name)
    md, html = write_report(report, Path(out), record.stem)
    click.echo(f"wrote {md} and {html}")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cavitybench")
@click.option("--solvers-file", type=FILE, default=None,
              help="A TOML file registering external programs as solvers (the command "
                   "protocol; also the environment variable CAVITYBENCH_SOLVERS_FILE). Never "
                   "read from the current folder unless named.")
def cli(solvers_file):
    """Benchmark solvers for the differentially heated square cavity."""
    if solvers_file is not None:
        import os

        from cavitybench.plugins import registry
        from cavitybench.plugins.command import SOLVERS_FILE_ENV, load_solvers_file

        load_solvers_file(solvers_file)  # a bad file is an input error before any work
        # the runs' child processes read the same file
        os.environ[SOLVERS_FILE_ENV] = str(Path(solvers_file).resolve())
        registry.forget_loaded()


@cli.command("solvers")
@click.option("--json", "as_json", is_flag=True, help="Print the registry as JSON.")
def solvers_cmd(as_json):
    """List the registered solvers (available or not)."""
    from cavitybench.plugins import registry

    infos = [e.info() for e in registry.entries()]
    if as_json:
        click.echo(json.dumps(infos, indent=1))
        return
    for info in infos:
        if info["available"]:
            click.echo(f"{info['name']:<10} {info['description']}")
            default = ("chosen from the scene" if info.get("resolution_from_scene") else
                       f"default {info['default_resolution']}")
            click.echo(f"{'':<10} resolution: {info['resolution_meaning']} ({default}, "
                       f"minimum {info['min_resolution']}); "
                       f"modes {info['capabilities']['modes']}")
        else:
            click.echo(f"{info['name']:<10} UNAVAILABLE: {info['reason']}")


@cli.command("run")
@click.argument("scene")
@click.option("--solver", "solver_name", required=True, help="Registry name of the solver.")
@click.option("--resolution", type=str, default=None, help="Resolution (solver's default).")
@click.option("--option", "options", multiple=True, metavar="KEY=VALUE",
              help="Solver option (repeatable).")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--store", type=DIRECTORY, default=None,
              help="Result store to record the run in (and reuse it from).")
@click.option("--force", is_flag=True, help="Rerun even if the store has the run.")
@click.option("--allow-large", is_flag=True, help=ALLOW_LARGE_HELP)
@click.option("--checkpoint-every", type=float, default=DEFAULT_INTERVAL_S, show_default=True,
              help=CHECKPOINT_HELP + " With --store only.")
def run_cmd(scene, solver_name, resolution, options, as_json, store, force, allow_large,
            checkpoint_every):
    """Run one case: SCENE is a preset name or a TOML scene file. Exit code 3 when the run
    did not succeed (any status but converged); 2 stays bad input."""
    from cavitybench.harness.runner import Case, row_to_json, run_case
    from cavitybench.api.scene import load_scene
    from cavitybench.harness.store import ResultStore

    sc = load_scene(scene)
    res = ResolutionSpec.parse(resolution).single([solver_name])[solver_name]
    if not (0 < checkpoint_every < float("inf")):
        raise InputError("--checkpoint-every", checkpoint_every, "a finite number > 0 (seconds)")
    from cavitybench.api.cost import check_affordable

    case = Case(solver_name, sc, res, parse_options(options))
    check_affordable([case], allow_large)
    if store:
        import signal

        from cavitybench.api.checkpoint import terminate_gracefully
        from cavitybench.base.paths import writable_directory

        writable_directory(store, "--store")
        # Ctrl-C: a checkpointing march saves at the end of its step, then stops
        signal.signal(signal.SIGINT, terminate_gracefully)
    row, _, reused = run_case(case, ResultStore(store) if store else None, force=force,
                              checkpoint_every=checkpoint_every)
    out = row_to_json(row, store)
    if as_json:
        click.echo(json.dumps(out, indent=1))
    else:
        _print_run(out, sc, reused)
    if out["status"] != "converged":
        raise click.exceptions.Exit(RUN_FAILED)


#: Exit code of ``run`` when the run's status is not a success.
RUN_FAILED = 3


def _print_run(out: dict, sc, reused: bool) -> None:
    from cavitybench.base.formatting import fmt, ra_tag

    m = out["metrics"]
    click.echo(f"{out['solver']} at resolution {out['resolution']} on {sc.name} "
               f"(Ra = {ra_tag(sc.ra)}, Pr = {sc.pr:g}): {out['status']}"
               + (f" ({out['reason']})" if out["reason"] else "") + (" [reused]" if reused else ""))
    click.echo(f"  Nu hot {fmt(m['nu_hot_mean'], 6)}  cold {fmt(m['nu_cold_mean'], 6)}  "
               f"bar {fmt(m['nu_bar'], 6)}")
    click.echo(f"  Nu_max {fmt(m['nu_max'])} (y {fmt(m['nu_max_y'], 3)})  Nu_min "
               f"{fmt(m['nu_min'])} (y {fmt(m['nu_min_y'], 3)})")
    click.echo(f"  u_max {fmt(m['u_max'])} (y {fmt(m['u_max_y'], 3)})  v_max "
               f"{fmt(m['v_max'])} (x {fmt(m['v_max_x'], 3)})  |psi|mid {fmt(m['psi_mid'])}")
    t = out["timing"]
    click.echo(f"  time: setup {t['setup_s']:.3f} s, warm-up {t['warmup_s']:.3f} s, solve "
               f"{t['solve_s']:.3f} s; peak memory {fmt(out['peak_memory_mb'])} MB")


@cli.command("compare")
@click.option("--solvers", "solver_list", default=None,
              help="Comma-separated solver names (default: every available solver).")
@click.option("--ra", "ras", multiple=True, help="Rayleigh numbers (default 1e3,1e4,1e5,1e6).")
@click.option("--resolution", default=None,
              help="One value for all solvers or per solver: fd=81,fem=32.")
@click.option("--reference", default=None, help="Reference source overriding the primary table.")
@scene_options
@name_option
@out_option
@with_runner
def compare_cmd(solver_list, ras, resolution, reference, scene_spec, pr_text, aspect_text, walls,
                name, out, runner):
    """Run solvers over Ra and compare them with the literature (Table 1 style)."""
    from cavitybench.studies.compare import DEFAULT_RAS, CompareStudy, summary_lines
    from cavitybench.report.model import write_report
    from cavitybench.studies.base import run_study

    from cavitybench.base.paths import writable_directory

    writable_directory(out, "--out")
    solvers = parse_solvers(solver_list)
    study = CompareStudy(solvers, scene_ras(",".join(ras) if ras else None, scene_spec,
                                            DEFAULT_RAS),
                         ResolutionSpec.parse(resolution).single(solvers), reference,
                         scene=scene_fields(pr_text, aspect_text, walls, scene_spec))
    record, report = run_study(study, runner, name)
    md, html = write_report(report, Path(out), record.stem)
    for line in summary_lines(record, runner.result_store()):
        click.echo(line)
    click.echo(f"wrote {md} and {html}")


@cli.command("refine")
@click.option("--solver", "solver_name", required=True, help="Registry name of the solver.")
@click.option("--ra", "ra_text", default="1e5", show_default=True, help="Rayleigh number.")
@click.option("--resolutions", default=None,
              help="Resolutions, e.g. 41,81,161 (default: the solver's refinement ladder).")
@scene_options
@name_option
@out_option
@with_runner
def refine_cmd(solver_name, ra_text, resolutions, scene_spec, pr_text, aspect_text, walls, name,
               out, runner):
    """Grid refinement with observed orders, Richardson extrapolation and GCI."""
    from cavitybench.studies.refine import RefineStudy

    solver = parse_solvers(solver_name)[0]
    ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver], 3)[solver]
    run_and_write(RefineStudy(solver, _study_ra(ra_text, scene_spec), ladder,
                              scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@cli.command("sweep")
@click.option("--ra", "ra_text", default="1e3:1e6:log", show_default=True,
              help="Ra values: A:B:log (per decade), A:B:N:log, or a list.")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--resolution", default=None, help="One value or per solver: fd=81,fem=32.")
@click.option("--scene", "scene_spec", default=None,
              help="A scene file (TOML) or preset: the base Pr, aspect ratio and walls (and "
                   "its Ra where --ra is not given).")
@click.option("--pr", "pr_text", default=None,
              help="Prandtl numbers to sweep as well: a list (0.71,2,7) or a range (A:B:log).")
@click.option("--aspect", "aspect_text", default=None,
              help="Aspect ratios to sweep as well: a list or a range.")
@click.option("--walls", "walls_text", default=None,
              help="Horizontal walls to sweep as well: adiabatic,conducting.")
@name_option
@out_option
@with_runner
def sweep_cmd(ra_text, solver_list, resolution, scene_spec, pr_text, aspect_text, walls_text,
              name, out, runner):
    """Metrics over Ra (and Pr, aspect ratio, walls) per solver, references overlaid."""
    from cavitybench.studies.sweep import SweepStudy

    solvers = parse_solvers(solver_list)
    if name is None:  # a sweep with other parameters must not replace the default one
        name = name_from_options("sweep", ("ra_text", "solver_list", "resolution",
                                           "scene_spec", "pr_text", "aspect_text",
                                           "walls_text"))
    base = {}
    if scene_spec is not None:
        from cavitybench.studies.reference import STUDY_FIELDS

        base = {k: v for k, v in _study_base(scene_spec).items() if k in STUDY_FIELDS}
    vary = {}
    if pr_text is not None:
        vary["pr"] = parse_numbers(pr_text, "--pr", 0, exclusive=True)
    if aspect_text is not None:
        vary["aspect"] = parse_numbers(aspect_text, "--aspect", 0, exclusive=True)
    if walls_text is not None:
        walls = list(dict.fromkeys(w.strip() for w in walls_text.split(",") if w.strip()))
        for w in walls or [walls_text]:
            if w not in ("adiabatic", "conducting"):
                raise InputError("--walls", w, "a list drawn from ['adiabatic', 'conducting']")
        vary["horizontal_walls"] = walls
    ctx = click.get_current_context()
    explicit_ra = ctx.get_parameter_source("ra_text") is click.core.ParameterSource.COMMANDLINE
    ras = scene_ras(ra_text if explicit_ra or scene_spec is None else None, scene_spec, [])
    run_and_write(SweepStudy(solvers, ras, ResolutionSpec.parse(resolution).single(solvers),
                             base, vary), runner, out, name)


@cli.command("tradeoff")
@click.option("--ra", "ra_text", default="1e5,1e6", show_default=True, help="Ra values.")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--resolutions", default=None,
              help="Per solver ladders: fd=21/41/81,fem=8/16/32 (default: each ladder).")
@click.option("--repeats", type=int, default=1, show_default=True,
              help="Runs per case; the median wall time is used.")
@click.option("--cost", default="wall", show_default=True,
              help="Cost axis: wall (wall time) or cpu (whole-process CPU time, external "
                   "programs included).")
@scene_options
@name_option
@out_option
@with_runner
def tradeoff_cmd(ra_text, solver_list, resolutions, repeats, cost, scene_spec, pr_text,
                 aspect_text, walls, name, out, runner):
    """Error against wall time and memory: Pareto fronts, cost to reach 10/1/0.1/0.01 %."""
    from cavitybench.studies.tradeoff import TradeoffStudy

    solvers = parse_solvers(solver_list)
    ladders = ResolutionSpec.parse(resolutions, "--resolutions").ladders(solvers)
    if name is None:
        name = name_from_options("tradeoff", ("ra_text", "solver_list", "resolutions",
                                              "repeats", "cost", "scene_spec", "pr_text",
                                              "aspect_text", "walls"))
    explicit_ra = click.get_current_context().get_parameter_source("ra_text") is \
        click.core.ParameterSource.COMMANDLINE
    ras = scene_ras(ra_text if explicit_ra or scene_spec is None else None, scene_spec, [])
    run_and_write(TradeoffStudy(solvers, ras, {s: v for s, v in ladders.items() if v}, repeats,
                                cost, scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@cli.command("stability")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--x", "x_axis", type=click.Choice(["ra", "pr", "resolution", "time_step"]),
              default="ra", show_default=True, help="Map x axis.")
@click.option("--y", "y_axis", type=click.Choice(["ra", "pr", "resolution", "time_step"]),
              default="resolution", show_default=True, help="Map y axis.")
@click.option("--ra", "ra_text", default="1e3,1e4,1e5,1e6", show_default=True)
@click.option("--pr", "pr_text", default="0.71", show_default=True)
@click.option("--resolutions", default=None, help="Comma-separated (default: each solver's "
              "minimum and first ladder steps).")
@click.option("--time-step", "dt_text", default=None, help="Factors on each solver's time "
              "step (its time-step option: dt_safety, dt, rk_tolerance...): 0.5,1,2,4.")
@name_option
@out_option
@with_runner
def stability_cmd(solver_list, x_axis, y_axis, ra_text, pr_text, resolutions, dt_text, name,
                  out, runner):
    """Stability map: every cell stable / diverged / unsteady / timeout, never a hang."""
    from cavitybench.studies.stability import StabilityStudy

    ladder = ResolutionSpec.parse(resolutions, "--resolutions").every or None
    steps = parse_numbers(dt_text, "--time-step", 0, exclusive=True) if dt_text else None
    if name is None:
        name = name_from_options(f"stability-{x_axis}-{y_axis}",
                                 ("solver_list", "ra_text", "pr_text", "resolutions", "dt_text"))
    run_and_write(StabilityStudy(parse_solvers(solver_list), x_axis, y_axis,
                                 parse_numbers(ra_text, "--ra", 0),
                                 parse_numbers(pr_text, "--pr", 0, exclusive=True), ladder,
                                 steps, runner.hard_timeout), runner, out, name)


@cli.command("transient")
@click.option("--ra", "ra_text", default="1e4", show_default=True, help="Rayleigh number.")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--resolution", default=None, help="One value or per solver: fd=41,fem=16.")
@click.option("--t-end", type=float, default=0.3, show_default=True)
@click.option("--snapshots", default="auto", show_default=True,
              help="Times of the field snapshots (each its own run), or 'auto': the seed's "
                   "instants from each solver's history (before the first Nu peak, at it, at "
                   "the minimum after it, at the end).")
@click.option("--history-interval", type=float, default=0.002, show_default=True)
@name_option
@out_option
@with_runner
def transient_cmd(ra_text, solver_list, resolution, t_end, snapshots, history_interval, name,
                  out, runner):
    """Nu_m(t) on both walls, snapshots, time to steady, time-step check (seed Figs. 4-8)."""
    from cavitybench.studies.transient import TransientStudy

    solvers = parse_solvers(solver_list)
    times = None if snapshots.strip() == "auto" else parse_numbers(snapshots, "--snapshots")
    run_and_write(TransientStudy(solvers, parse_number(ra_text, "--ra", 0),
                                 ResolutionSpec.parse(resolution).single(solvers), t_end,
                                 history_interval, times), runner, out, name)


@cli.command("reference")
@click.option("--ra", "ra_text", default="1e5", show_default=True, help="Rayleigh number.")
@scene_options
@click.option("--solver", "solver_name", default=None,
              help="The reference solver (default: the one preferred for references, "
                   "spectral).")
@click.option("--resolutions", default=None,
              help="Its ladder (default: spectral from its resolution for the scene, 16 more "
                   "at a time until the two finest agree; an algebraic solver 16,24,32,48, "
                   "the finest three extrapolated).")
@click.option("--tolerance", default="1e-6", show_default=True,
              help="Largest relative change of Nu, u_max, v_max between the two finest runs.")
@click.option("--cross-check", "cross_check", default="fem", show_default=True,
              help="Solver of the Richardson cross-check shown beside it ('none': none).")
@name_option
@out_option
@with_runner
def reference_cmd(ra_text, scene_spec, pr_text, aspect_text, walls, solver_name, resolutions,
                  tolerance, cross_check, name, out, runner):
    """Build the in-house reference of a scene and the profile errors of every run."""
    from cavitybench.cli.grammar import parse_fraction
    from cavitybench.studies.reference import ReferenceStudy
    from cavitybench.plugins.registry import available_solvers, get_solver_class, preferred_solver

    solver = parse_solvers(solver_name)[0] if solver_name else \
        preferred_solver("reference", available_solvers())
    ladder = None
    if resolutions is not None:
        needed = 2 if get_solver_class(solver).convergence == "exponential" else 3
        ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver],
                                                                            needed)[solver]
    check = None if cross_check.strip().lower() == "none" else parse_solvers(cross_check)[0]
    run_and_write(ReferenceStudy(_study_ra(ra_text, scene_spec), solver, ladder,
                                 tolerance=parse_fraction(tolerance, "--tolerance"),
                                 cross_check=check,
                                 **scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@cli.command("onset")
@click.option("--solver", "solver_name", default="spectral", show_default=True,
              help="A solver that computes eigenvalues (outputs 'eigenvalues').")
@scene_options
@click.option("--resolutions", default="40,48", show_default=True,
              help="Its ladder (the two finest give the uncertainty).")
@click.option("--ra-start", "ra_start", default="1e5", show_default=True,
              help="First Ra of the bracketing search (below the onset): one number, or "
              "N=RA for each resolution (80=1.72e8,96=1.75e8).")
@click.option("--factor", default="2", show_default=True,
              help="Ra ratio between the bracketing runs.")
@click.option("--rtol", default="1e-3", show_default=True,
              help="Relative width of the final bracket.")
@click.option("--option", "options", multiple=True,
              help="Solver option KEY=VALUE for every run (repeatable).")
@click.option("--json", "as_json", is_flag=True, help="Print ra_c, omega_c and their "
              "uncertainties as JSON.")
@name_option
@out_option
@with_runner
def onset_cmd(solver_name, scene_spec, pr_text, aspect_text, walls, resolutions, ra_start, factor, rtol,
              options, as_json, name, out, runner):
    """The Rayleigh number and frequency of the onset of unsteadiness (Hopf bifurcation)."""
    import json

    from cavitybench.cli.grammar import parse_fraction, parse_per_resolution
    from cavitybench.studies.onset import OnsetStudy, result_json
    from cavitybench.report.model import write_report
    from cavitybench.studies.base import run_study

    from cavitybench.base.paths import writable_directory

    writable_directory(out, "--out")
    solver = parse_solvers(solver_name)[0]
    ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver], 1)[solver]
    study = OnsetStudy(solver, ladder,
                       ra_start=parse_per_resolution(ra_start, "--ra-start", 0),
                       factor=parse_number(factor, "--factor", 1),
                       rtol=parse_fraction(rtol, "--rtol"), options=parse_options(options),
                       **scene_fields(pr_text, aspect_text, walls, scene_spec))
    record, report = run_study(study, runner, name)
    md, html = write_report(report, Path(out), record.stem)
    if as_json:
        click.echo(json.dumps(result_json(record, runner.result_store()), indent=1))
    else:
        for line in report.intro:
            click.echo(line)
        click.echo(f"wrote {md} and {html}")


@cli.command("plan")
@click.argument("scene")
@click.option("--tolerance", default="1%", show_default=True,
              help="Relative error allowed on Nu, u_max and v_max (e.g. 0.5% or 0.005).")
@click.option("--run", "do_run", is_flag=True, help="Run the plan and check what it achieved.")
@click.option("--explore", is_flag=True, help="With no usable data, run a small refinement "
              "(the cheapest-looking solver's first three ladder steps) first.")
@with_runner
def plan_cmd(scene, tolerance, do_run, explore, runner):
    """Which solver, mode and resolution meet a tolerance at the least measured cost."""
    from cavitybench.cli.grammar import parse_fraction
    from cavitybench.studies.plan import explore_and_plan, run_plan
    from cavitybench.api.scene import load_scene

    sc = load_scene(scene)
    tol = parse_fraction(tolerance)
    plan = explore_and_plan(sc, tol, runner, explore, echo=click.echo)
    for line in plan.lines():
        click.echo(line)
    if do_run:
        for line in run_plan(plan, sc, tol, runner):
            click.echo(line)


@cli.command("report")
@click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
              show_default=True)
@out_option
def report_cmd(store, out):
    """Re-render every stored report (compare and each study) from the store, running
    nothing."""
    from cavitybench.report.model import write_report
    from cavitybench.harness.store import ResultStore
    from cavitybench.studies.base import load_records, render

    from cavitybench.base.paths import writable_directory

    writable_directory(out, "--out")
    if not Path(store, "runs").is_dir():
        raise InputError("--store", store, "a result store written by `cavitybench compare`")
    st = ResultStore(store)
    records = load_records(st.root)
    if not records:
        raise InputError("--store", store, "a store with a comparison or a study (run "
                         "`cavitybench compare` first)")
    for rec in records:
        md, html = write_report(render(rec, st), Path(out), rec.stem)
        click.echo(f"wrote {md} and {html}")


@cli.command("export")
@click.argument("key")
@click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
              show_default=True)
@click.option("--out", "out_path", type=FILE, default=None,
              help="Output file (default KEY.vtu); the suffix picks the format.")
def export_cmd(key, store, out_path):
    """Export a stored run's fields to VTK (meshio) for ParaView."""
    from cavitybench.report.export import check_out_path, export_vtk
    from cavitybench.harness.store import ResultStore

    out = check_out_path(out_path or f"{key}.vtu")
    if not Path(store, "runs").is_dir():
        raise InputError("--store", store, "a result store written by `cavitybench compare`")
    st = ResultStore(store)
    if st.get(key) is None:
        raise InputError("KEY", key, f"a run key in {store} (see the runs tables)")
    path, which = export_vtk(st.arrays(key), out)
    click.echo(f"wrote {path} ({which})")


@cli.command("dashboard")
@click.option("--history", type=DIRECTORY, default=".benchmarks",
              show_default=True, help="pytest-benchmark storage folder (--benchmark-save).")
@out_option
@click.option("--threshold", type=float, default=1.5, show_default=True,
              help="Flag a median slower than this ratio against the previous run on the "
                   "same machine (run-to-run noise here is 10-25 %).")
def dashboard_cmd(history, out, threshold):
    """Timing dashboard from saved pytest-benchmark runs, grouped by machine."""
    from cavitybench.report.dashboard import build_dashboard, load_history
    from cavitybench.report.model import write_report

    runs = load_history(Path(history))
    if not runs:
        raise InputError("--history", history, "a folder with saved pytest-benchmark runs "
                         "(pytest tests/benchmarks --benchmark-enable --benchmark-save=NAME)")
    md, html = write_report(build_dashboard(runs, threshold), Path(out), "dashboard")
    click.echo(f"wrote {md} and {html}")


def main(argv=None):
    """Entry point: InputError -> one line on stderr, exit code 2."""
    from cavitybench.harness.startup import defer_unused_numpy_submodules, freeze_at_exit

    defer_unused_numpy_submodules()
    freeze_at_exit()
    try:
        code = cli.main(args=argv, prog_name="cavitybench", standalone_mode=False)
        if isinstance(code, int) and code:  # click returns an Exit's code without standalone
            sys.exit(code)
    except InputError as exc:
        click.echo(f"error: {exc}", err=True)
        sys.exit(2)
    except click.exceptions.Abort:
        click.echo("aborted", err=True)
        sys.exit(130)
    except click.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)


if __name__ == "__main__":  # pragma: no cover
    main()
