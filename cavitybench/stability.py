"""`cavitybench stability`: maps of where each solver runs, fails, or finds no steady state.

A map has two axes chosen from Ra, Pr, resolution and the time-step safety factor (an option
of the marching solvers); every cell is one run in a child process with a hard time limit, so
each ends with a status and the map never hangs or crashes:

- ``stable``: converged;
- ``diverged``: with the step, time and reason the solver gave (CFL, non-finite values,
  Newton failure, continuation stall, particles through a wall);
- ``unsteady``: the march ended without a steady state (step limit or budget) while the
  hot-wall Nu oscillates: the period and amplitude of Nu and its mean over whole periods are
  measured from the stored history (:func:`oscillation`);
- ``timeout`` / ``error`` / ``skipped`` otherwise.

Near Ra = 2e8 the square cavity becomes oscillatory (Le Quéré & Behnia 1998): a steady solver
may still converge there (to the unstable steady branch), a marching one should not.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .compare import fmt
from .report import Report, Table

AXES = ("ra", "pr", "resolution", "dt_safety")


def oscillation(t: np.ndarray, nu: np.ndarray) -> dict | None:
    """Period, amplitude and whole-period mean of Nu(t) over the second half of a history.

    None when the signal does not oscillate (fewer than two full periods of mean crossings,
    or a relative amplitude below 1e-4).
    """
    t, nu = np.asarray(t, float), np.asarray(nu, float)
    ok = np.isfinite(nu)
    t, nu = t[ok], nu[ok]
    if t.size < 8:
        return None
    half = t >= t[0] + 0.5 * (t[-1] - t[0])
    t, nu = t[half], nu[half]
    mean = nu.mean()
    amp = 0.5 * (nu.max() - nu.min())
    if amp < 1e-4 * max(abs(mean), 1.0):
        return None
    s = np.sign(nu - mean)
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))  # upward mean crossings
    if up.size < 3:
        return None
    # crossing times by linear interpolation
    tc = t[up] + (mean - nu[up]) * (t[up + 1] - t[up]) / (nu[up + 1] - nu[up])
    period = float(np.mean(np.diff(tc)))
    sel = (t >= tc[0]) & (t <= tc[-1])
    whole = float(np.trapezoid(nu[sel], t[sel]) / (t[sel][-1] - t[sel][0]))
    return {"period": period, "amplitude": float(amp), "mean": whole,
            "periods": int(up.size - 1)}


def classify(row: dict, arrays: dict | None) -> tuple[str, str]:
    """(cell status, detail) of one run."""
    status = row["status"]
    if status == "converged":
        return "stable", ""
    if status in ("max_steps", "timeout") and arrays and "history_t" in arrays:
        osc = oscillation(arrays["history_t"], arrays["history_nu_hot"])
        if osc is not None:
            return "unsteady", (f"period {osc['period']:.4g}, amplitude {osc['amplitude']:.3g}, "
                                f"mean Nu {osc['mean']:.5g} over {osc['periods']} periods")
    return status, row.get("reason") or ""


def axis_value(row: dict, axis: str):
    if axis == "resolution":
        return int(row["resolution"])
    if axis == "dt_safety":
        import json

        opts = row.get("options")
        opts = json.loads(opts) if isinstance(opts, str) else (opts or {})
        return float(opts.get("dt_safety", float("nan")))
    return float(row[axis])


def build_stability_report(df: pd.DataFrame, record, arrays) -> Report:
    from . import plots

    p = record.params
    xa, ya = p["x_axis"], p["y_axis"]
    df = df[df["key"].isin(record.keys)]
    tables, figures = [], []
    for solver in p["solvers"]:
        recs = [{k: (None if isinstance(v, float) and math.isnan(v) else v)
                 for k, v in r.items()} for r in df[df["solver"] == solver].to_dict("records")]
        cells, rows = {}, []
        for r in recs:
            st, detail = classify(r, arrays(r["key"]))
            xv, yv = axis_value(r, xa), axis_value(r, ya)
            cells[(yv, xv)] = st
            rows.append([f"{xv:g}", f"{yv:g}", st, "" if r.get("steps") is None else str(int(r["steps"])),
                         fmt(r.get("t_final"), 4), fmt(r.get("wall_s"), 3),
                         detail or (r.get("reason") or "")])
        xs = sorted({k[1] for k in cells})
        ys = sorted({k[0] for k in cells})
        figures.append(plots.status_map(ys, xs, cells, f"{solver}: {ya} against {xa}", xa, ya))
        rows.sort(key=lambda r: (float(r[1]), float(r[0])))
        tables.append(Table(f"{solver}: every cell", [xa, ya, "status", "steps", "t final",
                                                       "wall s", "reason / oscillation"], rows))
    return Report(title="cavitybench stability map", intro=[
        f"Axes: {xa} (x) and {ya} (y); fixed: " + ", ".join(
            f"{k} = {v}" for k, v in p.get("fixed", {}).items()) + ". Each cell ran in a "
        f"child process with a hard limit of {p.get('hard_timeout')} s.",
        "Statuses: stable (converged), diverged (reason), unsteady (no steady state, Nu "
        "oscillating: period and amplitude measured from the history), timeout, error."],
        tables=tables, figures=figures)
