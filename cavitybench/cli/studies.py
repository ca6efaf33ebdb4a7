"""One command per study: parse the options, make the study, :func:`run_and_write`.

Each command is thin: the options every study shares are declared in :mod:`.study_options`,
the values are parsed by the one grammar (:mod:`.grammar`), and the study itself
(:mod:`cavitybench.studies`) checks what it is given before any run.
"""

from __future__ import annotations

import json

import click

from cavitybench.api.cost import machine_cores
from cavitybench.api.scene import HORIZONTAL_WALLS, load_scene
from cavitybench.base.errors import InputError
from cavitybench.cli.grammar import (ResolutionSpec, parse_choices, parse_fraction, parse_number,
                                     parse_numbers, parse_options, parse_per_resolution,
                                     parse_per_solver_numbers, parse_solvers)
from cavitybench.cli.study_options import (STUDY_FIELDS, name_from_options, name_option,
                                           out_option, run_and_write, scene_fields, scene_options,
                                           scene_ras, study_base, study_ra, with_runner)
from cavitybench.plugins.registry import available_solvers, get_solver_class, preferred_solver
from cavitybench.studies.compare import DEFAULT_RAS, CompareStudy
from cavitybench.studies.coverage import CoverageStudy
from cavitybench.studies.cycle import CycleStudy
from cavitybench.studies.hopf import HopfStudy
from cavitybench.studies.onset import OnsetStudy, result_json
from cavitybench.studies.plan import explore_and_plan, run_plan
from cavitybench.studies.reference import ReferenceStudy
from cavitybench.studies.refine import RefineStudy
from cavitybench.studies.stability import StabilityStudy
from cavitybench.studies.sweep import SweepStudy
from cavitybench.studies.tradeoff import TradeoffStudy
from cavitybench.studies.transient import TransientStudy


@click.command("compare")
@click.option("--solvers", "solver_list", default=None,
              help="Comma-separated solver names (default: every available in-house "
                   "solver; the adapters of external codes run when named).")
@click.option("--ra", "ras", multiple=True, help="Rayleigh numbers (default 1e3,1e4,1e5,1e6).")
@click.option("--resolution", default=None,
              help="One value for all solvers or per solver: fd=81,fem=32.")
@click.option("--reference", default=None, help="Reference source overriding the primary table.")
@scene_options
@name_option
@out_option
@with_runner(jobs=machine_cores)  # its answer is accuracy: its runs use every core
def compare_cmd(solver_list, ras, resolution, reference, scene_spec, pr_text, aspect_text, walls,
                name, out, runner):
    """Run solvers over Ra and compare them with the literature (Table 1 style)."""
    solvers = parse_solvers(solver_list)
    ra_list = scene_ras(",".join(ras) if ras else None, scene_spec, DEFAULT_RAS, param="ras")
    run_and_write(CompareStudy(solvers, ra_list, ResolutionSpec.parse(resolution).single(solvers),
                               reference,
                               scene=scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@click.command("refine")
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
    solver = parse_solvers(solver_name)[0]
    ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver], 3)[solver]
    run_and_write(RefineStudy(solver, study_ra(ra_text, scene_spec), ladder,
                              scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@click.command("sweep")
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
    solvers = parse_solvers(solver_list)
    if name is None:  # a sweep with other parameters must not replace the default one
        name = name_from_options("sweep", ("ra_text", "solver_list", "resolution",
                                           "scene_spec", "pr_text", "aspect_text",
                                           "walls_text"))
    base = {k: v for k, v in study_base(scene_spec).items() if k in STUDY_FIELDS}
    vary = {}
    if pr_text is not None:
        vary["pr"] = parse_numbers(pr_text, "--pr", 0, exclusive=True)
    if aspect_text is not None:
        vary["aspect"] = parse_numbers(aspect_text, "--aspect", 0, exclusive=True)
    if walls_text is not None:
        vary["horizontal_walls"] = parse_choices(walls_text, "--walls", HORIZONTAL_WALLS)
    run_and_write(SweepStudy(solvers, scene_ras(ra_text, scene_spec, []),
                             ResolutionSpec.parse(resolution).single(solvers), base, vary),
                  runner, out, name)


@click.command("tradeoff")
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
    solvers = parse_solvers(solver_list)
    ladders = ResolutionSpec.parse(resolutions, "--resolutions").ladders(solvers)
    if name is None:
        name = name_from_options("tradeoff", ("ra_text", "solver_list", "resolutions",
                                              "repeats", "cost", "scene_spec", "pr_text",
                                              "aspect_text", "walls"))
    run_and_write(TradeoffStudy(solvers, scene_ras(ra_text, scene_spec, []),
                                {s: v for s, v in ladders.items() if v}, repeats, cost,
                                scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@click.command("stability")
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
    spec = ResolutionSpec.parse(resolutions, "--resolutions")
    if spec.per_solver:
        raise InputError("--resolutions", resolutions, "one list for every solver (41,81): a "
                         "stability map puts every solver on the same resolution axis")
    ladder = spec.every or None
    steps = parse_numbers(dt_text, "--time-step", 0, exclusive=True) if dt_text else None
    if name is None:
        name = name_from_options(f"stability-{x_axis}-{y_axis}",
                                 ("solver_list", "ra_text", "pr_text", "resolutions", "dt_text"))
    run_and_write(StabilityStudy(parse_solvers(solver_list), x_axis, y_axis,
                                 parse_numbers(ra_text, "--ra", 0),
                                 parse_numbers(pr_text, "--pr", 0, exclusive=True), ladder,
                                 steps, runner.hard_timeout), runner, out, name)


@click.command("transient")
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
    solvers = parse_solvers(solver_list)
    times = None if snapshots.strip() == "auto" else parse_numbers(snapshots, "--snapshots")
    run_and_write(TransientStudy(solvers, parse_number(ra_text, "--ra", 0),
                                 ResolutionSpec.parse(resolution).single(solvers), t_end,
                                 history_interval, times), runner, out, name)


@click.command("cycle")
@click.option("--solvers", "solver_list", default="fem,fd,grid-isph", show_default=True,
              help="Comma-separated transient solvers judged against the reference.")
@click.option("--ra", "ra_text", default="2.15e6", show_default=True,
              help="Rayleigh number, past the onset of the scene's steady flow.")
@click.option("--pr", "pr_text", default="0.71", show_default=True)
@click.option("--aspect", "aspect_text", default="1", show_default=True)
@click.option("--walls", type=click.Choice(list(HORIZONTAL_WALLS)), default="conducting",
              show_default=True, help="Horizontal walls.")
@click.option("--resolutions", default=None,
              help="Per solver ladders: fem=16/24,fd=41/81 (default: the study's, "
                   "cavitybench.studies.cycle.DEFAULT_RESOLUTIONS).")
@click.option("--time-steps", "steps_text", default=None,
              help="Values of each solver's time-step option: fem=1e-4/5e-5,fd=1e-6/1e-7 "
                   "(default: the study's, or the option's default and its refinement).")
@click.option("--t-end", "t_end", default="2", show_default=True,
              help="Time by which a run must have settled on the cycle.")
@click.option("--history-interval", "interval", default="5e-5", show_default=True)
@click.option("--cycle-tol", "cycle_tol", default="1e-4", show_default=True,
              help="Relative agreement of successive cycles that counts as periodic.")
@click.option("--reference-resolutions", "ref_res", default="40/48", show_default=True,
              help="Degrees of the spectral reference.")
@click.option("--reference-steps", "ref_steps", default="0.15/0.1", show_default=True,
              help="Its time-step option (cfl) values.")
@name_option
@out_option
@with_runner
def cycle_cmd(solver_list, ra_text, pr_text, aspect_text, walls, resolutions, steps_text,
              t_end, interval, cycle_tol, ref_res, ref_steps, name, out, runner):
    """Transient solvers on a limit cycle past the onset, against a spectral reference."""
    solvers = parse_solvers(solver_list)
    ladders = ResolutionSpec.parse(resolutions, "--resolutions").ladders(solvers)
    study = CycleStudy(
        solvers, parse_number(ra_text, "--ra", 0, exclusive=True),
        parse_number(pr_text, "--pr", 0, exclusive=True),
        parse_number(aspect_text, "--aspect", 0, exclusive=True), walls,
        {s: v for s, v in ladders.items() if v}, parse_per_solver_numbers(
            steps_text, "--time-steps", solvers), parse_number(t_end, "--t-end", 0, True),
        parse_number(interval, "--history-interval", 0, True),
        parse_number(cycle_tol, "--cycle-tol", 0, True),
        reference_resolutions=[int(v) for v in parse_numbers(ref_res.replace("/", ","),
                                                             "--reference-resolutions", 1)],
        reference_steps=parse_numbers(ref_steps.replace("/", ","), "--reference-steps", 0,
                                      exclusive=True))
    run_and_write(study, runner, out, name)


@click.command("hopf")
@click.option("--ra", "ra_text", default="2.12e6,2.13e6,2.14e6,2.15e6", show_default=True,
              help="Rayleigh numbers just past the onset (four or five for a fit with a bar).")
@click.option("--solver", "solver_name", default="spectral", show_default=True)
@click.option("--resolution", default="32", show_default=True)
@click.option("--option", "options", multiple=True,
              help="Solver option KEY=VALUE for every run (repeatable; over the study's "
                   "defaults, cavitybench.studies.hopf.DEFAULT_OPTIONS).")
@click.option("--pr", "pr_text", default="0.71", show_default=True)
@click.option("--aspect", "aspect_text", default="1", show_default=True)
@click.option("--walls", type=click.Choice(list(HORIZONTAL_WALLS)), default="conducting",
              show_default=True, help="Horizontal walls.")
@click.option("--t-end", "t_end", default="10", show_default=True,
              help="Time by which a run must have settled on the cycle.")
@click.option("--history-interval", "interval", default="2e-5", show_default=True)
@click.option("--cycle-tol", "cycle_tol", default="1e-5", show_default=True)
@name_option
@out_option
@with_runner
def hopf_cmd(ra_text, solver_name, resolution, options, pr_text, aspect_text, walls, t_end,
             interval, cycle_tol, name, out, runner):
    """Squared cycle amplitude and frequency against Ra past the onset: Hopf consistency."""
    solver = parse_solvers(solver_name)[0]
    study = HopfStudy(
        parse_numbers(ra_text, "--ra", 0, exclusive=True), solver,
        ResolutionSpec.parse(resolution, "--resolution").single([solver])[solver],
        parse_options(options),
        parse_number(pr_text, "--pr", 0, exclusive=True),
        parse_number(aspect_text, "--aspect", 0, exclusive=True), walls,
        parse_number(t_end, "--t-end", 0, True),
        parse_number(interval, "--history-interval", 0, True),
        parse_number(cycle_tol, "--cycle-tol", 0, True))
    run_and_write(study, runner, out, name)


@click.command("reference")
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
    solver = parse_solvers(solver_name)[0] if solver_name else \
        preferred_solver("reference", available_solvers())
    ladder = None
    if resolutions is not None:
        needed = 2 if get_solver_class(solver).convergence == "exponential" else 3
        ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver],
                                                                            needed)[solver]
    check = None if cross_check.strip().lower() == "none" else parse_solvers(cross_check)[0]
    run_and_write(ReferenceStudy(study_ra(ra_text, scene_spec), solver, ladder,
                                 tolerance=parse_fraction(tolerance, "--tolerance"),
                                 cross_check=check,
                                 **scene_fields(pr_text, aspect_text, walls, scene_spec)),
                  runner, out, name)


@click.command("onset")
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
def onset_cmd(solver_name, scene_spec, pr_text, aspect_text, walls, resolutions, ra_start,
              factor, rtol, options, as_json, name, out, runner):
    """The Rayleigh number and frequency of the onset of unsteadiness (Hopf bifurcation)."""
    solver = parse_solvers(solver_name)[0]
    ladder = ResolutionSpec.parse(resolutions, "--resolutions").ladders([solver], 1)[solver]
    study = OnsetStudy(solver, ladder,
                       ra_start=parse_per_resolution(ra_start, "--ra-start", 0),
                       factor=parse_number(factor, "--factor", 1),
                       rtol=parse_fraction(rtol, "--rtol"), options=parse_options(options),
                       **scene_fields(pr_text, aspect_text, walls, scene_spec))

    def as_json_lines(record, report, store):
        return [json.dumps(result_json(record, store), indent=1)]
    run_and_write(study, runner, out, name, lines=as_json_lines if as_json else None,
                  say_where=not as_json)


@click.command("plan")
@click.argument("scene")
@click.option("--tolerance", default="1%", show_default=True,
              help="Relative error allowed on Nu, u_max and v_max (e.g. 0.5% or 0.005).")
@click.option("--run", "do_run", is_flag=True, help="Run the plan and check what it achieved.")
@click.option("--explore", is_flag=True, help="With no usable data, run a small refinement "
              "(the cheapest-looking solver's first three ladder steps) first.")
@with_runner
def plan_cmd(scene, tolerance, do_run, explore, runner):
    """Which solver, mode and resolution meet a tolerance at the least measured cost."""
    sc = load_scene(scene)
    tol = parse_fraction(tolerance)
    plan = explore_and_plan(sc, tol, runner, explore, echo=click.echo)
    for line in plan.lines():
        click.echo(line)
    if do_run:
        for line in run_plan(plan, sc, tol, runner):
            click.echo(line)


@click.command("coverage")
@click.option("--solvers", "solver_list", default=None,
              help="Comma-separated solver names (default: every available in-house "
                   "solver; the adapters of external codes run when named).")
@click.option("--ra", "ra_text", default="1e3,1e4,1e5,1e6", show_default=True,
              help="Ra values (the literature's square).")
@click.option("--resolutions", default=None,
              help="Per solver ladders of two or more: fd=41/81,fem=16/24 (default: the first "
                   "two steps of each solver's ladder).")
@name_option
@out_option
@with_runner
def coverage_cmd(solver_list, ra_text, resolutions, name, out, runner):
    """Whether the error bars hold: coverage and sharpness of every solver's bars against
    the in-house reference of each scene."""
    solvers = parse_solvers(solver_list)
    spec = ResolutionSpec.parse(resolutions, "--resolutions")
    spec.check_solvers(solvers)
    if name is None:
        name = name_from_options("coverage", ("solver_list", "ra_text", "resolutions"))
    run_and_write(CoverageStudy(solvers, parse_numbers(ra_text, "--ra", 0),
                                {s: spec.ladder(s) for s in solvers if spec.ladder(s)}),
                  runner, out, name)

