"""The command line: ``cavitybench compare | report | run | solvers``.

Bad input (any :class:`~cavitybench.errors.InputError`) is reported in one line naming the
field, the value and what is allowed, with exit code 2 and no traceback; click's own usage
errors exit with 2 as well.
"""

from __future__ import annotations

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
@click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
              show_default=True, help="Result store (finished runs are reused).")
@click.option("--force", is_flag=True, help="Rerun cases the store already has.")
@click.option("--time-budget", type=float, default=None,
              help="Seconds each run may take (cooperative; status timeout past it).")
def compare_cmd(solver_list, ras, resolution, reference, out, store, force, time_budget):
    """Run solvers over Ra and compare them with the literature (Table 1 style)."""
    from tqdm import tqdm

    from . import reference as refmod
    from . import registry
    from .compare import DEFAULT_RAS, CompareSelection, build_report, scene_for_ra, write_selection
    from .report import write_report
    from .runner import Case, run_case
    from .solver import Progress
    from .store import ResultStore

    if solver_list:
        solvers = [s.strip() for s in solver_list.split(",") if s.strip()]
        for s in solvers:
            registry.get_solver_class(s)
    else:
        solvers = registry.available_solvers()
    if reference is not None and reference not in refmod.sources():
        raise InputError("--reference", reference, f"one of {refmod.sources()}")
    ra_values = parse_ras(ras) or list(DEFAULT_RAS)
    scenes = [scene_for_ra(ra) for ra in ra_values]
    res = parse_resolution(resolution, solvers)
    cases = [Case(s, sc, res[s]) for s in solvers for sc in scenes]
    st = ResultStore(store)
    counts = {}
    with tqdm(cases, desc="compare", unit="run", file=sys.stderr,
              disable=None) as bar:
        for case in bar:
            bar.set_postfix_str(f"{case.solver_name} Ra={case.scene.ra:g} n={case.resolution}")
            row, _, reused = run_case(case, st, force=force, progress=Progress(
                time_budget=time_budget))
            counts[row["status"]] = counts.get(row["status"], 0) + 1
    sel = CompareSelection(solvers, ra_values, [c.key for c in cases], reference)
    write_selection(st.root, sel)
    md, html = write_report(build_report(st.load(), sel), Path(out), "compare")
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
@click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
              show_default=True)
@click.option("--force", is_flag=True, help="Rerun cases the store already has.")
def refine_cmd(solver_name, ra_text, resolutions, out, store, force):
    """Grid refinement with observed orders, Richardson extrapolation and GCI."""
    from tqdm import tqdm

    from . import registry
    from .compare import scene_for_ra
    from .refine import build_refine_report
    from .report import write_report
    from .runner import Case, run_case
    from .store import ResultStore

    cls = registry.get_solver_class(solver_name)
    ra = parse_ras((ra_text,))
    if len(ra) != 1:
        raise InputError("--ra", ra_text, "one Rayleigh number")
    scene = scene_for_ra(ra[0])
    if resolutions:
        try:
            ladder = [int(t) for t in resolutions.split(",") if t.strip()]
        except ValueError:
            raise InputError("--resolutions", resolutions, "comma-separated integers") from None
    else:
        ladder = list(cls.refinement_ladder)
    if len(ladder) < 3:
        raise InputError("--resolutions", resolutions, "at least three resolutions")
    cases = [Case(solver_name, scene, n) for n in ladder]
    st = ResultStore(store)
    with tqdm(cases, desc="refine", unit="run", file=sys.stderr, disable=None) as bar:
        for case in bar:
            bar.set_postfix_str(f"{solver_name} n={case.resolution}")
            run_case(case, st, force=force)
    stem = f"refine-{solver_name}-ra{scene.ra:g}"
    md, html = write_report(build_refine_report(st.load(), solver_name, scene.ra,
                                                [c.key for c in cases]), Path(out), stem)
    click.echo(f"wrote {md} and {html}")


@cli.command("report")
@click.option("--store", type=click.Path(file_okay=False), default=DEFAULT_STORE,
              show_default=True)
@click.option("--out", type=click.Path(file_okay=False), default=DEFAULT_OUT, show_default=True)
def report_cmd(store, out):
    """Re-render compare.md and compare.html from the store, running nothing."""
    from .compare import build_report, read_selection
    from .report import write_report
    from .store import ResultStore

    if not Path(store, "runs").is_dir():
        raise InputError("--store", store, "a result store written by `cavitybench compare`")
    st = ResultStore(store)
    sel = read_selection(st.root)
    if sel is None:
        raise InputError("--store", store, "a store with a comparison (run `cavitybench "
                         "compare` first)")
    md, html = write_report(build_report(st.load(), sel), Path(out), "compare")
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
