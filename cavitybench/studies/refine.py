"""`cavitybench refine`: grid refinement of one solver at one Ra, with the Celik et al. (2008)
three-grid analysis (:mod:`cavitybench.analysis.convergence`) for every Table 1 metric.

Built from stored rows, so it re-renders without running anything.
"""

from __future__ import annotations

import dataclasses
import math

from cavitybench.analysis.convergence import (GEOMETRIC_RATIO, ORDER_TOLERANCE, TRIPLE_AGREEMENT,
                                              asymptotic_check, three_grid)
from cavitybench.analysis.reference import (PROFILES, load_reference, profile_axis, profile_errors,
                                            profile_method, reference_for)
from cavitybench.analysis.uncertainty import ROW_CELL_NOTE, row_cell
from cavitybench.api.metrics import QUANTITIES
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, fmt_int
from cavitybench.harness.runner import Case
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry
from cavitybench.plugins.registry import entry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.reference import ensure_references
from cavitybench.studies.scenes import check_study_fields, scene_label, scene_tag, study_scene


def _values_table(recs, ref_of, reference_run=lambda row: False) -> Table:
    """``reference_run(row)``: whether the row is the run the in-house reference was taken
    from (its value against itself is named, not judged)."""
    cols = ["quantity", "reference"] + [f"{r['resolution']} (h_eff {fmt(r['h_eff'], 3)})"
                                        for r in recs]
    rows = []
    for label, metric, locs in QUANTITIES:
        ref = ref_of(metric)
        line = [label, "—" if ref is None else f"{ref.value:.6g}"
                + _place(locs, (ref.location or {}).get) + f" ({ref.source})"]
        for r in recs:
            itself = ref is not None and ref.status.startswith("INHOUSE") and reference_run(r)
            cell = row_cell(r, metric, None if itself else ref)
            if r.get(metric) is not None:
                cell += (" (the reference)" if itself else "") + \
                    _place(locs, lambda c: r.get(f"{metric}_{c}"))
            line.append(cell)
        rows.append(line)
    return Table("Values on each grid (error against the primary reference)", cols, rows,
                 notes=[ROW_CELL_NOTE + " An extremum's place follows its value: it has to "
                        "converge too."])


def _place(locs, get) -> str:
    """", at y = 0.0297" for an extremum's coordinates (``get(coord)``), "" for none."""
    found = [(c, v) for c, v in ((c, get(c)) for c in locs) if isinstance(v, (int, float))]
    return ", at " + ", ".join(f"{c} = {v:.3g}" for c, v in found) if found else ""


def _triplet_row(label, trip, ref) -> list[str]:
    res = three_grid([p[0] for p in trip], [p[1] for p in trip])
    ext = res.extrapolated
    return [label, "/".join(str(p[2]) for p in trip), res.behaviour, fmt(res.order, 3),
            fmt(ext, 6),
            "—" if ext is None or ref is None else f"{100 * (ext / ref.value - 1):+.4f} %",
            "—" if res.gci_fine is None else f"{100 * res.gci_fine:.4f} %"]


def _formal_order(solver: str, metric: str) -> float | None:
    try:
        return registry.get_solver_class(solver).order_of(metric)
    except Exception:  # a plugin no longer installed: no formal order to check against
        return None


def _three_grid_table(ok, ref_of, solver) -> Table:
    rows = []
    for label, metric, _ in QUANTITIES:
        ref = ref_of(metric)
        pts = [(r["h_eff"], r[metric], r["resolution"]) for r in ok if r.get(metric) is not None]
        rows += [_triplet_row(label, pts[k:k + 3], ref) for k in range(len(pts) - 2)]
    missing = [] if rows else [f"Only {len(ok)} converged grid{'s' * (len(ok) != 1)}: a "
                               "three-grid analysis needs three, so no order, extrapolation "
                               "or GCI is given."]
    return Table("Three-grid analysis (Celik et al. 2008)",
                 ["quantity", "grids", "behaviour", "observed order", "extrapolated",
                  "extrapolated vs reference", "GCI fine"], rows, notes=missing + [
        "Observed order p from the fixed-point iteration for unequal refinement ratios; "
        "extrapolated value (r21^p f1 - f2)/(r21^p - 1); GCI fine = 1.25 |e21/f1| / (r21^p - 1). "
        "Oscillatory convergence (e32/e21 < 0) and divergence (no positive order fits) are "
        "reported as such, with no order."])


def _asymptotic_table(ok, solver) -> Table:
    exponential = registry.get_solver_class(solver).convergence == "exponential"
    rows = []
    for label, metric, _ in QUANTITIES:
        pts = [(r["h_eff"], r[metric]) for r in ok if r.get(metric) is not None]
        p_formal = _formal_order(solver, metric)
        if len(pts) < 3 or p_formal is None:
            continue
        convergence = registry.get_solver_class(solver).convergence
        check = asymptotic_check([p[0] for p in pts], [p[1] for p in pts], p_formal,
                                 convergence)
        rows.append([label, f"{p_formal:g}" if convergence == "algebraic" else convergence,
                     "yes" if check.in_range else "NO", check.verdict])
    return Table("Asymptotic range", ["quantity", "formal order", "in asymptotic range",
                                      "why"], rows, notes=[
        f"In range when the finest triple converges monotonically with |p - p_formal| <= "
        f"{ORDER_TOLERANCE:g} p_formal and, with four or more grids, the observed orders of "
        f"consecutive triples agree within {100 * TRIPLE_AGREEMENT:g} %. Formal orders are "
        "declared by each solver (Solver.formal_order). Outside the range the extrapolated "
        "value and the GCI are not reliable error estimates."] + ([
        f"{solver} converges exponentially (Solver.convergence): in range when each "
        f"difference between consecutive grids is at most {GEOMETRIC_RATIO:g} of the one "
        "before, or at round-off."] if exponential else []))


def _runs_table(recs) -> Table:
    rows = [[str(r["resolution"]), fmt(r["h_eff"], 3), r["status"], r.get("reason") or "",
             fmt_int(r.get("steps")), fmt(r.get("wall_s"), 3), fmt(r.get("peak_memory_mb"), 4),
             r["key"]] for r in recs]
    return Table("Runs", ["resolution", "h_eff", "status", "reason", "steps", "wall s",
                          "peak MB", "run key"], rows,
                 notes=["Run key: what `cavitybench export KEY` takes."])


def _figure(ok, solver, label, ref_of):
    series = {}
    for quantity, metric, _ in QUANTITIES:
        ref = ref_of(metric)
        pts = [(r["h_eff"], abs(r[metric] / ref.value - 1)) for r in ok
               if ref is not None and r.get(metric) is not None]
        if len(pts) >= 2:
            series[quantity] = ([p[0] for p in pts], [p[1] for p in pts])
    return plots.convergence(series, f"{solver}, {label}: error against the reference")


def _knob_line(recs: list, solver: str) -> str:
    """How the knobs that move the answer were held along the ladder."""
    try:
        cls = registry.get_solver_class(solver)
    except Exception:  # a plugin no longer installed
        return ""
    knobs = {cls.answer_knobs(r["options"]) for r in recs} - {""}
    if not knobs:
        return "No option of this solver moves its converged answer beyond the resolution."
    if len(knobs) == 1:
        return (f"Held on every grid: {knobs.pop()} (an option the converged values depend on "
                "beyond the resolution; the ladder converges at that setting).")
    return "NOT held fixed along the ladder: " + "; ".join(sorted(knobs))


def _self_convergence_table(ok, ref_of) -> Table:
    """For an exponentially converging solver: every value to ten digits and its relative
    change against the finest run (no Richardson: there is no algebraic order to use)."""
    cols = ["quantity", "reference"] + [str(r["resolution"]) for r in ok] + \
        ["change between the two finest"]
    rows = []
    for label, metric, _ in QUANTITIES:
        ref = ref_of(metric)
        vals = [r.get(metric) for r in ok]
        if not vals or vals[-1] is None:
            continue
        fine = vals[-1]
        line = [label, "—" if ref is None else f"{ref.text or ref.value} ({ref.source})"]
        for v in vals[:-1]:
            line.append("—" if v is None else f"{v:.10g} ({abs(v / fine - 1):.1e})")
        line.append(f"{fine:.10g}")
        line.append("—" if len(vals) < 2 or vals[-2] is None else
                    f"{abs(vals[-2] / fine - 1):.1e}")
        rows.append(line)
    return Table("Self-convergence (value, and in brackets its relative change against the "
                 "finest)", cols, rows, notes=[
        "The solver converges exponentially: the change between its two finest runs bounds "
        "the error of the coarser one and, the decay being geometric, estimates the finer "
        "one's error generously. Reference values as printed."])


def _profile_table(ok, sd, store_root, solver, exponential) -> list[Table]:
    """The profiles (mid-line velocities and temperature, the local hot-wall Nu) of every
    converged grid against the scene's stored in-house reference: relative L2 (RMS) and max
    errors (:func:`cavitybench.analysis.reference.profile_errors`; the max with its place) and, for an
    algebraically converging solver, the order observed between consecutive grids,
    p = ln(e_c / e_f) / ln(h_c / h_f).
    A local value converges only if its whole profile does: this is where a wall flux that
    zig-zags, or an error concentrated in a corner, shows (the max norm). [] without a stored
    reference (``cavitybench reference --ra RA`` makes one)."""
    ref = load_reference(store_root, sd) if store_root is not None else None
    if ref is None or not ok:
        return []
    store = ResultStore(store_root)
    meta = ref["meta"]
    errs = [None if _is_reference_run(r, meta)
            else profile_errors(store.arrays(r["key"]), ref, profile_method(solver)) for r in ok]
    rows = [[label, norm] + _profile_cells(ok, errs, label, k, exponential)
            for label, _, _ in PROFILES for k, norm in enumerate(("L2", "max"))]
    return [Table("Profile errors against the in-house reference (relative, %)",
                  ["profile", "norm"] + [str(r["resolution"]) for r in ok], rows, notes=[
        f"Reference: in-house {meta['solver']} {'/'.join(map(str, meta['resolutions']))} "
        "(`cavitybench reference`). Errors relative to the reference's max |f| on 201 points"
        + ("" if exponential else "; p: the order observed from the previous grid") + "; the "
        "max with where it is. The max norm of Nu(y) is where a local wall value fails to "
        "converge, in value or place."])]


def _profile_cells(ok: list, errs: list, label: str, k: int, exponential: bool) -> list[str]:
    """One row of the profile-error table: the error in norm ``k`` (0: L2, 1: max, with its
    place) of profile ``label`` on each grid, with the order observed from the grid before."""
    cells, prev = [], None
    for r, e in zip(ok, errs):
        if e is None or label not in e:
            cells.append("the reference" if e is None else "—")
            prev = None
            continue
        cell = f"{100 * e[label][k]:.3g}"
        if k == 1:
            cell += f" at {profile_axis(label)} = {e[label][2]:.3f}"
        if prev is not None and not exponential and e[label][k] > 0 and prev[1] > 0:
            order = math.log(prev[1] / e[label][k]) / math.log(prev[0] / r["h_eff"])
            cell += f" (p {order:.2f})"
        cells.append(cell)
        prev = (r["h_eff"], e[label][k])
    return cells


def _is_reference_run(row: dict, meta: dict) -> bool:
    """Whether ``row`` is the run an in-house reference was taken from (the finest run of a
    converged ladder: :func:`cavitybench.analysis.reference.converged_reference`), whose errors against
    itself are round-off and say nothing."""
    if meta.get("run_key") is not None:
        return row["key"] == meta["run_key"]
    # references stored before they named their run: the ladder's solver at its finest grid
    # with the options the reference command runs it with (the solver's defaults)
    if not (meta.get("kind") == "converged" and row["solver"] == meta["solver"]
            and int(row["resolution"]) == int(meta["resolutions"][-1])):
        return False
    cls = entry(row["solver"]).cls
    return cls is not None and row.get("options") == cls.resolve_options({})


def build_refine_report(recs: list[dict], solver: str, ra: float, scene: dict | None = None,
                        store_root=None) -> Report:
    """The refinement report of one solver's stored runs at one scene (Ra and the physical
    fields ``scene``; any order given), judged against the scene's reference
    (:func:`cavitybench.analysis.reference.reference_for`: the literature, else the in-house one)."""
    sd = study_scene(ra, **(scene or {})).key_dict()
    label = scene_label(sd)

    def ref_of(metric):
        return reference_for(sd, metric, store_root)

    recs = sorted(recs, key=lambda r: -(r["h_eff"] or 0.0))
    ok = [r for r in recs if r["status"] == Status.CONVERGED]
    fig = _figure(ok, solver, label, ref_of)
    try:
        exponential = registry.get_solver_class(solver).convergence == "exponential"
    except Exception:  # a plugin no longer installed
        exponential = False
    analysis = [_self_convergence_table(ok, ref_of)] if exponential else \
        [_three_grid_table(ok, ref_of, solver), _asymptotic_table(ok, solver)]
    analysis += _profile_table(ok, sd, store_root, solver, exponential)
    meta = (load_reference(store_root, sd) or {}).get("meta") if store_root is not None else None
    return Report(
        figures=[fig] if fig is not None else [],
        title=f"cavitybench refine: {solver} at {label}",
        intro=["Grid refinement along the solver's ladder; h_eff = sqrt(aspect / unknowns per "
               "scalar field) puts solvers on one axis.", _knob_line(recs, solver)],
        tables=[_values_table(recs, ref_of, lambda r: meta is not None and r["status"] ==
                              Status.CONVERGED and _is_reference_run(r, meta)),
                *analysis, _runs_table(recs)])


@dataclasses.dataclass
class RefineStudy(Study):
    """One solver along a ladder of resolutions at one Ra (at least three resolutions)."""

    solver: str
    ra: float = 1e5
    resolutions: list | None = None
    #: Physical fields beyond Ra (pr, aspect, horizontal_walls); empty: the literature's scene.
    scene: dict = dataclasses.field(default_factory=dict)

    kind = "refine"
    answer_tables = ("Three-grid analysis", "Asymptotic range", "Self-convergence")

    def __post_init__(self):
        check_study_fields(self.scene, "refine")
        if self.resolutions is None:
            self.resolutions = list(registry.get_solver_class(self.solver).refinement_ladder)
        if len(self.resolutions) < 3:
            raise InputError("--resolutions", self.resolutions, "at least three resolutions")
        self.the_scene()  # the fields checked now

    def the_scene(self):
        return study_scene(self.ra, **self.scene)

    def stem(self) -> str:
        return f"refine-{self.solver}-{scene_tag(self.the_scene().key_dict())}"

    def cases(self) -> list:
        return [Case(self.solver, self.the_scene(), n) for n in self.resolutions]

    def execute(self, runner) -> list:
        ensure_references([self.the_scene()], runner)
        return super().execute(runner)

    @classmethod
    def render(cls, record, store) -> Report:
        p = record.params
        return build_refine_report(store.records(record.keys), p["solver"], p["ra"],
                                   p.get("scene") or {}, store.root)
