"""``cavitybench run`` (one case) and ``cavitybench solvers`` (the registry).

A small run loads this module and nothing of the studies (``tests/test_startup.py``).
"""

from __future__ import annotations

import json
import signal

import click

from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S, terminate_gracefully
from cavitybench.api.cost import check_affordable
from cavitybench.api.scene import load_scene
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.base.paths import writable_directory
from cavitybench.cli.grammar import ResolutionSpec, parse_options
from cavitybench.cli.options import ALLOW_LARGE_HELP, CHECKPOINT_HELP, DIRECTORY
from cavitybench.harness.runner import Case, row_to_json, run_case
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry

#: Exit code of ``run`` when the run's status is not a success.
RUN_FAILED = 3


@click.command("solvers")
@click.option("--json", "as_json", is_flag=True, help="Print the registry as JSON.")
def solvers_cmd(as_json):
    """List the registered solvers (available or not)."""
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


@click.command("run")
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
    sc = load_scene(scene)
    res = ResolutionSpec.parse(resolution).single([solver_name])[solver_name]
    if not (0 < checkpoint_every < float("inf")):
        raise InputError("--checkpoint-every", checkpoint_every, "a finite number > 0 (seconds)")
    case = Case(solver_name, sc, res, parse_options(options))
    check_affordable([case], allow_large)
    if store:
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
    if out["status"] != Status.CONVERGED:
        raise click.exceptions.Exit(RUN_FAILED)


def _print_run(out: dict, sc, reused: bool) -> None:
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
