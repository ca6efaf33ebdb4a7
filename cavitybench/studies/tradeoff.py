"""`cavitybench tradeoff`: the speed-accuracy trade, from stored refinement runs.

For each Ra and metric: the error against the primary reference of every converged run
against its wall time (and peak memory); the Pareto front (runs no other run beats in both);
the cost for each solver to reach 10 %, 1 %, 0.1 % (and 0.01 % for Nu, whose references carry
five digits) error, interpolated log-log along its refinement path between the last
resolution above the target and the first one below it ("not reached" where none is); and
the cheapest solver at each accuracy.

Timing protocol: each row times setup, warm-up and solve separately (see the runs table);
with ``--repeats k`` each case runs k times and the median wall time is used. The metrics are
averaged over repeats only where they differ: a deterministic solver's repeats are identical,
and only a solver that draws each repeat's realisation from its seed (Lagrangian ISPH's start
jitter) samples noise by them. Thread counts
and BLAS are in every row; throughput is unknowns x steps per second of solve time.

The cost axis is the run's wall time (``--cost wall``, the default) or its whole-process CPU
time (``--cost cpu``: user + system time of the run's process, its imports included, and of
the external programs it ran, :func:`cavitybench.harness.runner.solve_case`), the measure that puts a
solver and an external code's whole process on one footing (``fem`` against ``dolfinx``).
Solvers that mean the same thing by their resolution (the same mesh) are set side by side at
the resolutions they share, with their cost ratio.
"""

from __future__ import annotations

import dataclasses
import math
import statistics

from cavitybench.analysis import literature
from cavitybench.analysis.reference import reference_for
from cavitybench.analysis.uncertainty import error_flag, repeat_uncertainty, run_uncertainty
from cavitybench.api.metrics import HEADLINE as METRICS
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study, parallel_note
from cavitybench.studies.reference import ensure_references
from cavitybench.studies.scenes import check_study_fields, study_scene

TARGETS = (0.1, 0.01, 0.001, 0.0001)
#: Cost axes: name -> (row column, axis label).
COSTS = {"wall": ("wall_s", "wall time"), "cpu": ("process_cpu_s", "whole-process CPU time")}


def pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Points (cost, error) that no other point beats in both (lower or equal, one lower)."""
    front = []
    best = math.inf
    for c, e in sorted(points):
        if e < best:
            front.append((c, e))
            best = e
    return front


def cost_to_reach(path: list[tuple[float, float]], target: float) -> tuple[float | None, str]:
    """Cost along a refinement path [(cost, error), ...] (ordered by resolution) to reach
    ``target`` error *for good*: the first run from which every finer run stays at or below
    the target (a coarse run that is accurate by a lucky cancellation does not count when a
    finer one is worse), log-log interpolated from the run before it.

    Returns (cost, how): how is "interpolated", "coarsest run" (the whole path is below the
    target: the coarsest cost is an upper bound), or "not reached".
    """
    k = len(path)
    while k > 0 and path[k - 1][1] <= target:
        k -= 1
    if k == len(path):
        return None, "not reached"
    if k == 0:
        return path[0][0], "coarsest run"
    (c1, e1), (c2, e2) = path[k - 1], path[k]
    if e1 <= 0 or e2 <= 0 or e1 == e2:
        return c2, "interpolated"
    s = (math.log(target) - math.log(e1)) / (math.log(e2) - math.log(e1))
    return math.exp(math.log(c1) + s * (math.log(c2) - math.log(c1))), "interpolated"


def _median_rows(recs: list[dict]) -> list[dict]:
    """One record per (solver, ra, resolution) over its repeats: median timings with their
    range (``wall_lo``, ``wall_hi``); the metrics' mean over the seeded repeats where they
    differ (a stochastic solver), with the expanded uncertainty of that mean and the largest
    of the repeats' discretisation parts in quadrature (``u_<metric>``: the spread of the
    repeats samples the noise, not the grid's error), else the run's own uncertainty."""
    groups: dict = {}
    for r in recs:
        groups.setdefault((r["solver"], r["ra"], r["resolution"]), []).append(r)
    out = []
    for key in sorted(groups):
        g = groups[key]
        rec = dict(g[0])
        ok = [r for r in g if r["status"] == Status.CONVERGED]
        if ok:
            _median_costs(rec, ok)
        for _, metric in METRICS:
            vals = [r[metric] for r in ok if r.get(metric) is not None]
            if len(set(vals)) > 1:
                rec[metric] = sum(vals) / len(vals)
                disc = [((r.get("discretisation") or {}).get("u") or {}).get(metric)
                        for r in ok]
                disc = max((d for d in disc if d is not None), default=0.0)
                rec[f"u_{metric}"] = math.hypot(repeat_uncertainty(vals), disc)
            else:
                rec[f"u_{metric}"] = run_uncertainty(rec, metric)[0]
        rec["repeats"] = len(ok)
        out.append(rec)
    return out


def _median_costs(rec: dict, ok: list[dict]) -> None:
    """The median of each cost over the converged repeats ``ok``, with its range, in ``rec``."""
    for column, _ in COSTS.values():
        values = [r[column] for r in ok if r.get(column) is not None]
        if values:
            rec[column] = float(statistics.median(values))
            rec[f"{column}_lo"], rec[f"{column}_hi"] = min(values), max(values)
    rec["wall_lo"], rec["wall_hi"] = rec["wall_s_lo"], rec["wall_s_hi"]
    rec["solve_s"] = float(statistics.median(r["solve_s"] for r in ok))
    rec["status"] = Status.CONVERGED


def _targets(metric: str) -> tuple:
    # 0.01 % only for Nu: the velocity references carry 3-4 digits
    return TARGETS if metric == "nu_hot_mean" else TARGETS[:3]


def _error(r: dict, metric: str, ref) -> float:
    return abs(r[metric] / ref.value - 1)


def _run_line(r: dict, ref_of) -> list[str]:
    unknowns = 1.0 / r["h_eff"] ** 2 if r.get("h_eff") else None
    thr = (unknowns * max(r.get("steps") or 1, 1) / r["solve_s"]
           if unknowns and r.get("solve_s") else None)
    errs = []
    for _, metric in METRICS:
        ref = ref_of(metric)
        v, u = r.get(metric), r.get(f"u_{metric}")
        if ref is None or v is None:
            errs.append("—")
            continue
        e = v / ref.value - 1
        flag = error_flag(e)
        errs.append(f"{100 * e:+.4f}" + ("" if u is None else f" ± {100 * u / abs(ref.value):.2g}")
                    + (f" [{flag}]" if flag else ""))
    wall = fmt(r["wall_s"], 3) + (f" ({fmt(r['wall_lo'], 3)}-{fmt(r['wall_hi'], 3)})"
                                  if r.get("repeats", 1) > 1 else "")
    return [r["solver"], str(r["resolution"]), wall, fmt(r.get("setup_s"), 3),
            fmt(r.get("solve_s"), 3), str(r["repeats"]), fmt(r.get("peak_memory_mb"), 4),
            "—" if thr is None else f"{thr:.3g}"] + errs + [r["key"]]


def _runs_table(ra: float, here: list, failed: list, ref_of) -> Table:
    order = lambda r: (r["solver"], r["resolution"])  # noqa: E731
    rows = [_run_line(r, ref_of) for r in sorted(here, key=order)]
    rows += [[r["solver"], str(r["resolution"]), fmt(r.get("wall_s"), 3), "", "", "0",
              fmt(r.get("peak_memory_mb"), 4), "", f"{r['status']}: {r.get('reason') or ''}",
              "", "", r["key"]] for r in sorted(failed, key=order)]
    return Table(f"Ra = {ra_tag(ra)}: error against cost",
                 ["solver", "resolution", "wall s (median, range)", "setup s", "solve s",
                  "repeats", "peak MB", "unknowns x steps / s"]
                 + [f"{lab} error % ± u" for lab, _ in METRICS] + ["run key"], rows,
                 notes=["u: expanded uncertainty (about 95 %) of the error: the run's own "
                        "(its discretisation error from its companion run, and a time "
                        "average's noise, in quadrature; uncertainty_kind in the stored row "
                        "says how it was made), or for seeded repeats that differ, that of "
                        "their mean (Student-t) with the largest discretisation part of the "
                        "repeats; the wall time is the median over the repeats with its "
                        "range.",
                        "Repeats: a deterministic solver's repeats are bitwise identical, so "
                        "they repeat the timing only and its u is the run's own. Lagrangian "
                        "ISPH's repeats after the first start from a seeded jitter of 1e-6 "
                        "particle spacings and sample its realisation noise.",
                        "Run key: the first repeat's (`cavitybench export KEY`)."])


def _path_rows(here: list, s: str, metric: str, cost: str) -> list:
    return sorted([r for r in here if r["solver"] == s and r.get(metric) is not None
                   and r.get(cost)], key=lambda r: r["resolution"])


def _paths(here: list, solvers: list, metric: str, ref, cost: str) -> dict:
    """solver -> (costs, errors, resolutions) along its refinement path, coarse to fine."""
    out = {}
    for s in solvers:
        mine = _path_rows(here, s, metric, cost)
        if mine:
            out[s] = ([r[cost] for r in mine], [_error(r, metric, ref) for r in mine],
                      [r["resolution"] for r in mine])
    return out


def _bars(here: list, solvers: list, metric: str, ref, cost: str = "wall_s") -> dict:
    """solver -> (cost range offsets over the repeats, error uncertainty) per run."""
    out = {}
    for s in solvers:
        mine = _path_rows(here, s, metric, cost)
        lo = [r[cost] - r.get(f"{cost}_lo", r[cost]) for r in mine]
        hi = [r.get(f"{cost}_hi", r[cost]) - r[cost] for r in mine]
        u = [float("nan") if r.get(f"u_{metric}") is None else r[f"u_{metric}"] / abs(ref.value)
             for r in mine]
        out[s] = ([lo, hi], u)
    return out


def _reach_line(label: str, metric: str, s: str, path, cheapest: dict) -> list[str]:
    line = [label, s]
    for t in _targets(metric):
        cost, how = cost_to_reach(path, t)
        line.append("not reached" if cost is None else
                    f"{cost:.3g} s" + (" (≤, coarsest)" if how == "coarsest run" else ""))
        if cost is not None and ((t, metric) not in cheapest or cost < cheapest[(t, metric)][1]):
            cheapest[(t, metric)] = (s, cost)
    return line + ["—"] * (len(TARGETS) - len(_targets(metric)))


def _pareto_figures(label: str, ra: float, points: dict, memory: dict, bars: dict,
                    cost_label: str = "wall time") -> list:
    def front(pts):
        return pareto_front([(c, e) for c_, e_, _ in pts.values() for c, e in zip(c_, e_)])

    fig = plots.pareto(points, front(points), f"Ra = {ra_tag(ra)}: {label} error against "
                       f"{cost_label}", xlabel=f"{cost_label} (s)", bars=bars)
    fig.caption = ("Each point one run (labels: resolution). A coarse run can be accurate by a "
                   "cancellation of errors; the front shows it as measured, the cost table "
                   "counts an accuracy only where every finer run keeps it. Error bars: the "
                   "range of the wall time over the repeats, and the expanded uncertainty "
                   "(about 95 %) of the error where the run or its seeded repeats give one.")
    fig.caption = fig.caption.replace("wall time", cost_label)
    figures = [fig]
    if memory:
        figures.append(plots.pareto(memory, front(memory), f"Ra = {ra_tag(ra)}: {label} error "
                                    "against peak memory", "peak memory (MB)"))
    return figures


def _cheapest_table(ra: float, cheapest: dict) -> Table:
    rows = [[lab, f"{100 * t:g} %", *((cheapest[(t, m)][0], f"{cheapest[(t, m)][1]:.3g} s")
                                      if (t, m) in cheapest else ("none reached", "—"))]
            for lab, m in METRICS for t in _targets(m)]
    return Table(f"Ra = {ra_tag(ra)}: cheapest solver at each accuracy",
                 ["metric", "target", "cheapest solver", "cost"], rows)


def _shared_resolutions_table(ra: float, here: list, solvers: list, cost: str,
                              cost_label: str) -> Table | None:
    """Solvers with the same resolution meaning (the same mesh) side by side at the
    resolutions they share: cost of each and their ratio (the first solver's over the
    other's), Nu of both."""
    def meaning(s):
        try:
            return registry.get_solver_class(s).resolution_meaning
        except Exception:  # a solver no longer installed: its rows still render
            return None

    rows = []
    for i, a in enumerate(solvers):
        for b in solvers[i + 1:]:
            if meaning(a) is None or meaning(a) != meaning(b):
                continue
            ra_rows = {s: {r["resolution"]: r for r in here if r["solver"] == s and r.get(cost)}
                       for s in (a, b)}
            for n in sorted(set(ra_rows[a]) & set(ra_rows[b])):
                ra_, rb = ra_rows[a][n], ra_rows[b][n]
                rng = ""
                if ra_.get(f"{cost}_lo") is not None and rb.get(f"{cost}_hi"):
                    rng = (f" ({ra_[f'{cost}_lo'] / rb[f'{cost}_hi']:.3g}-"
                           f"{ra_[f'{cost}_hi'] / rb[f'{cost}_lo']:.3g})")
                rows.append([f"{a} / {b}", str(n), fmt(ra_[cost], 3), fmt(rb[cost], 3),
                             f"{ra_[cost] / rb[cost]:.3g}{rng}",
                             fmt(ra_.get("peak_memory_mb"), 4), fmt(rb.get("peak_memory_mb"), 4),
                             fmt(ra_.get("nu_hot_mean"), 9), fmt(rb.get("nu_hot_mean"), 9)])
    if not rows:
        return None
    return Table(f"Ra = {ra_tag(ra)}: the same mesh, two solvers ({cost_label})",
                 ["solvers", "resolution", "first s", "second s", "ratio (range)",
                  "first peak MB", "second peak MB", "first Nu", "second Nu"], rows,
                 notes=[f"Solvers whose resolution means the same mesh. Cost: {cost_label}, the "
                        "median over the repeats; the ratio's range pairs the extremes of "
                        "the repeats (the most and least favourable)."])


def _ra_section(ra: float, recs: list, solvers: list, cost_name: str = "wall",
                ref_of=None) -> tuple[list, list]:
    """Tables and figures of one Ra; ``ref_of(metric)`` the reference of its scene (default:
    the primary literature value)."""
    cost, cost_label = COSTS[cost_name]
    if ref_of is None:
        def ref_of(metric):
            return literature.primary(ra, metric)
    here = [r for r in recs if math.isclose(r["ra"], ra) and r["status"] == Status.CONVERGED]
    failed = [r for r in recs if math.isclose(r["ra"], ra) and r["status"] != Status.CONVERGED]
    reach_rows, cheapest, figures = _reach(ra, here, solvers, ref_of, cost, cost_label)
    tables = [_runs_table(ra, here, failed, ref_of), Table(
        f"Ra = {ra_tag(ra)}: cost to reach an error ({cost_label}, interpolated along each "
        "refinement path)",
        ["metric", "solver"] + [f"{100 * t:g} %" for t in TARGETS], reach_rows,
        notes=["0.01 % only for Nu: the velocity references carry 3-4 digits. Reached means "
               "for good: from that resolution on every finer run stays below the target "
               "(a lucky coarse run does not count). '≤, coarsest': the whole path is "
               "below the target (the coarsest cost is an upper bound)."]),
        _cheapest_table(ra, cheapest)]
    shared = _shared_resolutions_table(ra, here, solvers, cost, cost_label)
    if shared is not None:
        tables.append(shared)
    return tables, figures


def _reach(ra: float, here: list, solvers: list, ref_of, cost: str, cost_label: str):
    """(rows of the cost-to-reach table, the cheapest solver per target, the Pareto figures)
    of the converged runs ``here`` at one Ra."""
    reach_rows, cheapest, figures = [], {}, []
    for label, metric in METRICS:
        ref = ref_of(metric)
        if ref is None:
            continue
        points = _paths(here, solvers, metric, ref, cost)
        for s, (costs, errs, _) in points.items():
            reach_rows.append(_reach_line(label, metric, s, list(zip(costs, errs)), cheapest))
        if points and metric == "nu_hot_mean":
            figures += _pareto_figures(label, ra, points,
                                       _paths(here, list(points), metric, ref, "peak_memory_mb"),
                                       _bars(here, list(points), metric, ref, cost), cost_label)
    return reach_rows, cheapest, figures


def _intro(recs: list) -> list[str]:
    machine = sorted({str(r.get("machine")) for r in recs})
    intro = ["Every converged run of each solver's refinement path; errors against the primary "
             "reference. Machines: " + ", ".join(machine) + "; BLAS and thread settings are in "
             "every stored row."]
    note = parallel_note(recs)
    return intro if note is None else [*intro, note]


def build_tradeoff_report(recs: list[dict], solvers: list[str], ras: list[float],
                          cost: str = "wall", scene: dict | None = None,
                          store_root=None) -> Report:
    """The trade-off report of stored refinement runs (repeats folded into median timings),
    on the cost axis ``cost`` (:data:`COSTS`), at the scenes of ``ras`` with the physical
    fields ``scene``, each judged against its reference
    (:func:`cavitybench.analysis.reference.reference_for`)."""
    recs = _median_rows(recs)
    tables, figures = [], []
    for ra in ras:
        sd = study_scene(ra, **(scene or {})).key_dict()
        t, f = _ra_section(ra, recs, solvers, cost,
                           lambda metric, sd=sd: reference_for(sd, metric, store_root))
        tables += t
        figures += f
    intro = _intro(recs) + [f"Cost axis: {COSTS[cost][1]} (--cost {cost})."]
    return Report(title="cavitybench tradeoff: error against cost", intro=intro,
                  tables=tables, figures=figures)


@dataclasses.dataclass
class TradeoffStudy(Study):
    """Each solver along its ladder at each Ra, ``repeats`` times (median timings)."""

    solvers: list
    ras: list = dataclasses.field(default_factory=lambda: [1e5, 1e6])
    ladders: dict = dataclasses.field(default_factory=dict)
    repeats: int = 1
    cost: str = "wall"
    #: Physical fields beyond Ra (pr, aspect, horizontal_walls); empty: the literature's scene.
    scene: dict = dataclasses.field(default_factory=dict)

    kind = "tradeoff"
    answer_tables = ("cheapest solver at each accuracy",)

    def __post_init__(self):
        check_study_fields(self.scene, "tradeoff")
        if self.cost not in COSTS:
            raise InputError("--cost", self.cost, f"one of {sorted(COSTS)}")
        if isinstance(self.repeats, bool) or not isinstance(self.repeats, int) or \
                self.repeats < 1:
            raise InputError("--repeats", self.repeats, "an integer >= 1")

    def cases(self) -> list:
        # repeats outermost: each pass runs every case once, so a drift of the machine over
        # the study falls on every solver alike (interleaved timing)
        cases = []
        for k in range(self.repeats):
            for s in self.solvers:
                ladder = (self.ladders.get(s)
                          or list(registry.get_solver_class(s).refinement_ladder))
                cases += [Case(s, sc, n, repeat=k) for sc in self.scenes() for n in ladder]
        return cases

    def scenes(self) -> list:
        return [study_scene(ra, **self.scene) for ra in self.ras]

    def execute(self, runner) -> list:
        ensure_references(self.scenes(), runner)
        return super().execute(runner)

    @classmethod
    def render(cls, record, store) -> Report:
        p = record.params
        return build_tradeoff_report(store.records(record.keys), p["solvers"], p["ras"],
                                     p.get("cost", "wall"), p.get("scene") or {}, store.root)
