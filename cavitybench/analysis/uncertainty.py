"""Uncertainties and accuracy verdicts: one coverage everywhere.

Every uncertainty cavitybench reports is an expanded uncertainty at about 95 % coverage
(:data:`COVERAGE`): k standard errors for a time average or the mean of seeded repeats, with k
the two-sided 95 % Student-t factor of the estimate's degrees of freedom (2 for many samples,
3.18 for the four batches of a batch-means estimate: :func:`coverage_factor`), the grid
convergence index (which carries its safety factor 1.25 and is read at that level,
Celik et al. 2008) for the finest run of a refinement; for a literature value, the accuracy
its source states (de Vahl Davis 1983: 0.1 % at Ra = 1e3 to 1 % at 1e6), else half a unit of
its last printed digit (:attr:`~cavitybench.analysis.literature.ReferenceValue.uncertainty`).
Where none can be estimated the value is None, never 0.

A verdict sets a run's error e against a reference against both uncertainties (Coleman &
Steele's validation comparison): the uncertainty covers the error when

    |e| <= sqrt(u_run^2 + u_ref^2),

and the flags mark errors beyond 1 % and 10 %. A verdict also has a place for physical
stability (a steady state past the onset of unsteadiness), filled where it is known.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

from cavitybench.api.scene import physical_part
from cavitybench.api.solver import Status
from cavitybench.base.formatting import fmt, missing
from cavitybench.numerics.steady import coverage_factor

#: The one coverage of every reported uncertainty.
COVERAGE = ("about 95 % (k standard errors, k the Student-t factor of their degrees of freedom; "
            "the GCI with its safety factor)")

#: Relative errors that flag a value.
FLAGS = ((0.10, "> 10 %"), (0.01, "> 1 %"))

#: The marks a verdict's cell text carries (:meth:`Verdict.text`) and how a report shows them
#: (:mod:`cavitybench.report.model`: an HTML cell class, a bold Markdown cell), worst first.
CELL_MARKS = (("[> 10 %]", "bad"), ("[> 1 %]", "warn"), ("[u < |e|]", "uncovered"))

#: Safety factor of the grid convergence index for three grids (Roache 1997).
SAFETY_FACTOR = 1.25

GCI_KIND = "discretisation: GCI-style estimate from the stored ladder (Celik et al. 2008)"
REPEATS_KIND = "k x standard error of the mean of seeded repeats"


@dataclass(frozen=True)
class Verdict:
    """A run's value against a reference."""

    error: float  #: relative error (value / reference - 1)
    u_run: float | None  #: the run's expanded uncertainty, relative
    u_ref: float  #: the reference's, relative
    flag: str  #: "", "> 1 %" or "> 10 %"
    covered: bool | None  #: |e| <= sqrt(u_run^2 + u_ref^2); None without u_run
    physically_stable: bool | None = None  #: None: not known

    def text(self) -> str:
        """The cell text: error in %, flag, and a mark where the uncertainty misses it."""
        out = f"{100 * self.error:+.3f}"
        if self.flag:
            out += f" [{self.flag}]"
        if self.covered is False:
            out += " [u < |e|]"
        return out


def error_flag(error: float) -> str:
    """The flag of a relative error (:data:`FLAGS`): "> 10 %", "> 1 %" or ""."""
    return next((label for limit, label in FLAGS if abs(error) > limit), "")


def verdict(value: float, u_run: float | None, ref) -> Verdict:
    """The verdict of ``value`` (with expanded uncertainty ``u_run``, absolute) against a
    :class:`~cavitybench.analysis.literature.ReferenceValue`."""
    e = value / ref.value - 1
    u_ref = ref.uncertainty / abs(ref.value)
    rel_run = None if u_run is None else abs(u_run / ref.value)
    flag = error_flag(e)
    covered = None if rel_run is None else abs(e) <= math.hypot(rel_run, u_ref)
    return Verdict(e, rel_run, u_ref, flag, covered)


def run_uncertainty(row: dict, metric: str) -> tuple[float | None, str | None]:
    """The stored (expanded) uncertainty of a row's metric and its kind."""
    u = (row.get("uncertainty") or {}).get(metric)
    return u, (row.get("uncertainty_kind") or {}).get(metric) if u is not None else None


def repeat_uncertainty(values: list[float]) -> float | None:
    """The expanded uncertainty of the mean of seeded repeats, k standard errors (None below
    two repeats)."""
    if len(values) < 2:
        return None
    n = len(values)
    mean = sum(values) / n
    return coverage_factor(n) * math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1) / n)


def with_uncertainty(value, u, digits: int = 5) -> str:
    """``value ± u`` (u with two significant digits), or the value alone without u."""
    if missing(value):
        return "—"
    if missing(u):
        return fmt(value, digits)
    return f"{fmt(value, digits)} ± {u:.2g}"


#: What a :func:`row_cell` shows, for a report's notes.
ROW_CELL_NOTE = ("Cells: value ± u (the run's own uncertainty where it has one, " + COVERAGE
                 + ") and the error in %, flagged [> 1 %], [> 10 %] and [u < |e|] where the "
                 "run's and the reference's uncertainties do not cover the error.")


def row_cell(row: dict | None, metric: str, ref, digits: int = 6) -> str:
    """A run's value in a report cell: ``value ± u`` (its stored expanded uncertainty, where
    it has one) and, against ``ref``, the error in % with its verdict's flags (:meth:`Verdict.
    text`); the run's status where it has no value, "not run" without a row."""
    if row is None:
        return "not run"
    if row.get(metric) is None:
        return row["status"]
    v, u = row[metric], run_uncertainty(row, metric)[0]
    return with_uncertainty(v, u, digits) + (
        "" if ref is None else f" ({verdict(v, u, ref).text()} %)")


def estimate_errors(rows: list[dict], metrics=("nu_hot_mean", "u_max", "v_max")) -> dict[int, dict] | None:
    """Error estimate of every run (rows sorted coarse to fine), from the finest three.

    Monotone convergence: the GCI-style estimate Fs |f - f_ext| / |f_ext| with the Richardson
    value f_ext and the safety factor Fs = 1.25 of the three-grid procedure (Roache 1997;
    Celik et al. 2008). Oscillatory convergence has no order; the half range of the three solutions is
    taken as the uncertainty of the finest (Stern et al. 2001), and a coarser run's estimate
    is its distance from the finest plus that half range. None when any metric is missing,
    or is zero on the finest grid (a relative error of zero has no meaning).
    """
    # grid convergence: not needed by a small run
    from cavitybench.analysis.convergence import three_grid

    if len(rows) < 3:
        return None
    fine3 = rows[-3:]
    out: dict[int, dict] = {int(r["resolution"]): {} for r in rows}
    for m in metrics:
        vals = [r.get(m) for r in fine3]
        if any(v is None for v in vals):
            return None
        res = three_grid([r["h_eff"] for r in fine3], vals)
        ext = res.extrapolated
        if vals[-1] == 0 or ext == 0:
            # no relative error of a zero (u_max in pure conduction): no estimate
            return None
        if res.behaviour == "monotone" and ext is not None and math.isfinite(ext):
            for r in rows:
                out[int(r["resolution"])][m] = SAFETY_FACTOR * abs(r[m] - ext) / abs(ext)
        elif res.behaviour in ("oscillatory", "converged"):
            finest = vals[-1]
            half = 0.5 * (max(vals) - min(vals))
            for r in rows:
                out[int(r["resolution"])][m] = (abs(r[m] - finest) + half) / abs(finest)
        else:
            return None
    return out




def _ladder_key(row: dict) -> tuple:
    scene = physical_part(row["scene"], ("mode", "steady_tol"))
    return (row["solver"], json.dumps(scene, sort_keys=True),
            json.dumps(row["options"], sort_keys=True), row.get("repeat") or 0)


def ladder_uncertainties(records: list[dict], metrics) -> dict:
    """Discretisation uncertainties from every stored ladder: key -> {metric: (u, kind)}.

    Converged steady runs of one solver with the same physics and options at three or more
    resolutions form a ladder; each run gets the estimate of :func:`estimate_errors` (the
    GCI-style Fs |f - f_ext| from the finest three grids, or the half range where they
    oscillate) per metric, absolute.
    """
    ladders: dict = {}
    for r in records:
        if r["status"] == Status.CONVERGED and r["scene"].get("mode") == "steady":
            ladders.setdefault(_ladder_key(r), {}).setdefault(int(r["resolution"]), r)
    out: dict = {}
    for by_res in ladders.values():
        rows = [by_res[n] for n in sorted(by_res)]
        for m in metrics:
            try:
                est = estimate_errors(rows, (m,)) if len(rows) >= 3 else None
            except ArithmeticError:
                # a ladder of any study in the store, however degenerate, may not crash the
                # report being rendered: it goes without this estimate
                est = None
            for r in rows if est else ():
                rel = est[int(r["resolution"])][m]
                out.setdefault(r["key"], {})[m] = (rel * abs(r[m]), GCI_KIND)
    return out


def combined(row: dict, metric: str, ladder: dict) -> tuple[float | None, str | None]:
    """A row's expanded uncertainty of ``metric``: its own (a time average's, for instance)
    and its discretisation estimate, in quadrature. A row with an estimate of its own
    (:mod:`cavitybench.analysis.estimate`: two-grid, Fs 3, its order checked by three runs)
    keeps it. A stored ladder's estimate (three grids, the order observed, Fs 1.25) serves a
    row without one: on the ladders in the coverage study's store, as coarse as the
    estimate's own, the Fs 1.25 estimate lost coverage (seven covered values of fd, fem and
    grid-isph became misses)."""
    disc = ladder.get(row["key"], {}).get(metric)
    estimated = row.get("discretisation") or {}
    if disc is None or estimated.get("status") == "estimated":
        return run_uncertainty(row, metric)
    own, kind = run_uncertainty(row, metric)
    if own is None:
        return disc
    return math.hypot(own, disc[0]), f"{kind} + {disc[1]}"
