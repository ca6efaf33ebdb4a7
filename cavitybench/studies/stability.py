"""`cavitybench stability`: maps of where each solver runs, fails, or finds no steady state.

A map has two axes chosen from Ra, Pr, resolution and the time step (a factor on each
solver's time-step option, the option whose role is ``time_step``: 2 doubles the step); every
cell is one run in a child process with a hard time limit, so each ends with a status and the
map never hangs or crashes:

- ``stable``: converged, with evidence that the flow stays there
  (:func:`cavitybench.analysis.stability.physical_verdict`: the run's own eigenvalues decay,
  or its Ra is below a known onset of unsteadiness);
- ``physically unstable``: converged to a steady state past the scene's onset of unsteadiness
  (:func:`cavitybench.studies.onset.physical_onset`), or whose own eigenvalues grow:
  numerically stable, physically not;
- ``unknown``: converged, with no evidence either way (no eigenvalues, no known onset);
- ``under-resolved``: converged, but its error estimate on Nu, u_max or v_max exceeds 1 %
  (:func:`cavitybench.analysis.estimate.resolution_verdict`);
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

import dataclasses

import numpy as np

from cavitybench.analysis.estimate import UNDER_RESOLVED, resolution_verdict
from cavitybench.analysis.stability import UNSTABLE, physical_verdict
from cavitybench.api import arrays as names
from cavitybench.api.scene import scene_for_ra
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.onset import physical_onset

#: The axes a map can have.
AXES = ("ra", "pr", "resolution", "time_step")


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


def classify(row: dict, arrays: dict | None, onset: tuple | None = None) -> tuple[str, str]:
    """(cell status, detail) of one run. ``onset``: (Ra_c, source) of the scene's onset of
    unsteadiness (:func:`cavitybench.studies.onset.physical_onset`): a steady state converged past it
    is on the unstable branch, numerically fine but not what the flow does."""
    status = row["status"]
    if status == Status.CONVERGED:
        physical = physical_verdict(row, onset)
        if physical is None:  # a transient run that reached its end
            return "stable", ""
        verdict, evidence = physical
        if verdict == UNSTABLE:
            return UNSTABLE, f"a steady state {evidence}"
        resolved, metric, u = resolution_verdict(row)
        if resolved == UNDER_RESOLVED:
            bar = (f"{metric} ± {100 * u:.3g} %" if metric is not None else
                   (row.get("discretisation") or {}).get("status", ""))
            return UNDER_RESOLVED, f"{bar} (stability: {verdict}, {evidence})"
        return verdict, evidence
    if status in (Status.MAX_STEPS, Status.TIMEOUT) and arrays and names.HISTORY_T in arrays:
        osc = oscillation(arrays[names.HISTORY_T], arrays[names.HISTORY_NU_HOT])
        if osc is not None:
            return "unsteady", (f"period {osc['period']:.4g}, amplitude {osc['amplitude']:.3g}, "
                                f"mean Nu {osc['mean']:.5g} over {osc['periods']} periods")
    return status, row.get("reason") or ""


def axis_value(row: dict, axis: str, factors: dict):
    """The value of a run on one axis of the map (``factors``: run key -> time-step factor)."""
    if axis == "resolution":
        return int(row["resolution"])
    if axis == "time_step":
        return float(factors.get(row["key"], 1.0))
    if axis == "dt_safety":  # the axis of stability records stored before option roles
        return float(row["options"].get("dt_safety", float("nan")))
    return float(row[axis])


def _solver_section(solver: str, recs: list, store, p: dict) -> tuple:
    xa, ya = p["x_axis"], p["y_axis"]
    factors = p.get("time_step_factors", {})
    cells, rows = {}, []
    for r in recs:
        st, detail = classify(r, store.arrays(r["key"]), physical_onset(r["scene"], store))
        xv, yv = axis_value(r, xa, factors), axis_value(r, ya, factors)
        cells[(yv, xv)] = st
        rows.append([axis_label(xv, xa), axis_label(yv, ya), st,
                     "" if r.get("steps") is None else str(int(r["steps"])),
                     fmt(r.get("t_final"), 4), fmt(r.get("wall_s"), 3),
                     detail or (r.get("reason") or ""), r["key"]])
    xs, ys = sorted({k[1] for k in cells}), sorted({k[0] for k in cells})
    fig = plots.status_map(ys, xs, cells, f"{solver}: {ya} against {xa}", xa, ya,
                           labels=(lambda v: axis_label(v, ya), lambda v: axis_label(v, xa)))
    rows.sort(key=lambda r: (float(r[1]), float(r[0])))
    table = Table(f"{solver}: every cell", [xa, ya, "status", "steps", "t final", "wall s",
                                             "reason / oscillation", "run key"], rows)
    return table, fig


def axis_label(value, axis: str) -> str:
    """A map axis value as text: Ra in the reports' one notation (1e5), the rest as numbers."""
    return ra_tag(float(value)) if axis == "ra" else f"{value:g}"


def build_stability_report(recs: list[dict], p: dict, store) -> Report:
    """Maps and cell tables of a stored stability study (``p``: its parameters)."""
    tables, figures = [], []
    for solver in p["solvers"]:
        table, fig = _solver_section(solver, [r for r in recs if r["solver"] == solver],
                                     store, p)
        tables.append(table)
        figures.append(fig)
    return Report(title="cavitybench stability map", intro=[
        f"Axes: {p['x_axis']} (x) and {p['y_axis']} (y); fixed: " + ", ".join(
            f"{k} = {v}" for k, v in p.get("fixed", {}).items()) + ". Each cell ran in a "
        f"child process with a hard limit of {p.get('hard_timeout')} s.",
        "Statuses: stable (converged, and its own eigenvalues decay or its Ra is below a "
        "known onset of unsteadiness), physically unstable (converged, numerically fine, "
        "but past the onset of unsteadiness of its scene: our own `cavitybench onset` result "
        "where the store has one, else Le Quéré & Behnia 1998 / Winters 1987; or its own "
        "eigenvalues grow), unknown (converged, with no evidence of either), under-resolved "
        "(converged, its error estimate on Nu, u_max or v_max above 1 %), diverged (reason), "
        "unsteady (no steady state, Nu oscillating: period and amplitude measured from the "
        "history), timeout, error."],
        tables=tables, figures=figures)


def _scene(ra: float, pr: float):
    scene = scene_for_ra(ra).with_(pr=pr) if ra > 0 else \
        scene_for_ra(1e3).with_(ra=0.0, pr=pr, name="conduction")
    return scene.with_(name=f"{scene.name}-pr{pr:g}") if pr != 0.71 else scene


@dataclasses.dataclass
class StabilityStudy(Study):
    """A map over two of :data:`AXES`; the other axes take their first value.

    ``resolutions`` None: each solver's minimum and first two ladder steps. ``time_steps``
    None: each solver's default time step; otherwise factors on it, for every solver with a
    time-step option.
    """

    solvers: list
    x_axis: str = "ra"
    y_axis: str = "resolution"
    ras: list = dataclasses.field(default_factory=lambda: [1e3, 1e4, 1e5, 1e6])
    prs: list = dataclasses.field(default_factory=lambda: [0.71])
    resolutions: list | None = None
    time_steps: list | None = None
    hard_timeout: float | None = None

    kind = "stability"

    def summary(self, record, report, store) -> list[str]:
        """The counts of each class of cell, per solver and in all."""
        lines, total = [], {}
        for table in report.tables:
            if not table.title.endswith(": every cell"):
                continue
            k = table.columns.index("status")
            counts: dict = {}
            for row in table.rows:
                cls = str(row[k]).replace("**", "")
                counts[cls] = counts.get(cls, 0) + 1
                total[cls] = total.get(cls, 0) + 1
            solver = table.title.rsplit(": every cell", 1)[0]
            lines.append(f"{solver}: " + ", ".join(f"{v} {c}" for c, v in sorted(counts.items())))
        if total:
            lines.append("all: " + ", ".join(f"{v} {c}" for c, v in sorted(total.items())))
        return lines

    def __post_init__(self):
        for axis, name in ((self.x_axis, "--x"), (self.y_axis, "--y")):
            if axis not in AXES:
                raise InputError(name, axis, f"one of {list(AXES)}")
        if self.x_axis == self.y_axis:
            raise InputError("--y", self.y_axis, f"an axis other than --x ({self.x_axis})")
        if any(v < 0 for v in self.ras) or any(v <= 0 for v in self.prs):
            raise InputError("--ra/--pr", (self.ras, self.prs), "Ra >= 0, Pr > 0")
        if self.time_steps is not None:
            for s in self.solvers:
                if registry.get_solver_class(s).time_step_option() is None:
                    raise InputError("--time-step", self.time_steps,
                                     f"solvers with a time-step option ({s} has none)")

    def stem(self) -> str:
        return f"stability-{self.x_axis}-{self.y_axis}"

    def _solver_cases(self, s: str) -> list:
        cls = registry.get_solver_class(s)
        ress = self.resolutions or sorted({cls.min_resolution, *cls.refinement_ladder[:2]})
        spec = cls.time_step_option()
        steps = [(None, {})] if self.time_steps is None else \
            [(f, {spec.name: spec.time_step_value(f)}) for f in self.time_steps]
        out = []
        for ra in self.ras:
            for pr in self.prs:
                for n in ress:
                    out += [(f, Case(s, _scene(ra, pr), n, opts)) for f, opts in steps]
        return out

    def cases(self) -> list:
        self._factors = {}
        cases = []
        for s in self.solvers:
            for f, case in self._solver_cases(s):
                if f is not None:
                    self._factors[case.key] = f
                cases.append(case)
        return cases

    def params(self) -> dict:
        p = super().params()
        values = {"ra": self.ras, "pr": self.prs, "time_step": self.time_steps or [None]}
        p["fixed"] = {k: v[0] for k, v in values.items()
                      if k not in (self.x_axis, self.y_axis) and v != [None]}
        p["time_step_factors"] = getattr(self, "_factors", {})
        return p

    @classmethod
    def render(cls, record, store) -> Report:
        return build_stability_report(store.records(record.keys), record.params, store)
