"""`cavitybench refine`: grid refinement of one solver at one Ra, with the Celik et al. (2008)
three-grid analysis (:mod:`cavitybench.convergence`) for every Table 1 metric.

Built from stored rows, so it re-renders without running anything.
"""

from __future__ import annotations

import math

import pandas as pd

from . import reference
from .compare import QUANTITIES, fmt, fmt_int
from .convergence import three_grid
from .report import Report, Table


def build_refine_report(df: pd.DataFrame, solver: str, ra: float, keys: list[str]) -> Report:
    df = df[df["key"].isin(keys)].sort_values("h_eff", ascending=False)
    recs = [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in df.to_dict("records")]
    ok = [r for r in recs if r["status"] == "converged"]
    # 1. values and errors per grid
    cols = ["quantity", "reference"] + [f"{r['resolution']} (h_eff {fmt(r['h_eff'], 3)})"
                                        for r in recs]
    rows = []
    for label, metric, _ in QUANTITIES:
        ref = reference.primary(ra, metric)
        line = [label, "—" if ref is None else f"{ref.value:.6g} ({ref.source})"]
        for r in recs:
            v = r.get(metric)
            if v is None:
                line.append(r["status"])
            elif ref is not None:
                line.append(f"{fmt(v, 6)} ({100 * (v / ref.value - 1):+.3f} %)")
            else:
                line.append(fmt(v, 6))
        rows.append(line)
    t1 = Table("Values on each grid (error against the primary reference)", cols, rows)
    # 2. three-grid analysis on consecutive triplets
    cols2 = ["quantity", "grids", "behaviour", "observed order", "extrapolated",
             "extrapolated vs reference", "GCI fine", "asymptotic ratio"]
    rows2 = []
    for label, metric, _ in QUANTITIES:
        ref = reference.primary(ra, metric)
        pts = [(r["h_eff"], r[metric], r["resolution"]) for r in ok if r.get(metric) is not None]
        for k in range(len(pts) - 2):
            trip = pts[k:k + 3]
            res = three_grid([p[0] for p in trip], [p[1] for p in trip])
            ext = res.extrapolated
            rows2.append([
                label, "/".join(str(p[2]) for p in trip), res.behaviour,
                fmt(res.order, 3), fmt(ext, 6),
                "—" if ext is None or ref is None else f"{100 * (ext / ref.value - 1):+.4f} %",
                "—" if res.gci_fine is None else f"{100 * res.gci_fine:.4f} %",
                fmt(res.asymptotic_ratio, 3)])
    t2 = Table("Three-grid analysis (Celik et al. 2008)", cols2, rows2, notes=[
        "Observed order p from the fixed-point iteration for unequal refinement ratios; "
        "extrapolated value (r21^p f1 - f2)/(r21^p - 1); GCI fine = 1.25 |e21/f1| / (r21^p - 1); "
        "asymptotic ratio GCI32 / (r21^p GCI21), near 1 in the asymptotic range. Oscillatory "
        "convergence (e32/e21 < 0) is reported as such, with no order."])
    cols3 = ["resolution", "h_eff", "status", "reason", "steps", "wall s", "peak MB"]
    rows3 = [[str(r["resolution"]), fmt(r["h_eff"], 3), r["status"], r.get("reason") or "",
              fmt_int(r.get("steps")), fmt(r.get("wall_s"), 3), fmt(r.get("peak_memory_mb"), 4)]
             for r in recs]
    t3 = Table("Runs", cols3, rows3)
    from . import plots

    series = {}
    for label, metric, _ in QUANTITIES:
        ref = reference.primary(ra, metric)
        pts = [(r["h_eff"], abs(r[metric] / ref.value - 1)) for r in ok
               if ref is not None and r.get(metric) is not None]
        if len(pts) >= 2:
            series[label] = ([p[0] for p in pts], [p[1] for p in pts])
    fig = plots.convergence(series, f"{solver}, Ra = {ra:g}: error against the primary "
                            "reference")
    return Report(
        figures=[fig] if fig is not None else [],title=f"cavitybench refine: {solver} at Ra = {ra:g}",
                  intro=["Grid refinement along the solver's ladder; h_eff = 1/sqrt(unknowns per "
                         "scalar field) puts solvers on one axis."],
                  tables=[t1, t2, t3])
