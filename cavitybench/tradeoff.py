"""`cavitybench tradeoff`: the speed-accuracy trade, from stored refinement runs.

For each Ra and metric: the error against the primary reference of every converged run
against its wall time (and peak memory); the Pareto front (runs no other run beats in both);
the cost for each solver to reach 10 %, 1 %, 0.1 % (and 0.01 % for Nu, whose references carry
five digits) error, interpolated log-log along its refinement path between the last
resolution above the target and the first one below it ("not reached" where none is); and
the cheapest solver at each accuracy.

Timing protocol: each row times setup, warm-up and solve separately (see the runs table);
with ``--repeats k`` each case runs k times and the median wall time is used. Thread counts
and BLAS are in every row; throughput is unknowns x steps per second of solve time.
"""

from __future__ import annotations

import math

import pandas as pd

from . import reference
from .compare import fmt
from .report import Report, Table

TARGETS = (0.1, 0.01, 0.001, 0.0001)
METRICS = (("Nu hot mean", "nu_hot_mean"), ("u_max", "u_max"), ("v_max", "v_max"))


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


def _median_rows(df: pd.DataFrame, keys) -> list[dict]:
    """One record per (solver, ra, resolution): the first row's metrics, median timings."""
    df = df[df["key"].isin(keys)]
    out = []
    for _, g in df.groupby(["solver", "ra", "resolution"]):
        rec = {k: (None if isinstance(v, float) and math.isnan(v) else v)
               for k, v in g.iloc[0].to_dict().items()}
        ok = g[g["status"] == "converged"]
        if len(ok):
            rec["wall_s"] = float(ok["wall_s"].median())
            rec["solve_s"] = float(ok["solve_s"].median())
            rec["status"] = "converged"
        rec["repeats"] = int(len(ok))
        out.append(rec)
    return out


def build_tradeoff_report(df: pd.DataFrame, record) -> Report:
    from . import plots

    recs = _median_rows(df, record.keys)
    solvers, ras = record.params["solvers"], record.params["ras"]
    tables, figures = [], []
    for ra in ras:
        here = [r for r in recs if math.isclose(r["ra"], ra) and r["status"] == "converged"]
        failed = [r for r in recs if math.isclose(r["ra"], ra) and r["status"] != "converged"]
        runs_rows = []
        for r in sorted(here, key=lambda r: (r["solver"], r["resolution"])):
            unknowns = 1.0 / r["h_eff"] ** 2 if r.get("h_eff") else None
            thr = (unknowns * max(r.get("steps") or 1, 1) / r["solve_s"]
                   if unknowns and r.get("solve_s") else None)
            errs = []
            for _, metric in METRICS:
                ref = reference.primary(ra, metric)
                v = r.get(metric)
                errs.append("—" if ref is None or v is None else
                            f"{100 * (v / ref.value - 1):+.4f}")
            runs_rows.append([r["solver"], str(r["resolution"]), fmt(r["wall_s"], 3),
                              fmt(r.get("setup_s"), 3), fmt(r.get("solve_s"), 3),
                              str(r["repeats"]), fmt(r.get("peak_memory_mb"), 4),
                              "—" if thr is None else f"{thr:.3g}"] + errs)
        for r in sorted(failed, key=lambda r: (r["solver"], r["resolution"])):
            runs_rows.append([r["solver"], str(r["resolution"]), fmt(r.get("wall_s"), 3), "",
                              "", "0", fmt(r.get("peak_memory_mb"), 4), "",
                              f"{r['status']}: {r.get('reason') or ''}", "", ""])
        tables.append(Table(
            f"Ra = {ra:g}: error against cost",
            ["solver", "resolution", "wall s (median)", "setup s", "solve s", "repeats",
             "peak MB", "unknowns x steps / s"] + [f"{lab} error %" for lab, _ in METRICS],
            runs_rows))
        reach_rows = []
        cheapest = {}
        for label, metric in METRICS:
            ref = reference.primary(ra, metric)
            if ref is None:
                continue
            targets = TARGETS if metric == "nu_hot_mean" else TARGETS[:3]
            points = {}
            for s in solvers:
                mine = sorted([r for r in here if r["solver"] == s and r.get(metric) is not None],
                              key=lambda r: r["resolution"])
                if not mine:
                    continue
                path = [(r["wall_s"], abs(r[metric] / ref.value - 1)) for r in mine]
                points[s] = ([p[0] for p in path], [p[1] for p in path],
                             [r["resolution"] for r in mine])
                line = [label, s]
                for t in targets:
                    cost, how = cost_to_reach(path, t)
                    line.append("not reached" if cost is None else
                                f"{cost:.3g} s" + (" (≤, coarsest)" if how == "coarsest run"
                                                   else ""))
                    if cost is not None and ((t, metric) not in cheapest
                                             or cost < cheapest[(t, metric)][1]):
                        cheapest[(t, metric)] = (s, cost)
                line += ["—"] * (len(TARGETS) - len(targets))
                reach_rows.append(line)
            if points:
                front = pareto_front([(c, e) for c_, e_, _ in points.values()
                                      for c, e in zip(c_, e_)])
                if metric == "nu_hot_mean":
                    fig = plots.pareto(points, front,
                                       f"Ra = {ra:g}: {label} error against wall time")
                    fig.caption = ("Each point one run (labels: resolution). A coarse run can "
                                   "be accurate by a cancellation of errors; the front shows it "
                                   "as measured, the cost table counts an accuracy only where "
                                   "every finer run keeps it.")
                    figures.append(fig)
                    mem = {}
                    for s in points:
                        mine = sorted([r for r in here if r["solver"] == s
                                       and r.get(metric) is not None
                                       and r.get("peak_memory_mb")],
                                      key=lambda r: r["resolution"])
                        if mine:
                            mem[s] = ([r["peak_memory_mb"] for r in mine],
                                      [abs(r[metric] / ref.value - 1) for r in mine],
                                      [r["resolution"] for r in mine])
                    if mem:
                        mfront = pareto_front([(c, e) for c_, e_, _ in mem.values()
                                               for c, e in zip(c_, e_)])
                        figures.append(plots.pareto(mem, mfront, f"Ra = {ra:g}: {label} error "
                                                    "against peak memory", "peak memory (MB)"))
        tables.append(Table(
            f"Ra = {ra:g}: cost to reach an error (interpolated along each refinement path)",
            ["metric", "solver"] + [f"{100 * t:g} %" for t in TARGETS], reach_rows,
            notes=["0.01 % only for Nu: the velocity references carry 3-4 digits. Reached means "
                   "for good: from that resolution on every finer run stays below the target "
                   "(a lucky coarse run does not count). '≤, coarsest': the whole path is "
                   "below the target (the coarsest cost is an upper bound)."]))
        tables.append(Table(
            f"Ra = {ra:g}: cheapest solver at each accuracy",
            ["metric", "target", "cheapest solver", "cost"],
            [[lab, f"{100 * t:g} %", *((cheapest[(t, m)][0], f"{cheapest[(t, m)][1]:.3g} s")
                                        if (t, m) in cheapest else ("none reached", "—"))]
             for lab, m in METRICS for t in (TARGETS if m == "nu_hot_mean" else TARGETS[:3])]))
    machine = sorted({str(r.get("machine")) for r in recs})
    par = sorted({int(r.get("parallel_jobs") or 1) for r in recs
                  if r.get("parallel_jobs") == r.get("parallel_jobs")})
    intro = ["Every converged run of each solver's refinement path; errors against the primary "
             "reference. Machines: " + ", ".join(machine) + "; BLAS and thread settings are in "
             "every stored row."]
    if any(p > 1 for p in par):
        intro.append("Some runs were timed with several runs in parallel (--jobs > 1): those "
                     "timings share the machine and are not comparable to serial ones.")
    return Report(title="cavitybench tradeoff: error against cost", intro=intro, tables=tables,
                  figures=figures)


def refinement_cases(solvers: list[str], ras: list[float], resolutions: dict, repeats: int):
    """The cases of a trade-off study: each solver along its ladder at each Ra."""
    from . import registry
    from .compare import scene_for_ra
    from .runner import Case

    cases = []
    for s in solvers:
        cls = registry.get_solver_class(s)
        ladder = resolutions.get(s) or list(cls.refinement_ladder)
        for ra in ras:
            for n in ladder:
                for k in range(repeats):
                    cases.append(Case(s, scene_for_ra(ra), n, repeat=k))
    return cases
