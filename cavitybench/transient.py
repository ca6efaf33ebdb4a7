"""`cavitybench transient`: the seed's transient study (its Figures 4-8) for every solver.

For a transient scene (from the seed's initial state: rest, T = 1 - x), per solver:

- Nu_m(t) on the hot and the cold wall on one plot (seed Fig. 4);
- snapshots of streamlines and isotherms at the requested times (seed Figs. 5-8; each
  snapshot time is its own run ending there, so every picture comes from stored arrays), and
  the local Nu(y) on the hot wall at those times;
- the time to steady state: the first time after which the hot-wall Nu stays within 1 % of its
  final value;
- a time-step convergence check: the same run with the time step refined (the option that
  sets it: ``dt_safety`` and ``dt`` halved, ``rk_tolerance`` divided by 10) and the largest
  difference between the two Nu_m(t) histories on the common times.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .compare import fmt
from .report import Report, Table

#: How the time step of each kind of solver is refined: option name -> factor.
TIME_STEP_OPTIONS = {"dt_safety": 0.5, "dt": 0.5, "rk_tolerance": 0.1}


def refined_time_step_options(cls) -> dict | None:
    """Options that refine the solver's time step, or None if it has no such option."""
    names = {o.name: o for o in cls.options}
    for opt, factor in TIME_STEP_OPTIONS.items():
        if opt in names:
            return {opt: names[opt].default * factor}
    return None


def time_to_steady(t, nu, band: float = 0.01) -> float | None:
    """First time after which |Nu(t) / Nu(t_end) - 1| stays below ``band``; None when the
    last fifth of the history still varies by more than half the band (not steady yet)."""
    t, nu = np.asarray(t, float), np.asarray(nu, float)
    ok = np.isfinite(nu)
    t, nu = t[ok], nu[ok]
    if t.size < 2 or nu[-1] == 0:
        return None
    tail = t >= t[0] + 0.8 * (t[-1] - t[0])
    if np.ptp(nu[tail]) / abs(nu[-1]) > 0.5 * band:
        return None  # still drifting at the end: not steady by t_end
    outside = np.abs(nu / nu[-1] - 1) >= band
    if not outside.any():
        return float(t[0])
    last = np.flatnonzero(outside)[-1]
    return float(t[last + 1]) if last + 1 < t.size else None


def characteristic_times(t, nu) -> dict:
    """The instants the seed's text describes for its Figures 5-8, found from Nu_hot(t):
    before the first peak (half its time), at the first peak, at the minimum after it, and
    at the end. A monotone history has only "before", "peak" = None... and "end"."""
    t, nu = np.asarray(t, float), np.asarray(nu, float)
    ok = np.isfinite(nu)
    t, nu = t[ok], nu[ok]
    out = {"end": float(t[-1])}
    d = np.diff(nu)
    peaks = np.flatnonzero((d[:-1] > 0) & (d[1:] <= 0)) + 1
    if peaks.size:
        k = int(peaks[0])
        out["before peak"] = float(0.5 * t[k])
        out["peak"] = float(t[k])
        after = np.flatnonzero((d[k:-1] < 0) & (d[k + 1:] >= 0)) + k + 1
        if after.size:
            out["minimum after peak"] = float(t[int(after[0])])
    else:
        out["before peak"] = float(0.5 * t[-1])
    return out


def history_difference(a: dict, b: dict) -> float | None:
    """Max |Nu_a(t) - Nu_b(t)| / max|Nu_a| on a's times (b interpolated)."""
    if "history_t" not in a or "history_t" not in b:
        return None
    ta, na = a["history_t"], a["history_nu_hot"]
    tb, nb = b["history_t"], b["history_nu_hot"]
    ok = np.isfinite(na) & (ta >= tb.min()) & (ta <= tb.max())
    okb = np.isfinite(nb)
    if ok.sum() < 2 or okb.sum() < 2:
        return None
    nbi = np.interp(ta[ok], tb[okb], nb[okb])
    return float(np.max(np.abs(na[ok] - nbi)) / np.max(np.abs(na[ok])))


def build_transient_report(df: pd.DataFrame, record, arrays) -> Report:
    from . import plots

    p = record.params
    roles = p["roles"]  # key -> {"solver", "role": "main" | "refined", "t"}
    df = df[df["key"].isin(record.keys)]
    rows = {r["key"]: {k: (None if isinstance(v, float) and math.isnan(v) else v)
                       for k, v in r.items()} for r in df.to_dict("records")}
    tables, figures = [], []
    mains = [(k, v) for k, v in roles.items() if v["role"] == "main" and k in rows]
    hist_entries = [(v["solver"], arrays(k)) for k, v in mains]
    fig = plots.histories(hist_entries, f"Nu_m(t) on both walls, Ra = {p['ra']:g}")
    if fig is not None:
        figures.append(fig)
    summary = []
    for k, v in mains:
        s = v["solver"]
        a = arrays(k)
        row = rows[k]
        tts = time_to_steady(a.get("history_t", []), a.get("history_nu_hot", []))
        refined = next((rk for rk, rv in roles.items() if rv["solver"] == s
                        and rv["role"] == "refined" and rk in rows), None)
        diff = history_difference(a, arrays(refined)) if refined else None
        summary.append([s, str(row["resolution"]), row["status"], fmt(row.get("t_final"), 4),
                        fmt(row.get("nu_hot_mean"), 5), fmt(row.get("nu_cold_mean"), 5),
                        "not steady by t final" if tts is None else f"{tts:.4g}",
                        "—" if diff is None else f"{100 * diff:.3g} %",
                        fmt(row.get("wall_s"), 3)])
    tables.append(Table(f"Transient runs to t = {p['t_end']:g}", [
        "solver", "resolution", "status", "t final", "Nu hot (t final)", "Nu cold (t final)",
        "time to steady (1 % band)", "history change with refined dt", "wall s"], summary,
        notes=["Time to steady: first time after which the hot-wall Nu stays within 1 % of its "
               "value at t final. Refined dt: dt_safety and dt halved, rk_tolerance / 10; the "
               "column is the largest relative difference of Nu_hot(t) between the two runs."]))
    snaps = p.get("snapshot_roles", [])
    first_t = {}
    for v in snaps:  # labels in time order (the earliest instant of each)
        first_t[v["label"]] = min(first_t.get(v["label"], math.inf), v["t"])
    labels = sorted(first_t, key=first_t.get)
    for label in labels:
        entries = [(f"{v['solver']} (t = {v['t']:.4g})", arrays(v["key"])) for v in snaps
                   if v["label"] == label and v["key"] in rows]
        name = label if isinstance(label, str) else f"t = {label:g}"
        fig = plots.field_pictures(entries, f"{name}: streamlines and isotherms")
        if fig is not None:
            figures.append(fig)
        fig = plots.wall_nusselt(entries, f"{name}: local Nu on the hot wall")
        if fig is not None:
            figures.append(fig)
    return Report(title=f"cavitybench transient: Ra = {p['ra']:g} from the seed's initial state",
                  intro=["Rest and T = 1 - x at t = 0 (the seed's initial state); time in units "
                         "of L^2/alpha."], tables=tables, figures=figures)
