"""`cavitybench transient`: the seed's transient study (its Figures 4-8) for every solver.

For a transient scene (from the seed's initial state: rest, T = 1 - x), per solver:

- Nu_m(t) on the hot and the cold wall on one plot (seed Fig. 4);
- snapshots of streamlines and isotherms at the requested times (seed Figs. 5-8; each
  snapshot time is its own run ending there, so every picture comes from stored arrays), and
  the local Nu(y) on the hot wall at those times;
- the time to steady state: the first time after which the hot-wall Nu stays within 1 % of its
  final value;
- a time-step convergence check: the same run with the time step halved (through the
  solver's option whose role is ``time_step``, :meth:`OptionSpec.time_step_value`) and the
  largest difference between the two Nu_m(t) histories on the common times.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cavitybench.api import arrays as names
from cavitybench.api.scene import scene_for_ra
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study


def refined_time_step_options(cls) -> dict | None:
    """The options that halve the solver's time step (found by the option's role), or None
    if it has no time-step option."""
    spec = cls.time_step_option()
    return None if spec is None else {spec.name: spec.time_step_value(0.5)}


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
    if names.HISTORY_T not in a or names.HISTORY_T not in b:
        return None
    ta, na = a[names.HISTORY_T], a[names.HISTORY_NU_HOT]
    tb, nb = b[names.HISTORY_T], b[names.HISTORY_NU_HOT]
    ok = np.isfinite(na) & (ta >= tb.min()) & (ta <= tb.max())
    okb = np.isfinite(nb)
    if ok.sum() < 2 or okb.sum() < 2:
        return None
    nbi = np.interp(ta[ok], tb[okb], nb[okb])
    return float(np.max(np.abs(na[ok] - nbi)) / np.max(np.abs(na[ok])))


def _summary_line(k: str, v: dict, row: dict, roles: dict, rows: dict, store) -> list[str]:
    a = store.arrays(k)
    tts = time_to_steady(a.get(names.HISTORY_T, []), a.get(names.HISTORY_NU_HOT, []))
    refined = next((rk for rk, rv in roles.items() if rv["solver"] == v["solver"]
                    and rv["role"] == "refined" and rk in rows), None)
    diff = history_difference(a, store.arrays(refined)) if refined else None
    return [v["solver"], str(row["resolution"]), row["status"], fmt(row.get("t_final"), 4),
            fmt(row.get("nu_hot_mean"), 5), fmt(row.get("nu_cold_mean"), 5),
            "not steady by t final" if tts is None else f"{tts:.4g}",
            "—" if diff is None else f"{100 * diff:.3g} %", fmt(row.get("wall_s"), 3), k]


def _snapshot_figures(snaps: list, rows: dict, store) -> list:
    first_t: dict = {}
    for v in snaps:  # labels in time order (the earliest instant of each)
        first_t[v["label"]] = min(first_t.get(v["label"], math.inf), v["t"])
    figures = []
    for label in sorted(first_t, key=first_t.get):
        entries = [(f"{v['solver']} (t = {v['t']:.4g})", store.arrays(v["key"])) for v in snaps
                   if v["label"] == label and v["key"] in rows]
        name = label if isinstance(label, str) else f"t = {label:g}"
        for fig in (plots.field_pictures(entries, f"{name}: streamlines and isotherms"),
                    plots.wall_nusselt(entries, f"{name}: local Nu on the hot wall")):
            if fig is not None:
                figures.append(fig)
    return figures


def build_transient_report(recs: list[dict], p: dict, store) -> Report:
    """Histories, the time-step check and the snapshots of a stored transient study."""
    roles = p["roles"]  # key -> {"solver", "role": "main" | "refined", "t"}
    rows = {r["key"]: r for r in recs}
    mains = [(k, v) for k, v in roles.items() if v["role"] == "main" and k in rows]
    figures = []
    fig = plots.histories([(v["solver"], store.arrays(k)) for k, v in mains],
                          f"Nu_m(t) on both walls, Ra = {ra_tag(p['ra'])}")
    if fig is not None:
        figures.append(fig)
    summary = [_summary_line(k, v, rows[k], roles, rows, store) for k, v in mains]
    table = Table(f"Transient runs to t = {p['t_end']:g}", [
        "solver", "resolution", "status", "t final", "Nu hot (t final)", "Nu cold (t final)",
        "time to steady (1 % band)", "history change with refined dt", "wall s", "run key"],
        summary,
        notes=["Time to steady: first time after which the hot-wall Nu stays within 1 % of its "
               "value at t final. Refined dt: the run with each solver's time step halved "
               "(through its time-step option); the column is the largest relative difference "
               "of Nu_hot(t) between the two runs."])
    figures += _snapshot_figures(p.get("snapshot_roles", []), rows, store)
    return Report(title=f"cavitybench transient: Ra = {ra_tag(p['ra'])} from the seed's "
                        "initial state",
                  intro=["Rest and T = 1 - x at t = 0 (the seed's initial state); time in units "
                         "of L^2/alpha."], tables=[table], figures=figures)


@dataclasses.dataclass
class TransientStudy(Study):
    """Every transient-capable solver from the seed's initial state to ``t_end``, with its
    time step refined once, and field snapshots (each its own run) at ``snapshots`` or, when
    None, at the seed's instants found in each solver's own history."""

    solvers: list
    ra: float = 1e4
    resolutions: dict = dataclasses.field(default_factory=dict)
    t_end: float = 0.3
    history_interval: float = 0.002
    snapshots: list | None = None

    kind = "transient"
    answer_tables = ("Transient runs to t",)

    def __post_init__(self):
        self.solvers = [s for s in self.solvers
                        if "transient" in registry.get_solver_class(s).capabilities.modes]
        if any(not 0 < t <= self.t_end for t in self.snapshots or ()):
            raise InputError("--snapshots", self.snapshots,
                             f"'auto' or times in (0, t_end = {self.t_end:g}]")

    def stem(self) -> str:
        return f"transient-ra{ra_tag(self.ra)}"

    def _base(self):
        return scene_for_ra(self.ra).with_(mode="transient", t_end=self.t_end,
                                           history_interval=self.history_interval)

    def cases(self) -> list:
        """The main run of every solver and its refined-step twin (the snapshots come after
        them: :meth:`execute`)."""
        cases, self._roles = [], {}
        for s in self.solvers:
            main = Case(s, self._base(), self.resolutions.get(s))
            cases.append(main)
            self._roles[main.key] = {"solver": s, "role": "main", "t": self.t_end}
            refined = refined_time_step_options(registry.get_solver_class(s))
            if refined:
                c = Case(s, self._base(), self.resolutions.get(s), refined)
                cases.append(c)
                self._roles[c.key] = {"solver": s, "role": "refined", "t": self.t_end}
        return cases

    def _snapshot_cases(self, store) -> list:
        snaps, self._snapshot_roles = [], []
        for key, role in self._roles.items():
            if role["role"] != "main":
                continue
            s = role["solver"]
            if self.snapshots is not None:
                marks = {t: t for t in self.snapshots}
            else:  # the seed's instants, from this solver's own history
                a = store.arrays(key)
                if names.HISTORY_T not in a:
                    continue
                marks = characteristic_times(a[names.HISTORY_T], a[names.HISTORY_NU_HOT])
            for label, t in marks.items():
                c = Case(s, self._base().with_(t_end=t, history_interval=min(
                    self.history_interval, t)), self.resolutions.get(s))
                snaps.append(c)
                self._snapshot_roles.append({"key": c.key, "solver": s, "t": t,
                                             "label": label})
        return snaps

    def execute(self, runner) -> list:
        cases = self.cases()
        runner(cases, self.kind)
        snaps = self._snapshot_cases(runner.result_store())
        runner(snaps, "snapshots")
        return cases + snaps

    def params(self) -> dict:
        return {"ra": self.ra, "t_end": self.t_end, "roles": self._roles,
                "snapshot_roles": self._snapshot_roles}

    @classmethod
    def render(cls, record, store) -> Report:
        return build_transient_report(store.records(record.keys), record.params, store)
