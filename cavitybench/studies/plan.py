"""`cavitybench plan`: the cheapest measured way to get what a scene asks for, within a tolerance.

Every stored run of the same scene (same physics, default options, converged; from compare,
refine, sweep or an earlier plan) is evidence. For every solver that can run the scene:

1. each run's error bound on every wanted metric (:data:`PLAN_METRICS`) is, where the scene
   has a reference (:func:`cavitybench.analysis.reference.reference_for`: the literature, else the
   scene's stored in-house reference), the measured |f / f_ref - 1| plus the reference's and
   the run's own relative uncertainties in quadrature (a time average's noise); else, with
   three or more resolutions, the GCI-style estimate Fs |f - f_ext| / |f_ext| of the Richardson
   extrapolation of the finest three (Celik et al. 2008);
2. the cheapest stored run whose bounds all meet the tolerance is the solver's candidate;
3. where no stored run meets it, the resolution that should: the finest bounded run's worst
   ratio (bound / tolerance) shrunk at the solver's formal order, h_new = h (tol / e)^(1/p)
   (an exponentially converging solver: a quarter more points per step), with its cost the
   finest run's wall time scaled by the solver's cost model (:mod:`cavitybench.api.cost`); such a
   candidate is marked *predicted*.

The solver with the least measured (else predicted) wall time wins; ``--run`` runs it and
judges what it achieved against the reference, ``--explore`` first makes the data the plan
lacks (a short refinement where a solver has nothing; the predicted resolution where the
stored runs fall short, until a run meets the tolerance).

A steady plan also answers whether the steady state is what the flow does
(:mod:`cavitybench.analysis.stability`). Past a known onset of unsteadiness it is refused,
with the transient run to make instead. Where no onset is known for the scene's Pr, aspect
and walls and no stored run's eigenvalues decide it, the stability is a question:
``--explore`` computes the leading eigenvalues (the solver preferred for ``eigenvalues``,
FEM, at its default resolution, then twice it while the growth rate stays within its
uncertainty of zero), and without ``--explore`` the plan says how to answer it, by those
eigenvalues or by a transient check.

Past the onset the evidence is a stored limit-cycle study of the same physics and Ra
(:mod:`cavitybench.studies.cycle`): the plan names its cheapest run whose errors in the cycle's
frequency and amplitude against the study's reference meet the tolerance, both for a steady
scene it refuses and for a transient scene that asks for its ``cycle``.

What the scene asks for sets the mode: steady metrics only -> a steady solve (solvers that
have a Newton method use it); ``history`` wanted (mode transient) -> a time march, chosen on
the same spatial error estimates (the time-step error of the history is a separate check, see
the transient report).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from cavitybench.analysis.convergence import three_grid
from cavitybench.analysis.reference import reference_for
from cavitybench.analysis.stability import UNKNOWN, UNSTABLE, physical_verdict
from cavitybench.analysis.uncertainty import estimate_errors, run_uncertainty
from cavitybench.api.scene import TRANSIENT_OUTPUTS, physical_part
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.harness.runner import Case
from cavitybench.numerics.eigen import computes_eigenvalues
from cavitybench.plugins import registry
from cavitybench.plugins.registry import preferred_solver
from cavitybench.studies.onset import physical_onset

#: Metrics a plan guarantees for a steady scene (the Table 1 headline quantities).
PLAN_METRICS = ("nu_hot_mean", "u_max", "v_max")

#: The most extra resolutions ``--explore`` adds to reach the tolerance.
EXPLORE_STEPS = 3


@dataclass
class Candidate:
    solver: str
    resolution: int | None
    wall_s: float | None
    estimates: dict = field(default_factory=dict)
    note: str = ""
    #: how the estimates were obtained: "measured" (against a reference), "GCI" or "predicted"
    basis: str = ""
    #: the solver options of the run measured (a limit cycle's time step), where they matter
    options: dict = field(default_factory=dict)

    @property
    def usable(self) -> bool:
        return self.resolution is not None and not self.note


@dataclass
class Plan:
    scene_name: str
    tolerance: float
    mode: str
    chosen: Candidate | None
    candidates: list
    advice: str
    #: (verdict, evidence) of the steady state's physical stability; None for a transient plan
    stability: tuple | None = None

    def lines(self) -> list[str]:
        out = [f"plan for {self.scene_name} ({self.mode}), tolerance {100 * self.tolerance:g} %:"]
        if self.stability is not None:
            out.append(f"stability: {self.stability[0]} ({self.stability[1]})")
        for c in self.candidates:
            est = ", ".join(f"{k} {100 * v:.3g} %" for k, v in c.estimates.items())
            cost = "predicted " if c.basis == "predicted" else ""
            out.append(f"  {c.solver:<16} " + (
                f"resolution {c.resolution}: {cost}{c.wall_s:.3g} s; error bound ({c.basis}) "
                f"{est}" if c.resolution else "") + (f" {c.note}" if c.note else ""))
        if self.chosen:
            c = self.chosen
            out.append(f"chosen: {c.solver} at resolution {c.resolution} ("
                       + ("predicted" if c.basis == "predicted" else "measured")
                       + f" {c.wall_s:.3g} s)")
            out.append("why: the cheapest run whose error bound meets the tolerance on every "
                       "metric (a bound measured against the reference where the scene has "
                       "one, else a GCI estimate of a stored refinement"
                       + ("; no stored run meets it, so the resolution is predicted from the "
                          "finest one at the solver's formal order: `--run` checks it"
                          if c.basis == "predicted" else "") + ")")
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
           if r["solver"] == solver and r["status"] == Status.CONVERGED
           and r["scene"].get("mode") == "steady" and _physics(r["scene"]) == want
           and cls.key_options(r["options"]) == defaults and not r.get("repeat")]
    # one row per resolution (the first)
    by = {}
    for r in out:
        by.setdefault(int(r["resolution"]), r)
    return [by[k] for k in sorted(by)]


def measured_bounds(row: dict, scene, store_root) -> dict:
    """metric -> |f / f_ref - 1| + hypot(u_ref, u_run) (relative) for the metrics the scene
    has a usable reference for."""
    out = {}
    for m in PLAN_METRICS:
        ref = reference_for(scene.key_dict(), m, store_root)
        if ref is None or not ref.usable_as_criterion or row.get(m) is None:
            continue
        u_run = run_uncertainty(row, m)[0] or 0.0
        out[m] = abs(row[m] / ref.value - 1) + math.hypot(ref.uncertainty / abs(ref.value),
                                                          u_run / abs(ref.value))
    return out


def error_bounds(rows: list[dict], scene, store_root) -> dict[int, tuple[dict, str]]:
    """resolution -> (metric -> bound, basis) for every row whose every plan metric is
    bounded: measured against the reference where it can be, else by the GCI estimate."""
    gci = estimate_errors(rows) or {}
    out = {}
    for r in rows:
        n = int(r["resolution"])
        measured = measured_bounds(r, scene, store_root)
        ladder = {m: gci.get(n, {}).get(m) for m in PLAN_METRICS}
        own = _own_bounds(r)
        bounds = {m: measured.get(m, ladder[m] if ladder[m] is not None else own.get(m))
                  for m in PLAN_METRICS}
        if all(v is not None for v in bounds.values()):
            used = {"measured" if m in measured else "GCI" if ladder[m] is not None
                    else "own estimate" for m in PLAN_METRICS}
            out[n] = (bounds, " + ".join(b for b in ("measured", "GCI", "own estimate")
                                          if b in used))
    return out


def _own_bounds(row: dict) -> dict:
    """metric -> the row's own relative uncertainty (its discretisation estimate from a
    companion run, :mod:`cavitybench.analysis.estimate`), where it has one."""
    out = {}
    for m in PLAN_METRICS:
        v, u = row.get(m), (row.get("uncertainty") or {}).get(m)
        if v and u is not None:
            out[m] = abs(u / v)
    return out


def why_no_estimate(rows: list[dict]) -> str:
    """Why the stored rows of a solver bound no error: too few resolutions, or a finest
    triple that converges in no way a GCI can use (divergent, undefined)."""
    if len(rows) < 3:
        return (f"{len(rows)} converged run(s) of this scene stored, none against a reference "
                "or with its own error estimate, and fewer than 3 resolutions for a GCI "
                "estimate")
    fine3 = sorted(rows, key=lambda r: -r["h_eff"])[-3:]
    ladder = "/".join(str(r["resolution"]) for r in fine3)
    for m in PLAN_METRICS:
        vals = [r.get(m) for r in fine3]
        if any(v is None for v in vals):
            return f"{m} missing from a run of the finest three ({ladder})"
        res = three_grid([r["h_eff"] for r in fine3], vals)
        if res.behaviour not in ("monotone", "oscillatory", "converged"):
            return (f"the finest three runs ({ladder}) are {res.behaviour} in {m}: no GCI "
                    "estimate")
    return f"no usable estimate from the finest three runs ({ladder})"


def predicted_wall(cls, scene, finest: dict, n_new: int) -> float:
    """The wall time of a run at ``n_new``: the finest stored run's, scaled by the solver's
    cost model (:mod:`cavitybench.api.cost`; t ~ N^3 for a solver without one)."""
    n, wall = int(finest["resolution"]), finest["wall_s"]
    model = cls.cost_model
    if model is None:
        return wall * (n_new / n) ** 3
    aspect = float(scene.aspect)
    return wall * model.seconds(n_new, aspect) / model.seconds(n, aspect)


def predicted_resolution(cls, n: int, bounds: dict, tolerance: float) -> int:
    """The resolution at which the bounds of a run at ``n`` should fall to ``tolerance``:
    h shrunk by (tol / e)^(1/p) at each metric's formal order (10 % margin), or a quarter
    more points for an exponentially converging solver; the parity of the solver's ladder
    kept (node counts 21, 41, 81 stay odd)."""
    if cls.convergence == "exponential":
        target = math.ceil(1.25 * n)
    else:
        ratio = max((bounds[m] / tolerance) ** (1 / cls.order_of(m)) for m in bounds)
        target = math.ceil(1.1 * ratio * n)
    target = max(target, n + 1)
    parities = {k % 2 for k in cls.refinement_ladder}
    if len(parities) == 1 and target % 2 != parities.pop():
        target += 1
    return target


def make_plan(records: list[dict], scene, tolerance: float, store_root=None) -> Plan:
    """The plan for ``scene`` at ``tolerance`` from the stored rows ``records`` (references
    of scenes outside the literature from the store at ``store_root``)."""
    wants_history = scene.mode == "transient" or "history" in scene.outputs
    names = list(registry.available_solvers())
    candidates = [_candidate(s, records, scene, tolerance, store_root) for s in names]
    measured = [c for c in candidates if c.usable and c.basis != "predicted"]
    predicted = [c for c in candidates if c.usable and c.basis == "predicted"]
    chosen = min(measured or predicted, key=lambda c: c.wall_s) if measured or predicted \
        else None
    return Plan(scene.name, tolerance, "transient" if wants_history else "steady", chosen,
                candidates, _advice(chosen, wants_history, names, scene))


def _advice(chosen, wants_history: bool, names: list[str], scene) -> str:
    if chosen is not None:
        return "mode: " + ("transient march (the scene asks for the history)" if wants_history
                           else "steady solve (only steady outputs are asked for)")
    first = preferred_solver("explore", names)
    ladder = registry.get_solver_class(first).refinement_ladder[:3]
    fields = "".join(f" --{flag} {value:g}" if isinstance(value, float) else f" --{flag} {value}"
                     for flag, value, default in (("pr", scene.pr, 0.71),
                                                  ("aspect", scene.aspect, 1.0),
                                                  ("walls", scene.horizontal_walls, "adiabatic"))
                     if value != default)
    return (f"no stored data bounds the error: run a refinement first, e.g. "
            f"`cavitybench refine --solver {first} --ra {scene.ra:g}{fields} --resolutions "
            f"{','.join(map(str, ladder))}` (or use --explore)")


def _candidate(s: str, records: list[dict], scene, tolerance: float, store_root) -> Candidate:
    """What the stored rows say solver ``s`` would take to meet ``tolerance``: its cheapest
    measured resolution that meets it, else a predicted one, else why not."""
    cls = registry.get_solver_class(s)
    why = cls().why_not(scene)
    if why:
        return Candidate(s, None, None, note=f"cannot: {why}")
    rows = same_scene_rows(records, scene, s)
    bounds = error_bounds(rows, scene, store_root)
    if not bounds:
        return Candidate(s, None, None, note=f"no estimate: {why_no_estimate(rows)}")
    by_n = {int(r["resolution"]): r for r in rows}
    ok = [n for n, (b, _) in bounds.items() if all(v <= tolerance for v in b.values())]
    if ok:
        n = min(ok, key=lambda k: by_n[k]["wall_s"])
        return Candidate(s, n, by_n[n]["wall_s"], bounds[n][0], basis=bounds[n][1])
    finest = max(bounds)
    n_new = predicted_resolution(cls, finest, bounds[finest][0], tolerance)
    try:
        cls.check_resolution(n_new)
    except Exception as exc:  # above the solver's ceiling
        return Candidate(s, finest, by_n[finest]["wall_s"], bounds[finest][0],
                         note=f"(misses the tolerance; {n_new} needed: {exc})",
                         basis=bounds[finest][1])
    wall = predicted_wall(cls, scene, by_n[finest], n_new)
    return Candidate(s, n_new, wall, {m: tolerance for m in PLAN_METRICS}, basis="predicted")


def check_against_reference(row: dict, scene, store_root=None) -> dict:
    """Measured errors of a run against the scene's references
    (:func:`cavitybench.analysis.reference.reference_for`)."""
    out = {}
    for m in PLAN_METRICS:
        ref = reference_for(scene.key_dict(), m, store_root)
        if ref is not None and row.get(m) is not None:
            out[m] = abs(row[m] / ref.value - 1)
    return out


def past_onset(scene, store, tolerance: float) -> Plan | None:
    """A refusal when ``scene`` asks for a steady state past its onset of unsteadiness
    (:func:`cavitybench.studies.onset.physical_onset`), with the transient run to make
    instead (:func:`transient_check`)."""
    if scene.mode != "steady":
        return None
    found = physical_onset(scene.key_dict(), store, with_frequency=True)
    if found is None or scene.ra <= found[0]:
        return None
    ra_c, source, omega = found
    why = (f"Ra = {scene.ra:.4g} is past the onset of unsteadiness Ra_c = {ra_c:.4g} "
           f"({source})")
    return refusal(scene, tolerance, why, omega, store)


def refusal(scene, tolerance: float, why: str, omega: float | None, store=None) -> Plan:
    """The plan that refuses a steady solve for ``why``, with the transient run instead: the
    one a stored cycle study measured to meet the tolerance (:func:`cycle_plan`), else one
    whose step resolves the period (:func:`transient_check`)."""
    measured = None if store is None else cycle_plan(scene, store, tolerance)
    advice = (f"refused: {why}; a steady solve there finds the unstable branch, not the "
              f"flow. Run it transient instead: {transient_check(scene, omega)}.")
    if measured is not None:
        advice += "\n" + measured.advice
    return Plan(scene.name, tolerance, "transient (steady refused)",
                None if measured is None else measured.chosen,
                [] if measured is None else measured.candidates, advice, (UNSTABLE, why))


#: The limit cycle's values a plan past the onset must meet the tolerance on.
CYCLE_PLAN_METRICS = ("cycle_frequency", "cycle_amplitude")


def cycle_plan(scene, store, tolerance: float) -> Plan | None:
    """The plan for the limit cycle of ``scene`` from the store's cycle studies of the same
    Ra, Pr, aspect and walls (:mod:`cavitybench.studies.cycle`): per solver, its cheapest run
    whose errors in frequency and amplitude against the study's reference both meet
    ``tolerance``; the cheapest of those is chosen. None without such a study."""
    from cavitybench.studies.base import load_records
    from cavitybench.studies.cycle import cheapest_within, judged, step_of

    physics = (scene.ra, scene.pr, scene.aspect, scene.horizontal_walls)
    for record in load_records(store.root):
        p = record.params
        if record.kind != "cycle" or (p["ra"], p["pr"], p["aspect"],
                                      p["horizontal_walls"]) != physics:
            continue
        _, _, runs = judged(p, store.records(record.keys))
        candidates = []
        for s in dict.fromkeys(j["row"]["solver"] for j in runs):
            mine = [j for j in runs if j["row"]["solver"] == s]
            best = cheapest_within(mine, tolerance, CYCLE_PLAN_METRICS)
            if best is None:
                candidates.append(Candidate(s, None, None, note=(
                    f"no run of {record.stem} within {100 * tolerance:g} % in frequency and "
                    "amplitude")))
                continue
            r = best["row"]
            candidates.append(Candidate(
                s, int(r["resolution"]), r["wall_s"],
                {m: abs(best["errors"][m]) for m in CYCLE_PLAN_METRICS},
                basis=f"measured on the limit cycle, {record.stem}",
                options=dict(r.get("options") or {})))
        usable = [c for c in candidates if c.usable]
        chosen = min(usable, key=lambda c: c.wall_s, default=None)
        if chosen is None:
            advice = (f"no run of the cycle study {record.stem} meets {100 * tolerance:g} % in "
                      "both frequency and amplitude: refine its solvers further")
        else:
            name = registry.get_solver_class(chosen.solver).time_step_option().name
            step = step_of({"solver": chosen.solver, "options": chosen.options})
            advice = (f"limit cycle: {chosen.solver} at resolution {chosen.resolution} with "
                      f"{name} = {step:g}, as "
                      f"measured by {record.stem} (errors against its reference: frequency "
                      f"{100 * chosen.estimates['cycle_frequency']:.3g} %, amplitude "
                      f"{100 * chosen.estimates['cycle_amplitude']:.3g} %; "
                      f"{chosen.wall_s:.3g} s)")
        return Plan(scene.name, tolerance, "transient (limit cycle)", chosen, candidates,
                    advice)
    return None


def transient_check(scene, omega: float | None = None) -> str:
    """The transient run that shows whether the flow leaves its steady state: a time step of
    a fortieth of the period and a duration of a diffusive time (the start-up) plus 30
    periods. The period is 2 pi / omega, omega the frequency of a stored onset study or of
    a growing eigenvalue; without one, the buoyancy frequency sqrt(Ra Pr) (the upper end of
    the internal-wave frequencies, so the step is on the safe side)."""
    basis = "the instability's frequency" if omega else "the buoyancy frequency sqrt(Ra Pr)"
    omega = omega or math.sqrt(scene.ra * scene.pr)
    period = 2 * math.pi / omega
    dt, t_end = period / 40, 1.0 + 30 * period
    return (f"mode = 'transient', t_end = {t_end:.3g}, history_interval = {dt:.3g}, with a "
            f"time step of at most {dt:.3g} (1/40 of the period 2 pi / omega = "
            f"{period:.4g}, omega from {basis})")


def stored_stability(scene, store) -> tuple[str, str, float | None]:
    """(verdict, evidence, omega) of the scene's steady state from what the store holds: the
    decided eigenvalues of a stored steady run of the same physics and Ra (the one with the
    smallest uncertainties on its growth rates; omega its leading frequency, None for a real
    leading eigenvalue),
    else a known onset (:func:`cavitybench.studies.onset.physical_onset`), else unknown."""
    want = _physics(scene.key_dict())
    decided = []
    for r in store.records():
        if r["status"] != Status.CONVERGED or _physics(r["scene"]) != want:
            continue
        found = physical_verdict(r, None)
        rates = (r.get("discretisation") or {}).get("growth_rates")
        if found is not None and found[0] != UNKNOWN and rates:
            decided.append((max(float(e["u"]) for e in rates), found, r))
    if decided:
        _, (verdict, evidence), r = min(decided, key=lambda d: d[0])
        imag = abs(r["run_extra"]["eigenvalues"]["leading"][1])
        return verdict, f"{r['solver']} {r['resolution']}: {evidence}", imag or None
    found = physical_verdict({"status": Status.CONVERGED, "ra": scene.ra},
                             physical_onset(scene.key_dict(), store))
    if found[0] == UNKNOWN:
        return (UNKNOWN, "no known onset for this Pr, aspect ratio and walls, and no stored "
                "run's eigenvalues decide it", None)
    return (*found, None)


def eigen_solver(scene) -> str | None:
    """The solver that computes eigenvalues for ``scene`` (preferred for ``eigenvalues``),
    or None where no available one can."""
    able = [n for n in registry.available_solvers()
            if computes_eigenvalues(registry.get_solver_class(n))
            and registry.get_solver_class(n)().why_not(scene.with_(mode="steady")) is None]
    return preferred_solver("eigenvalues", able) if able else None


def unknown_advice(scene) -> str:
    """How to answer a steady state's unknown stability."""
    solver = eigen_solver(scene)
    ask = "" if solver is None else (
        f"`--explore` computes the leading eigenvalues ({solver}, or give the scene "
        "outputs = ['metrics', 'eigenvalues']); or ")
    return (f"stability unknown: answer it before trusting a steady solve. {ask}check it "
            f"in time: {transient_check(scene)}.")


def explore_stability(scene, runner, echo=print) -> tuple:
    """The leading eigenvalues of ``scene``'s steady state: the eigenvalue solver at its
    default resolution, then twice it while the growth rate is within its uncertainty of
    zero (at most :data:`EXPLORE_STEPS` runs). Returns :func:`stored_stability` after."""
    store = runner.result_store()
    solver = eigen_solver(scene)
    found = stored_stability(scene, store)
    if solver is None:
        return found
    cls = registry.get_solver_class(solver)
    asked = scene.with_(mode="steady", outputs=tuple(dict.fromkeys(
        (*scene.outputs, "metrics", "eigenvalues"))))
    n = cls.resolution_for(asked)
    for _ in range(EXPLORE_STEPS):
        echo(f"exploring the stability: {solver} at {n}, its leading eigenvalues")
        runner([Case(solver, asked, n)], "explore")
        found = stored_stability(scene, store)
        if found[0] != UNKNOWN:
            break
        n *= 2
        try:
            cls.check_resolution(n)
        except InputError:  # above the solver's ceiling
            break
    return found


def explore_and_plan(scene, tolerance: float, runner, explore: bool, echo=print) -> Plan:
    """The plan from the runner's store; with ``explore``, first the data it lacks: an
    unknown stability answered by eigenvalues (:func:`explore_stability`); where no solver
    has an error bound, a short refinement (the first three ladder steps) of the preferred
    solver; then, while the choice is only predicted, the predicted run (at most
    :data:`EXPLORE_STEPS` of them), so the plan ends on a measured choice where it can."""
    store = runner.result_store()
    refused = past_onset(scene, store, tolerance)
    if refused is not None:
        return refused
    if scene.mode == "transient" and "cycle" in scene.outputs:
        cycle = cycle_plan(scene, store, tolerance)
        if cycle is not None:
            return cycle
    stability = stored_stability(scene, store) if scene.mode == "steady" else None
    if stability is not None and stability[0] == UNKNOWN and explore:
        stability = explore_stability(scene, runner, echo)
    if stability is not None and stability[0] == UNSTABLE:
        return refusal(scene, tolerance, f"the steady state is physically unstable, "
                       f"{stability[1]}", stability[2], store)
    # the exploring runs are steady: without the outputs only a march gives
    steady = scene.with_(mode="steady", outputs=tuple(
        o for o in scene.outputs if o not in TRANSIENT_OUTPUTS))

    def planned():
        plan = make_plan(store.records(), scene, tolerance, store.root)
        if stability is not None:
            plan.stability = stability[:2]
            if stability[0] == UNKNOWN:
                plan.advice += "\n" + unknown_advice(scene)
        return plan
    plan = planned()
    if not explore:
        return plan
    if plan.chosen is None:
        first = preferred_solver("explore", registry.available_solvers())
        cls = registry.get_solver_class(first)
        cases = [Case(first, steady, n) for n in cls.refinement_ladder[:3]]
        echo(f"exploring: {first} at {', '.join(str(c.resolution) for c in cases)}")
        runner(cases, "explore")
        plan = planned()
    for _ in range(EXPLORE_STEPS):
        if plan.chosen is None or plan.chosen.basis != "predicted":
            break
        case = Case(plan.chosen.solver, steady, plan.chosen.resolution)
        echo(f"exploring: {case.solver_name} at {case.resolution} (predicted to meet the "
             "tolerance)")
        runner([case], "explore")
        plan = planned()
    return plan


def run_plan(plan: Plan, scene, tolerance: float, runner) -> list[str]:
    """Run the chosen case and say what it achieved: lines to print."""
    if plan.chosen is None:
        raise InputError("plan", scene.name, "a scene with stored runs that bound the error "
                         "(use --explore)")
    case = Case(plan.chosen.solver, scene, plan.chosen.resolution)
    row = runner([case], "plan")[case.key]
    lines = [f"result of {case.solver_name} at {case.resolution}: {row['status']} in "
             f"{row['wall_s']:.3g} s"]
    store = runner.result_store()
    bounds = error_bounds(same_scene_rows(store.records(), scene, case.solver_name), scene,
                          store.root)
    mine, basis = bounds.get(case.resolution, ({}, ""))
    lines += [f"  {m}: error bound ({basis}) {100 * mine[m]:.3g} % (tolerance "
              f"{100 * tolerance:g} %)" for m in PLAN_METRICS if m in mine]
    measured = check_against_reference(row, scene, store.root)
    lines += [f"  {m}: measured error against the reference {100 * e:.3g} %"
              for m, e in measured.items()]
    if measured:
        worst = max(measured.values())
        lines.append("achieved: " + ("within" if worst <= tolerance else "NOT within") +
                     f" the tolerance (worst measured {100 * worst:.3g} %)")
    elif mine:
        worst = max(mine.values())
        lines.append("achieved: " + ("within" if worst <= tolerance else "NOT within") +
                     f" the tolerance by its error bound ({basis}, worst {100 * worst:.3g} %; "
                     "the scene has no reference)")
    return lines
