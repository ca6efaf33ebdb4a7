"""`cavitybench plan`: the cheapest measured way to get what a scene asks for, within a tolerance.

From the refinement data in the store (runs of the same scene, default options, at three or
more resolutions), for every solver that can run the scene:

1. the error estimate of each run is |f - f_ext| / |f_ext| for every wanted metric, with f_ext
   the Richardson extrapolation of the finest three grids (Celik et al. 2008); where those
   converge oscillatorily or without an order, the solver has no estimate and is not chosen;
2. the cheapest stored resolution whose estimates all meet the tolerance is the candidate;
   the solver with the least measured wall time wins.

What the scene asks for sets the mode and the metrics: steady metrics only -> a steady solve
(solvers that have a Newton method use it); ``history`` wanted (mode transient) -> a time
march, chosen on the same spatial error estimates (the time-step error of the history is a
separate check, see the transient report). Without enough data the plan says which study to
run first; ``--explore`` runs a small refinement of the cheapest-looking solver itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from . import reference, registry
from .scene import physical_part
from .registry import preferred_solver
from .uncertainty import estimate_errors  # noqa: F401 - part of the plan API

#: Metrics a plan guarantees for a steady scene (the Table 1 headline quantities).
PLAN_METRICS = ("nu_hot_mean", "u_max", "v_max")


@dataclass
class Candidate:
    solver: str
    resolution: int | None
    wall_s: float | None
    estimates: dict = field(default_factory=dict)
    note: str = ""


@dataclass
class Plan:
    scene_name: str
    tolerance: float
    mode: str
    chosen: Candidate | None
    candidates: list
    advice: str

    def lines(self) -> list[str]:
        out = [f"plan for {self.scene_name} ({self.mode}), tolerance {100 * self.tolerance:g} %:"]
        for c in self.candidates:
            est = ", ".join(f"{k} {100 * v:.3g} %" for k, v in c.estimates.items())
            out.append(f"  {c.solver:<16} " + (f"resolution {c.resolution}: {c.wall_s:.3g} s; "
                                              f"estimated error {est}" if c.resolution else "")
                       + (f" {c.note}" if c.note else ""))
        if self.chosen:
            out.append(f"chosen: {self.chosen.solver} at resolution {self.chosen.resolution} "
                       f"(measured {self.chosen.wall_s:.3g} s)")
            out.append("why: of the stored resolutions, the coarsest-cost one whose GCI-based "
                       "error estimate meets the tolerance for every metric; of the solvers, "
                       "the one with the least measured wall time")
        out.append(self.advice)
        return out


def _physics(scene_dict: dict) -> dict:
    """What the spatial accuracy depends on (a transient scene uses its steady runs' data):
    the physical fields and the steady tolerance of the marching solvers."""
    return physical_part(scene_dict, ("steady_tol",))


def same_scene_rows(records: list[dict], scene, solver: str) -> list[dict]:
    """The converged steady runs of ``solver`` at its default options on the physics of
    ``scene``, one per resolution (the first), coarse to fine."""
    want = _physics(scene.key_dict())
    cls = registry.get_solver_class(solver)
    defaults = cls.key_options(cls.resolve_options({}))
    out = [r for r in records
           if r["solver"] == solver and r["status"] == "converged"
           and r["scene"].get("mode") == "steady" and _physics(r["scene"]) == want
           and cls.key_options(r["options"]) == defaults and not r.get("repeat")]
    # one row per resolution (the first)
    by = {}
    for r in out:
        by.setdefault(int(r["resolution"]), r)
    return [by[k] for k in sorted(by)]


def make_plan(records: list[dict], scene, tolerance: float) -> Plan:
    """The plan for ``scene`` at ``tolerance`` from the stored rows ``records``."""
    wants_history = scene.mode == "transient" or "history" in scene.outputs
    candidates, advice = [], ""
    names = [s for s in registry.available_solvers()]
    for s in names:
        cls = registry.get_solver_class(s)
        why = cls().why_not(scene)
        if why:
            candidates.append(Candidate(s, None, None, note=f"cannot: {why}"))
            continue
        rows = same_scene_rows(records, scene, s)
        est = estimate_errors(rows)
        if est is None:
            candidates.append(Candidate(s, None, None, note=(
                f"no estimate: {len(rows)} converged resolution(s) stored, need 3 with "
                "an error estimate")))
            continue
        ok = [r for r in rows if all(v <= tolerance for v in est[int(r["resolution"])].values())]
        if not ok:
            finest = rows[-1]
            candidates.append(Candidate(s, int(finest["resolution"]), finest["wall_s"],
                                        est[int(finest["resolution"])],
                                        note="(finest stored run misses the tolerance)"))
            continue
        best = min(ok, key=lambda r: r["wall_s"])
        candidates.append(Candidate(s, int(best["resolution"]), best["wall_s"],
                                    est[int(best["resolution"])]))
    meeting = [c for c in candidates if c.resolution and not c.note]
    chosen = min(meeting, key=lambda c: c.wall_s) if meeting else None
    if chosen is None:
        ladders = {s: registry.get_solver_class(s).refinement_ladder[:3] for s in names}
        first = preferred_solver("explore", names)
        advice = (f"no stored data meets the tolerance: run a refinement first, e.g. "
                  f"`cavitybench refine --solver {first} --ra {scene.ra:g} --resolutions "
                  f"{','.join(map(str, ladders[first]))}` (or use --explore)")
    else:
        advice = ("mode: " + ("transient march (the scene asks for the history)" if wants_history
                              else "steady solve (only steady outputs are asked for)"))
    return Plan(scene.name, tolerance, "transient" if wants_history else "steady", chosen,
                candidates, advice)


def check_against_reference(row: dict, ra: float) -> dict:
    """Measured errors of a run against the primary references."""
    out = {}
    for m in PLAN_METRICS:
        ref = reference.primary(ra, m)
        if ref is not None and row.get(m) is not None:
            out[m] = abs(row[m] / ref.value - 1)
    return out


def past_onset(scene, store, tolerance: float) -> Plan | None:
    """A refusal when ``scene`` asks for a steady state past its onset of unsteadiness
    (:func:`cavitybench.onset.physical_onset`), with the transient run to make instead: a time
    step of a fortieth of the period and a duration of a diffusive time (the start-up) plus 30
    periods. The period is 2 pi / omega_c of a stored onset study; without one, of the
    buoyancy frequency sqrt(Ra Pr) (the upper end of the internal-wave frequencies, so the
    step is on the safe side)."""
    import math

    from .onset import physical_onset

    if scene.mode != "steady":
        return None
    found = physical_onset(scene.key_dict(), store, with_frequency=True)
    if found is None or scene.ra <= found[0]:
        return None
    ra_c, source, omega = found
    basis = "the onset's frequency" if omega else "the buoyancy frequency sqrt(Ra Pr)"
    omega = omega or math.sqrt(scene.ra * scene.pr)
    period = 2 * math.pi / omega
    dt, t_end = period / 40, 1.0 + 30 * period
    advice = (f"refused: Ra = {scene.ra:.4g} is past the onset of unsteadiness Ra_c = "
              f"{ra_c:.4g} ({source}); a steady solve there finds the unstable branch, not the "
              f"flow. Run it transient instead: mode = 'transient', t_end = {t_end:.3g}, "
              f"history_interval = {dt:.3g}, with a time step of at most {dt:.3g} "
              f"(1/40 of the period 2 pi / omega = {period:.4g}, omega from {basis}).")
    return Plan(scene.name, tolerance, "transient (steady refused)", None, [], advice)


def explore_and_plan(scene, tolerance: float, runner, explore: bool, echo=print) -> Plan:
    """The plan from the runner's store; with ``explore`` and no usable data, first a small
    refinement (the first three ladder steps) of the first available solver."""
    from .runner import Case

    store = runner.result_store()
    refused = past_onset(scene, store, tolerance)
    if refused is not None:
        return refused
    plan = make_plan(store.records(), scene, tolerance)
    if plan.chosen is None and explore:
        names = registry.available_solvers()
        first = preferred_solver("explore", names)
        cls = registry.get_solver_class(first)
        cases = [Case(first, scene.with_(mode="steady"), n) for n in cls.refinement_ladder[:3]]
        echo(f"exploring: {first} at {', '.join(str(c.resolution) for c in cases)}")
        runner(cases, "explore")
        plan = make_plan(store.records(), scene, tolerance)
    return plan


def run_plan(plan: Plan, scene, tolerance: float, runner) -> list[str]:
    """Run the chosen case and say what it achieved: lines to print."""
    from .errors import InputError
    from .runner import Case

    if plan.chosen is None:
        raise InputError("plan", scene.name, "a scene with refinement data (use --explore)")
    case = Case(plan.chosen.solver, scene, plan.chosen.resolution)
    row = runner([case], "plan")[case.key]
    lines = [f"result of {case.solver_name} at {case.resolution}: {row['status']} in "
             f"{row['wall_s']:.3g} s"]
    est = estimate_errors(same_scene_rows(runner.result_store().records(), scene,
                                          case.solver_name)) or {}
    mine = est.get(case.resolution, {})
    lines += [f"  {m}: estimated error {100 * mine[m]:.3g} % (tolerance {100 * tolerance:g} %)"
              for m in PLAN_METRICS if m in mine]
    measured = check_against_reference(row, scene.ra)
    lines += [f"  {m}: measured error against the primary reference {100 * e:.3g} %"
              for m, e in measured.items()]
    if measured:
        worst = max(measured.values())
        lines.append("achieved: " + ("within" if worst <= tolerance else "NOT within") +
                     f" the tolerance (worst measured {100 * worst:.3g} %)")
    return lines
