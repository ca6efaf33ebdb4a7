"""The command line: ``cavitybench compare | report | run | solvers``.

Bad input (any :class:`~cavitybench.errors.InputError`) is reported in one line naming the
field, the value and what is allowed, with exit code 2 and no traceback; click's own usage
errors exit with 2 as well.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import click

from .errors import InputError

DEFAULT_STORE = "results"
DEFAULT_OUT = "reports"


def parse_resolution(text: str | None, solvers: list[str]) -> dict[str, int | None]:
    """``"81"`` (all solvers) or ``"fd=81,fem=32"`` (per solver) -> {solver: resolution}."""
    out: dict[str, int | None] = {s: None for s in solvers}
    if text is None or text == "":
        return out
    allowed = "an integer, or NAME=INT pairs separated by commas (fd=81,fem=32)"
    if "=" not in text:
        try:
            value = int(text)
        except ValueError:
            raise InputError("--resolution", text, allowed) from None
        return {s: value for s in solvers}
    for part in text.split(","):
        name, _, val = part.partition("=")
        name = name.strip()
        if name not in solvers:
            raise InputError("--resolution solver", name, f"one of {solvers}")
        try:
            out[name] = int(val)
        except ValueError:
            raise InputError(f"--resolution {name}", val, "an integer") from None
    return out


def one_ra(text: str) -> float:
    """``--ra`` of the commands that take a single Rayleigh number."""
    ras = parse_ras((text,))
    if len(ras) != 1:
        raise InputError("--ra", text, "one Rayleigh number")
    return ras[0]


def parse_options(pairs: tuple[str, ...]) -> dict[str, str]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise InputError("--option", pair, "KEY=VALUE")
        out[key.strip()] = value.strip()
    return out


def parse_ras(values: tuple[str, ...]) -> list[float]:
    ras = []
    for chunk in values:
        for text in filter(None, (t.strip() for t in chunk.split(","))):
            try:
                ras.append(float(text))
            except ValueError:
                raise InputError("--ra", text, "a number (or a comma-separated list)") from None
    return ras


def execution_options(f):
    """--jobs, --executor, --scheduler, --hard-timeout, --time-budget, --force, --store."""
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
    f = click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
                     show_default=True, help="Result store (finished runs are reused).")(f)
    return f


def with_execution(f):
    """Collect the execution options into one ``ex`` argument (an :class:`Execution`)."""
    import functools

    @functools.wraps(f)
    def wrapper(*args, **kw):
        ex = Execution(**{k: kw.pop(k) for k in Execution.__dataclass_fields__})
        return f(*args, ex=ex, **kw)
    return execution_options(wrapper)


@dataclasses.dataclass
class Execution:
    store: str
    jobs: int
    executor: str
    scheduler: str | None
    hard_timeout: float | None
    memory_limit: float | None
    time_budget: float | None
    force: bool

    def run(self, cases, desc):
        from .execution import run_cases
        from .store import ResultStore

        return run_cases(cases, ResultStore(self.store), jobs=self.jobs,
                         executor=self.executor, scheduler=self.scheduler,
                         hard_timeout=self.hard_timeout, time_budget=self.time_budget,
                         force=self.force, desc=desc, memory_limit_mb=self.memory_limit)


def _references(store):
    from .inhouse import load_reference

    return lambda scene_dict: load_reference(store.root, scene_dict)


def _solver_list(text):
    from . import registry

    if text:
        solvers = [s.strip() for s in text.split(",") if s.strip()]
        for s in solvers:
            registry.get_solver_class(s)
        return solvers
    return registry.available_solvers()


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="cavitybench")
def cli():
    """Benchmark solvers for the differentially heated square cavity."""


@cli.command("solvers")
@click.option("--json", "as_json", is_flag=True, help="Print the registry as JSON.")
def solvers_cmd(as_json):
    """List the registered solvers (available or not)."""
    from . import registry

    infos = [e.info() for e in registry.entries()]
    if as_json:
        click.echo(json.dumps(infos, indent=1))
        return
    for info in infos:
        if info["available"]:
            click.echo(f"{info['name']:<10} {info['description']}")
            click.echo(f"{'':<10} resolution: {info['resolution_meaning']} (default "
                       f"{info['default_resolution']}, minimum {info['min_resolution']}); "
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
@click.option("--store", type=click.Path(file_okay=False), default=None,
              help="Result store to record the run in (and reuse it from).")
@click.option("--force", is_flag=True, help="Rerun even if the store has the run.")
def run_cmd(scene, solver_name, resolution, options, as_json, store, force):
    """Run one case: SCENE is a preset name or a TOML scene file."""
    from .runner import Case, row_to_json, run_case
    from .scene import load_scene
    from .store import ResultStore

    sc = load_scene(scene)
    res = parse_resolution(resolution, [solver_name])[solver_name] if resolution else None
    case = Case(solver_name, sc, res, parse_options(options))
    row, _, reused = run_case(case, ResultStore(store) if store else None, force=force)
    out = row_to_json(row)
    if as_json:
        click.echo(json.dumps(out, indent=1))
        return
    m = out["metrics"]
    from .compare import fmt

    click.echo(f"{out['solver']} at resolution {out['resolution']} on {sc.name} "
               f"(Ra = {sc.ra:g}, Pr = {sc.pr:g}): {out['status']}"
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
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT,
              show_default=True, help="Where compare.md and compare.html go.")
@with_execution
def compare_cmd(solver_list, ras, resolution, reference, out, ex):
    """Run solvers over Ra and compare them with the literature (Table 1 style)."""
    from . import reference as refmod
    from .compare import (
        DEFAULT_RAS,
        CompareSelection,
        build_report,
        scene_for_ra,
        write_selection,
    )
    from .report import write_report
    from .runner import Case
    from .store import ResultStore

    solvers = _solver_list(solver_list)
    if reference is not None and reference not in refmod.sources():
        raise InputError("--reference", reference, f"one of {refmod.sources()}")
    ra_values = parse_ras(ras) or list(DEFAULT_RAS)
    scenes = [scene_for_ra(ra) for ra in ra_values]
    res = parse_resolution(resolution, solvers)
    cases = [Case(s, sc, res[s]) for s in solvers for sc in scenes]
    st = ResultStore(ex.store)
    rows = ex.run(cases, "compare")
    counts = {}
    for row in rows.values():
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    sel = CompareSelection(solvers, ra_values, [c.key for c in cases], reference)
    write_selection(st.root, sel)
    md, html = write_report(build_report(st.load(), sel, st.arrays, _references(st)),
                            Path(out), "compare")
    _summary(st, sel)
    click.echo(f"runs: {', '.join(f'{v} {k}' for k, v in sorted(counts.items()))}")
    click.echo(f"wrote {md} and {html}")


def _summary(store, sel):
    from .compare import fmt
    from .reference import primary

    df = store.load()
    df = df[df["key"].isin(sel.keys)]
    click.echo(f"{'solver':<10} {'Ra':>6} {'res':>5} {'status':<10} {'Nu hot':>9} "
               f"{'err %':>7} {'wall s':>8}")
    for rec in df.sort_values(["solver", "ra"]).to_dict("records"):
        ref = primary(rec["ra"], "nu_hot_mean", override=sel.reference)
        nu = rec.get("nu_hot_mean")
        err = (f"{100 * (nu / ref.value - 1):+.3f}" if ref is not None and nu is not None
               and nu == nu else "—")
        click.echo(f"{rec['solver']:<10} {rec['ra']:>6.0e} {rec['resolution']:>5} "
                   f"{rec['status']:<10} {fmt(nu, 6):>9} {err:>7} {fmt(rec['wall_s'], 3):>8}")


@cli.command("refine")
@click.option("--solver", "solver_name", required=True, help="Registry name of the solver.")
@click.option("--ra", "ra_text", default="1e5", show_default=True, help="Rayleigh number.")
@click.option("--resolutions", default=None,
              help="Comma-separated resolutions (default: the solver's refinement ladder).")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def refine_cmd(solver_name, ra_text, resolutions, out, ex):
    """Grid refinement with observed orders, Richardson extrapolation and GCI."""
    from . import registry
    from .compare import scene_for_ra
    from .report import write_report
    from .runner import Case
    from .store import ResultStore
    from .studies import StudyRecord, build

    cls = registry.get_solver_class(solver_name)
    ra = one_ra(ra_text)
    scene = scene_for_ra(ra)
    ladder = _int_list(resolutions, "--resolutions") if resolutions else \
        list(cls.refinement_ladder)
    if len(ladder) < 3:
        raise InputError("--resolutions", resolutions, "at least three resolutions")
    cases = [Case(solver_name, scene, n) for n in ladder]
    st = ResultStore(ex.store)
    ex.run(cases, "refine")
    from .compare import ra_tag

    stem = f"refine-{solver_name}-ra{ra_tag(scene.ra)}"
    rec = StudyRecord("refine", stem, {"solver": solver_name, "ra": scene.ra},
                      [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), stem)
    click.echo(f"wrote {md} and {html}")


def _int_list(text, name):
    try:
        return [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise InputError(name, text, "comma-separated integers") from None


@cli.command("sweep")
@click.option("--ra", "ra_text", default="1e3:1e6:log", show_default=True,
              help="Ra values: A:B:log (per decade), A:B:N:log, or a list.")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--resolution", default=None, help="One value or per solver: fd=81,fem=32.")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def sweep_cmd(ra_text, solver_list, resolution, out, ex):
    """Metrics against Ra per solver, references overlaid."""
    from .compare import scene_for_ra
    from .report import write_report
    from .runner import Case
    from .store import ResultStore
    from .studies import StudyRecord, build, parse_range

    ras = parse_range(ra_text)
    solvers = _solver_list(solver_list)
    res = parse_resolution(resolution, solvers)
    cases = [Case(s, scene_for_ra(ra), res[s]) for s in solvers for ra in ras]
    st = ResultStore(ex.store)
    ex.run(cases, "sweep")
    stem = "sweep"
    rec = StudyRecord("sweep", stem, {"solvers": solvers, "ras": ras}, [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), stem)
    click.echo(f"wrote {md} and {html}")


@cli.command("tradeoff")
@click.option("--ra", "ra_text", default="1e5,1e6", show_default=True, help="Ra values.")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--resolutions", default=None,
              help="Per solver ladders: fd=21/41/81,fem=8/16/32 (default: each ladder).")
@click.option("--repeats", type=int, default=1, show_default=True,
              help="Runs per case; the median wall time is used.")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def tradeoff_cmd(ra_text, solver_list, resolutions, repeats, out, ex):
    """Error against wall time and memory: Pareto fronts, cost to reach 10/1/0.1/0.01 %."""
    from .report import write_report
    from .store import ResultStore
    from .studies import StudyRecord, build, parse_range
    from .tradeoff import refinement_cases

    ras = parse_range(ra_text)
    solvers = _solver_list(solver_list)
    if repeats < 1:
        raise InputError("--repeats", repeats, "an integer >= 1")
    ladders = {}
    if resolutions:
        for part in resolutions.split(","):
            name, _, vals = part.partition("=")
            if name.strip() not in solvers or not vals:
                raise InputError("--resolutions", part, f"NAME=N1/N2/... with NAME in {solvers}")
            ladders[name.strip()] = _int_list(vals.replace("/", ","), "--resolutions")
    cases = refinement_cases(solvers, ras, ladders, repeats)
    st = ResultStore(ex.store)
    ex.run(cases, "tradeoff")
    rec = StudyRecord("tradeoff", "tradeoff", {"solvers": solvers, "ras": ras},
                      [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), "tradeoff")
    click.echo(f"wrote {md} and {html}")


@cli.command("stability")
@click.option("--solvers", "solver_list", default=None, help="Comma-separated solver names.")
@click.option("--x", "x_axis", type=click.Choice(["ra", "pr", "resolution", "dt_safety"]),
              default="ra", show_default=True, help="Map x axis.")
@click.option("--y", "y_axis", type=click.Choice(["ra", "pr", "resolution", "dt_safety"]),
              default="resolution", show_default=True, help="Map y axis.")
@click.option("--ra", "ra_text", default="1e3,1e4,1e5,1e6", show_default=True)
@click.option("--pr", "pr_text", default="0.71", show_default=True)
@click.option("--resolutions", default=None, help="Comma-separated (default: each solver's "
              "minimum and first ladder steps).")
@click.option("--dt-safety", "dt_text", default=None, help="Time-step safety factors "
              "(marching solvers' dt_safety option).")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def stability_cmd(solver_list, x_axis, y_axis, ra_text, pr_text, resolutions, dt_text, out,
                  ex):
    """Stability map: every cell stable / diverged / unsteady / timeout, never a hang."""
    from . import registry
    from .compare import scene_for_ra
    from .report import write_report
    from .runner import Case
    from .store import ResultStore
    from .studies import StudyRecord, build, parse_range

    if x_axis == y_axis:
        raise InputError("--y", y_axis, f"an axis other than --x ({x_axis})")
    solvers = _solver_list(solver_list)
    values = {"ra": parse_range(ra_text), "pr": parse_range(pr_text, "--pr"),
              "dt_safety": parse_range(dt_text, "--dt-safety") if dt_text else [None]}
    for name in ("ra", "pr"):
        for v in values[name]:
            if v < 0 or (name == "pr" and v <= 0):
                raise InputError(f"--{name}", v, "Ra >= 0, Pr > 0")
    cases = []
    for s in solvers:
        cls = registry.get_solver_class(s)
        if values["dt_safety"] != [None] and "dt_safety" not in {o.name for o in cls.options}:
            raise InputError("--dt-safety", dt_text, f"solvers with a dt_safety option ({s} "
                             "has none)")
        ress = _int_list(resolutions, "--resolutions") if resolutions else \
            sorted({cls.min_resolution, *cls.refinement_ladder[:2]})
        for ra in values["ra"]:
            for pr in values["pr"]:
                for n in ress:
                    for dts in values["dt_safety"]:
                        scene = scene_for_ra(ra).with_(pr=pr) if ra > 0 else \
                            scene_for_ra(1e3).with_(ra=0.0, pr=pr, name="conduction")
                        if pr != 0.71:
                            scene = scene.with_(name=f"{scene.name}-pr{pr:g}")
                        opts = {} if dts is None else {"dt_safety": dts}
                        cases.append(Case(s, scene, n, opts))
    st = ResultStore(ex.store)
    ex.run(cases, "stability")
    fixed = {k: v[0] for k, v in values.items() if k not in (x_axis, y_axis) and v != [None]}
    rec = StudyRecord("stability", f"stability-{x_axis}-{y_axis}",
                      {"solvers": solvers, "x_axis": x_axis, "y_axis": y_axis, "fixed": fixed,
                       "hard_timeout": ex.hard_timeout}, [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), rec.stem)
    click.echo(f"wrote {md} and {html}")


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
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def transient_cmd(ra_text, solver_list, resolution, t_end, snapshots, history_interval, out,
                  ex):
    """Nu_m(t) on both walls, snapshots, time to steady, time-step check (seed Figs. 4-8)."""
    from . import registry
    from .compare import scene_for_ra
    from .report import write_report
    from .runner import Case
    from .store import ResultStore
    from .studies import StudyRecord, build, parse_range
    from .transient import characteristic_times, refined_time_step_options

    ra = one_ra(ra_text)
    solvers = [s for s in _solver_list(solver_list)
               if "transient" in registry.get_solver_class(s).capabilities.modes]
    res = parse_resolution(resolution, solvers)
    auto = snapshots.strip() == "auto"
    times = [] if auto else parse_range(snapshots, "--snapshots")
    if any(not 0 < t <= t_end for t in times):
        raise InputError("--snapshots", snapshots, f"'auto' or times in (0, t_end = {t_end:g}]")
    base = scene_for_ra(ra).with_(mode="transient", t_end=t_end,
                                     history_interval=history_interval)
    cases, roles, mains = [], {}, {}
    for s in solvers:
        main_case = Case(s, base, res[s])
        cases.append(main_case)
        mains[s] = main_case
        roles[main_case.key] = {"solver": s, "role": "main", "t": t_end}
        refined = refined_time_step_options(registry.get_solver_class(s))
        if refined:
            c = Case(s, base, res[s], refined)
            cases.append(c)
            roles[c.key] = {"solver": s, "role": "refined", "t": t_end}
    ex.run(cases, "transient")
    st = ResultStore(ex.store)
    snaps, snapshot_roles = [], []
    for s in solvers:
        if auto:  # the seed's instants, from this solver's own history
            a = st.arrays(mains[s].key)
            if "history_t" not in a:
                continue
            marks = characteristic_times(a["history_t"], a["history_nu_hot"])
        else:
            marks = {t: t for t in times}
        for label, t in marks.items():
            c = Case(s, base.with_(t_end=t, history_interval=min(history_interval, t)), res[s])
            snaps.append(c)
            snapshot_roles.append({"key": c.key, "solver": s, "t": t, "label": label})
    ex.run(snaps, "snapshots")
    cases += snaps
    st = ResultStore(ex.store)
    from .compare import ra_tag

    rec = StudyRecord("transient", f"transient-ra{ra_tag(ra)}",
                      {"ra": ra, "t_end": t_end, "roles": roles,
                       "snapshot_roles": snapshot_roles},
                      [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), rec.stem)
    click.echo(f"wrote {md} and {html}")


@cli.command("reference")
@click.option("--ra", "ra_text", default="1e5", show_default=True, help="Rayleigh number.")
@click.option("--solver", "solver_name", default="fem", show_default=True,
              help="The reference solver.")
@click.option("--resolutions", default="16,24,32,48", show_default=True,
              help="Its ladder (the finest three are extrapolated).")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@with_execution
def reference_cmd(ra_text, solver_name, resolutions, out, ex):
    """Build the in-house reference profiles of a scene and the profile errors of every run."""
    from .compare import ra_tag, scene_for_ra
    from .inhouse import build_reference, save_reference
    from .report import write_report
    from .runner import Case
    from .store import ResultStore
    from .studies import StudyRecord, build

    ra = one_ra(ra_text)
    ladder = _int_list(resolutions, "--resolutions")
    if len(ladder) < 3:
        raise InputError("--resolutions", resolutions, "at least three resolutions")
    scene = scene_for_ra(ra)
    cases = [Case(solver_name, scene, n) for n in ladder]
    rows = ex.run(cases, "reference")
    st = ResultStore(ex.store)
    try:
        ref = build_reference([rows[c.key] for c in cases], st.arrays, scene.key_dict())
    except ValueError as exc:
        raise InputError("--resolutions", resolutions, f"a ladder with three converged runs "
                         f"({exc})") from None
    save_reference(st.root, scene.key_dict(), ref)
    rec = StudyRecord("inhouse", f"inhouse-ra{ra_tag(scene.ra)}", {"scene": scene.key_dict()},
                      [c.key for c in cases])
    rec.save(st.root)
    md, html = write_report(build(rec, st), Path(out), rec.stem)
    click.echo(f"wrote {md} and {html}")


@cli.command("plan")
@click.argument("scene")
@click.option("--tolerance", default="1%", show_default=True,
              help="Relative error allowed on Nu, u_max and v_max (e.g. 0.5% or 0.005).")
@click.option("--run", "do_run", is_flag=True, help="Run the plan and check what it achieved.")
@click.option("--explore", is_flag=True, help="With no usable data, run a small refinement "
              "(the FD solver's first three ladder steps) first.")
@with_execution
def plan_cmd(scene, tolerance, do_run, explore, ex):
    """Which solver, mode and resolution meet a tolerance at the least measured cost."""
    from . import registry
    from .plan import (
        PLAN_METRICS,
        same_scene_rows,
        check_against_reference,
        estimate_errors,
        make_plan,
    )
    from .runner import Case
    from .scene import load_scene
    from .store import ResultStore

    sc = load_scene(scene)
    text = tolerance.strip()
    try:
        tol = float(text[:-1]) / 100 if text.endswith("%") else float(text)
    except ValueError:
        raise InputError("--tolerance", tolerance, "a fraction (0.005) or a percentage "
                         "(0.5%)") from None
    if not 0 < tol < 1:
        raise InputError("--tolerance", tolerance, "between 0 and 100 %")
    st = ResultStore(ex.store)
    plan = make_plan(st.load(), sc, tol)
    if plan.chosen is None and explore:
        first = "fd" if "fd" in registry.available_solvers() else registry.available_solvers()[0]
        cls = registry.get_solver_class(first)
        steady = sc.with_(mode="steady")
        cases = [Case(first, steady, n) for n in cls.refinement_ladder[:3]]
        click.echo(f"exploring: {first} at {', '.join(str(c.resolution) for c in cases)}")
        ex.run(cases, "explore")
        plan = make_plan(st.load(), sc, tol)
    for line in plan.lines():
        click.echo(line)
    if not do_run:
        return
    if plan.chosen is None:
        raise InputError("plan", sc.name, "a scene with refinement data (use --explore)")
    case = Case(plan.chosen.solver, sc, plan.chosen.resolution)
    rows = ex.run([case], "plan")
    row = rows[case.key]
    click.echo(f"result of {case.solver_name} at {case.resolution}: {row['status']} in "
               f"{row['wall_s']:.3g} s")
    rows_all = same_scene_rows(st.load(), sc, case.solver_name)
    est = estimate_errors(rows_all) or {}
    mine = est.get(case.resolution, {})
    for m in PLAN_METRICS:
        if m in mine:
            click.echo(f"  {m}: estimated error {100 * mine[m]:.3g} % (tolerance "
                       f"{100 * tol:g} %)")
    measured = check_against_reference(row, sc.ra)
    for m, e in measured.items():
        click.echo(f"  {m}: measured error against the primary reference {100 * e:.3g} %")
    worst = max(measured.values()) if measured else None
    if worst is not None:
        click.echo("achieved: " + ("within" if worst <= tol else "NOT within") +
                   f" the tolerance (worst measured {100 * worst:.3g} %)")


@cli.command("report")
@click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
              show_default=True)
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
def report_cmd(store, out):
    """Re-render every stored report (compare and each study) from the store, running
    nothing."""
    from .compare import build_report, read_selection
    from .report import write_report
    from .store import ResultStore
    from .studies import build, load_studies

    if not Path(store, "runs").is_dir():
        raise InputError("--store", store, "a result store written by `cavitybench compare`")
    st = ResultStore(store)
    sel = read_selection(st.root)
    studies = load_studies(st.root)
    if sel is None and not studies:
        raise InputError("--store", store, "a store with a comparison or a study (run "
                         "`cavitybench compare` first)")
    if sel is not None:
        md, html = write_report(build_report(st.load(), sel, st.arrays, _references(st)),
                            Path(out), "compare")
        click.echo(f"wrote {md} and {html}")
    for rec in studies:
        md, html = write_report(build(rec, st), Path(out), rec.stem)
        click.echo(f"wrote {md} and {html}")


@cli.command("export")
@click.argument("key")
@click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
              show_default=True)
@click.option("--out", "out_path", type=click.Path(dir_okay=False), default=None,
              help="Output file (default KEY.vtu); the suffix picks the format.")
def export_cmd(key, store, out_path):
    """Export a stored run's fields to VTK (meshio) for ParaView."""
    from .export import export_vtk
    from .store import ResultStore

    st = ResultStore(store)
    if st.get(key) is None:
        raise InputError("KEY", key, f"a run key in {store} (see the runs tables)")
    path = export_vtk(st.arrays(key), Path(out_path or f"{key}.vtu"))
    click.echo(f"wrote {path}")


@cli.command("dashboard")
@click.option("--history", type=click.Path(file_okay=False), default=".benchmarks",
              show_default=True, help="pytest-benchmark storage folder (--benchmark-save).")
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
@click.option("--threshold", type=float, default=1.5, show_default=True,
              help="Flag a median slower than this ratio against the previous run on the "
                   "same machine (run-to-run noise here is 10-25 %).")
def dashboard_cmd(history, out, threshold):
    """Timing dashboard from saved pytest-benchmark runs, grouped by machine."""
    from .dashboard import build_dashboard, load_history
    from .report import write_report

    runs = load_history(Path(history))
    if not runs:
        raise InputError("--history", history, "a folder with saved pytest-benchmark runs "
                         "(pytest tests/benchmarks --benchmark-enable --benchmark-save=NAME)")
    md, html = write_report(build_dashboard(runs, threshold), Path(out), "dashboard")
    click.echo(f"wrote {md} and {html}")


def main(argv=None):
    """Entry point: InputError -> one line on stderr, exit code 2."""
    try:
        cli.main(args=argv, prog_name="cavitybench", standalone_mode=False)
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
