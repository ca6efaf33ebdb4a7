"""`cavitybench cycle`: every transient solver judged on a limit cycle past the onset (issue 33).

Just past the Hopf bifurcation of the steady flow, one complex pair of eigenvalues grows and the
flow settles on a limit cycle: the hot-wall Nu oscillates at an angular frequency near the
pair's, with an amplitude set by the nonlinear saturation. That regime tests a time scheme
hardest. Numerical damping can kill the weakly growing oscillation (the flow then goes steady),
a phase error shifts its frequency, and a noisy method can excite modes that should not grow.

The study runs, from the seed's initial state (rest, T = 1 - x) to the periodic state:

- the reference: the spectral solver at ``reference_resolutions`` and ``reference_steps``
  (its time-step option), the finest run the reference value; its bar the time step's
  grid convergence index at its observed order, the last refinement in degree and the
  cycle's own spread, in quadrature (:func:`reference_values`);
- every other solver at each of its resolutions and time steps.

Each run stops once its history has settled on the cycle (the one criterion,
:func:`cavitybench.numerics.periodic.limit_cycle`), or ends ``not_periodic`` at ``t_end``.
The report gives each run's errors in frequency, amplitude and mean Nu against the reference,
the cheapest run of each solver within 1 % in frequency, and what went wrong where a solver
found no cycle: the oscillation decayed (numerical damping), or it never settled (noise or a
second mode).
"""

from __future__ import annotations

import dataclasses
import math

from cavitybench.api import arrays as names
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.numerics.periodic import limit_cycle, spectral_peaks
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.scenes import cycle_scene

#: The limit cycle's values a run is judged on.
METRICS = ("cycle_frequency", "cycle_amplitude", "nu_hot_mean")

#: The default resolutions and time-step values of each solver at Ra = 2.15e6 (conducting
#: walls, period 3.2e-3). fem's default dt (1e-3) is for reaching a steady state; here its
#: steps are a twentieth and a fortieth of a period.
DEFAULT_RESOLUTIONS = {"fem": [16, 24], "fd": [41, 81], "grid-isph": [41, 61]}
DEFAULT_STEPS = {"fem": [1e-4, 5e-5], "fd": [1e-6, 1e-7], "grid-isph": [0.5, 0.25]}


@dataclasses.dataclass
class CycleStudy(Study):
    """Transient solvers on the limit cycle of one scene past the onset.

    Parameters
    ----------
    solvers : list of str
        The solvers judged (transient-capable; the reference solver is always run).
    ra, pr, aspect, horizontal_walls :
        The scene: past the onset of its steady flow.
    resolutions : dict
        {solver: [resolution, ...]}; :data:`DEFAULT_RESOLUTIONS`, else the solver's default.
    time_steps : dict
        {solver: [value of its time-step option, ...]}; :data:`DEFAULT_STEPS`, else the
        option's default and its refinement (the option's ``refine_factor``).
    t_end, history_interval, cycle_tol :
        Of every run's scene (:func:`~cavitybench.studies.scenes.cycle_scene`).
    reference_resolutions, reference_steps :
        The spectral runs that make the reference: the first resolution with every step,
        the last step with every resolution; the last of both is the reference value
        (:func:`reference_values`).
    """

    solvers: list = dataclasses.field(default_factory=lambda: ["fem", "fd", "grid-isph"])
    ra: float = 2.15e6
    pr: float = 0.71
    aspect: float = 1.0
    horizontal_walls: str = "conducting"
    resolutions: dict = dataclasses.field(default_factory=dict)
    time_steps: dict = dataclasses.field(default_factory=dict)
    t_end: float = 2.0
    history_interval: float = 5e-5
    cycle_tol: float = 1e-4
    reference: str = "spectral"
    reference_resolutions: list = dataclasses.field(default_factory=lambda: [40, 48])
    # cfl 0.15 and 0.1 give dt = 1e-5 and 6.25e-6 at degree 40 (history 5e-5)
    reference_steps: list = dataclasses.field(default_factory=lambda: [0.15, 0.1])

    kind = "cycle"
    answer_tables = ("Limit cycle per run", "Cost to 1 %")

    def __post_init__(self):
        unknown = [s for s in self.solvers if s not in registry.available_solvers()]
        if unknown:
            raise InputError("--solvers", unknown[0], f"one of {registry.available_solvers()}")
        for s in [*self.solvers, self.reference]:
            cls = registry.get_solver_class(s)
            if "transient" not in cls.capabilities.modes:
                raise InputError("--solvers", s, "a solver with a transient mode")
            if cls.time_step_option() is None:
                raise InputError("--solvers", s, "a solver with a time-step option")
        self.solvers = [s for s in self.solvers if s != self.reference]
        self.resolutions = {s: [int(n) for n in self.resolutions.get(
            s, DEFAULT_RESOLUTIONS.get(s, [registry.get_solver_class(s).default_resolution]))]
            for s in self.solvers}
        self.time_steps = {s: [float(v) for v in self.time_steps.get(s) or self._steps(s)]
                           for s in self.solvers}
        for name, values in (("--reference-resolutions", self.reference_resolutions),
                             ("--reference-steps", self.reference_steps)):
            if not values:
                raise InputError(name, values, "at least one value")
        if sorted(self.reference_steps, reverse=True) != list(self.reference_steps):
            raise InputError("--reference-steps", self.reference_steps,
                             "values from the largest step to the smallest (the last is the "
                             "reference's)")
        self._scene()  # the scene's fields checked now

    def _steps(self, s: str) -> list:
        if s in DEFAULT_STEPS:
            return DEFAULT_STEPS[s]
        spec = registry.get_solver_class(s).time_step_option()
        return [float(spec.default), float(spec.time_step_value(0.5))]

    def _scene(self):
        return cycle_scene(self.ra, self.pr, self.aspect, self.horizontal_walls, self.t_end,
                           self.history_interval, self.cycle_tol)

    def stem(self) -> str:
        return f"cycle-{self.horizontal_walls}-ra{ra_tag(self.ra)}"

    def _case(self, solver: str, n: int, step: float) -> Case:
        name = registry.get_solver_class(solver).time_step_option().name
        return Case(solver, self._scene(), n, {name: step})

    def reference_cases(self) -> list:
        first, last = self.reference_resolutions[0], self.reference_steps[-1]
        pairs = [(first, s) for s in self.reference_steps]
        pairs += [(n, last) for n in self.reference_resolutions[1:]]
        return [self._case(self.reference, n, s) for n, s in pairs]

    def cases(self) -> list:
        return self.reference_cases() + [self._case(s, n, v) for s in self.solvers
                                         for n in self.resolutions[s]
                                         for v in self.time_steps[s]]

    @classmethod
    def render(cls, record, store) -> Report:
        return build_cycle_report(record.params, store.records(record.keys), store)


def reference_values(rows: list[dict]) -> dict:
    """{metric: (value, uncertainty)} of the reference from its runs
    (:meth:`CycleStudy.reference_cases`): the value of the finest run, at the highest
    resolution and its smallest time step. Its bar is made from three parts in quadrature:

    - the time step's: at the resolution run with several steps, the three smallest give
      the observed order p and the grid convergence index of the smallest, 1.25 |f1 - f2| /
      (r^p - 1) (:func:`~cavitybench.analysis.convergence.three_grid`; Celik et al. 2008),
      scaled to the finest run's step as h^p; with two steps, or no monotone order, the
      change between the two smallest;
    - the resolution's: the change between the two highest resolutions at the smallest step;
    - the finest run's own spread over its cycles.

    A step is the run's ``dt`` where it records one, else its time-step option's value.
    None for a metric where a reference run found no cycle."""
    if not rows:
        return {m: None for m in METRICS}

    def dt(r):
        return float((r.get("run_extra") or {}).get("dt") or step_of(r))

    finest = finest_run(rows)
    by_n: dict = {}
    for r in rows:
        by_n.setdefault(int(r["resolution"]), []).append(r)
    in_time = next((sorted(g, key=step_of)[:3] for g in by_n.values() if len(g) >= 2), [])
    in_space = sorted((r for r in rows if step_of(r) == step_of(finest)),
                      key=lambda r: -int(r["resolution"]))[:2]
    out = {}
    for m in METRICS:
        if any(r.get(m) is None for r in rows):
            out[m] = None
            continue
        parts = [time_part(in_time, m, dt, dt(finest))] if len(in_time) >= 2 else []
        if len(in_space) == 2:
            parts.append(abs(float(in_space[0][m]) - float(in_space[1][m])))
        parts.append((finest.get("uncertainty") or {}).get(m) or 0.0)
        out[m] = (float(finest[m]), math.hypot(*parts))
    return out


def step_of(row: dict) -> float:
    """The value of the time-step option a row ran with (its solver's default if not given)."""
    spec = registry.get_solver_class(row["solver"]).time_step_option()
    return float((row.get("options") or {}).get(spec.name, spec.default))


def finest_run(rows: list[dict]) -> dict:
    """The run at the highest resolution and, there, the smallest time step."""
    return max(rows, key=lambda r: (int(r["resolution"]), -step_of(r)))


def time_part(runs: list[dict], m: str, dt, h_finest: float) -> float:
    """The time step's part of the reference's bar on ``m`` (:func:`reference_values`), from
    the runs of one resolution, smallest step first."""
    from cavitybench.analysis.convergence import three_grid

    change = abs(float(runs[0][m]) - float(runs[1][m]))
    if len(runs) < 3:
        return change
    found = three_grid([dt(r) for r in runs], [float(r[m]) for r in runs])
    if found.behaviour != "monotone" or found.gci_fine is None:
        return change
    h1 = min(dt(r) for r in runs)
    return found.gci_fine * abs(found.f[0]) * (min(h_finest, h1) / h1) ** found.order


def misbehaviour(row: dict, siblings: list[dict] = ()) -> str:
    """What a run that found no limit cycle did instead, in words, from its status and its
    cycle criterion's verdict. ``siblings``: the runs of the same solver and resolution. A
    decaying oscillation is the time step's numerical damping where a smaller step (a smaller
    value of the time-step option: every such option refines downwards) finds the cycle or
    is still approaching it; where none does, the discretisation's own onset may lie above
    the scene's Ra."""
    status, cyc = row.get("status"), row.get("cycle_status")
    if status == "converged" and row.get("cycle_frequency") is not None:
        return ""
    if status == "diverged":
        return "diverged"
    if cyc in ("steady", "decaying"):
        finer = [r for r in siblings if step_of(r) < step_of(row)]
        if any(r.get("cycle_frequency") is not None or r.get("cycle_status") == "approaching"
               for r in finer):
            return ("the oscillation decays: the time step's numerical damping suppresses "
                    "the cycle (a smaller step sustains it)")
        return ("the oscillation decays: numerical damping, or this resolution's own onset "
                "lies above the scene's Ra" + ("" if finer else " (no smaller step run)"))
    if cyc == "too short":
        return "too few cycles by t_end"
    if cyc == "approaching":
        return ("still approaching its cycle at t_end: it settles slowly (a small net growth "
                "rate); a longer t_end finds it")
    if status == "not_periodic":
        return f"never settles on one cycle ({cyc}): noise or a second mode"
    return str(status)


def judged(p: dict, rows: list[dict]) -> tuple[dict, list, list]:
    """(reference values, reference rows, judged runs) of a stored cycle study: each judged
    run as {"row", "errors": {metric: relative error or None}}, in the study's order. The
    reference runs but its finest (the reference value itself) are judged too: their
    differences from the finest are measured errors, and one of them may be the cheapest
    way to a tolerance."""
    ref_rows = [r for r in rows if r["solver"] == p["reference"]]
    ref = reference_values(ref_rows)
    value = finest_run(ref_rows)["key"] if ref_rows else None
    runs = [{"row": r, "errors": {m: _rel(r.get(m), ref.get(m)) for m in METRICS}}
            for r in rows if r["key"] != value]
    return ref, ref_rows, runs


def cheapest_within(runs: list, tolerance: float, metrics=("cycle_frequency",)):
    """The judged run of least wall time whose errors in ``metrics`` are all within
    ``tolerance``, or None."""
    ok = [j for j in runs if all(j["errors"].get(m) is not None
                                 and abs(j["errors"][m]) < tolerance for m in metrics)]
    return min(ok, key=lambda j: j["row"].get("wall_s") or math.inf, default=None)


def build_cycle_report(p: dict, rows: list[dict], store) -> Report:
    """The stored cycle study's tables and figures."""
    ref, ref_rows, runs = judged(p, rows)
    head = ["solver", "resolution", "time step", "status", "t settled", "cycles",
            "omega", "omega error", "amplitude", "amplitude error", "mean Nu", "mean Nu error",
            "spectrum: strongest omega", "next peak (power)", "wall s", "what went wrong"]
    table, cost = [], []
    arrays = {r["key"]: store.arrays(r["key"]) for r in rows}
    rows = [_rejudged(r, arrays[r["key"]], p["cycle_tol"]) for r in rows]
    for r in rows:
        line = [r["solver"], str(r["resolution"]), _step_text(r), r["status"],
                fmt(r.get("cycle_settled_at"), 4), fmt(r.get("cycle_cycles"), 3)]
        cycled = r.get("cycle_frequency") is not None
        for m in METRICS:
            # without a cycle the row's mean Nu is its last value, not a mean over cycles
            v = r.get(m) if cycled else None
            u = (r.get("uncertainty") or {}).get(m)
            line.append("—" if v is None else fmt(v, 7) + ("" if u is None else f" ± {u:.2g}"))
            line.append(_error(v, ref.get(m)))
        line += _spectrum(arrays[r["key"]], ref.get("cycle_frequency"))
        line += [fmt(r.get("wall_s"), 3), misbehaviour(r, [
            q for q in rows if (q["solver"], q["resolution"]) == (r["solver"], r["resolution"])])]
        table.append(line)
    for s in dict.fromkeys(j["row"]["solver"] for j in runs):
        best = cheapest_within([j for j in runs if j["row"]["solver"] == s], 0.01)
        cost.append([s, "none of its runs" if best is None else
                     f"{best['row']['resolution']}, {_step_text(best['row'])}",
                     "—" if best is None else fmt(best["row"].get("wall_s"), 3),
                     "—" if best is None else _error(best["row"]["cycle_frequency"],
                                                      ref["cycle_frequency"])])
    intro = [(f"Ra = {p['ra']:.6g}, Pr = {p['pr']:g}, aspect {p['aspect']:g}, "
              f"{p['horizontal_walls']} horizontal walls, from rest with T = 1 - x; each run "
              "stops once its hot-wall Nu has settled on a limit cycle (successive cycles "
              f"agree within {p['cycle_tol']:g}) or at t = {p['t_end']:g}. omega is the "
              "cycle's angular frequency (units alpha / L^2), the amplitude half its "
              "peak-to-peak, the mean over whole cycles.")]
    if all(ref.get(m) for m in METRICS):
        intro.append("Reference (" + p["reference"] + " " + ", ".join(
            f"{r['resolution']} {_step_text(r)}" for r in ref_rows) + "): " + ", ".join(
            f"{m} {ref[m][0]:.7g} ± {ref[m][1]:.2g}" for m in METRICS) + " (the finest run; "
            "its bar: the time step's GCI at the order the reference's steps observe, else "
            "the change of the last step; the change of the last degree; its own spread "
            "over the cycles; in quadrature).")
    else:
        intro.append("No reference: a reference run found no limit cycle.")
    tables = [Table("Limit cycle per run", head, table, notes=[
        ("Errors are relative to the reference. The ± is each run's own spread over its "
         "settled cycles (95 %); the time-step error shows in the change between a solver's "
         "rows.")]),
              Table("Cost to 1 % in omega", ["solver", "cheapest run within 1 %", "wall s",
                                             "its omega error"], cost)]
    omega = ref["cycle_frequency"][0] if ref.get("cycle_frequency") else None
    points = [(j["row"]["solver"], f"{j['row']['resolution']}, {_step_text(j['row'])}",
               j["errors"]["cycle_frequency"], j["errors"]["cycle_amplitude"]) for j in runs
              if j["errors"]["cycle_frequency"] is not None
              and j["errors"]["cycle_amplitude"] is not None]
    # the waveforms: each solver and resolution at its smallest time step, the reference first
    smallest = {}
    for r in rows:
        held = smallest.get((r["solver"], r["resolution"]))
        if held is None or step_of(r) < step_of(held):
            smallest[(r["solver"], r["resolution"])] = r
    waves = [(r["solver"], f"{r['solver']} {r['resolution']}, {_step_text(r)}",
              arrays[r["key"]]) for r in smallest.values()]
    figures = [f for f in (
        plots.cycle_errors(points, "Limit cycle: amplitude error against frequency error"),
        plots.cycle_waveforms(waves, omega, "Hot-wall Nu over the last three periods"))
        if f is not None]
    return Report(title=f"cavitybench limit cycle: Ra = {p['ra']:.6g}, "
                        f"{p['horizontal_walls']} walls", intro=intro, tables=tables,
                  figures=figures)


def _rejudged(row: dict, arrays: dict, tol: float) -> dict:
    """The row with the criterion's verdict on a run that found no cycle taken again from
    its stored history (:func:`~cavitybench.numerics.periodic.limit_cycle`), so that a store
    written before a verdict was added (``approaching``) reads as the criterion says now."""
    if row.get("cycle_frequency") is not None or names.HISTORY_T not in arrays:
        return row
    found = limit_cycle(arrays[names.HISTORY_T], arrays[names.HISTORY_NU_HOT], tol=tol)
    return {**row, "cycle_status": found.status}


def _spectrum(arrays: dict, ref) -> list[str]:
    """The two spectrum cells of a run (:func:`spectral_peaks` of its stored history)."""
    peaks = spectral_peaks(arrays.get(names.HISTORY_T, []), arrays.get(names.HISTORY_NU_HOT, []))
    if not peaks:
        return ["—", "—"]
    first = f"{peaks[0].omega:.5g} ({_error(peaks[0].omega, ref)})"
    second = "—" if len(peaks) < 2 else f"{peaks[1].omega:.5g} ({peaks[1].power:.2g})"
    return [first, second]


def _step_text(row: dict) -> str:
    return f"{registry.get_solver_class(row['solver']).time_step_option().name} {step_of(row):g}"


def _rel(value, ref):
    if value is None or ref is None or ref[0] == 0:
        return None
    return float(value) / ref[0] - 1.0


def _error(value, ref) -> str:
    e = _rel(value, ref)
    return "—" if e is None else f"{100 * e:+.3g} %"
