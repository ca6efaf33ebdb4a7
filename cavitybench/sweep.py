"""`cavitybench sweep`: metrics against Ra per solver, with the references overlaid."""

from __future__ import annotations

import dataclasses

from . import reference
from .formatting import fmt, ra_tag
from .report import Report, Table
from .scene import scene_for_ra
from .study import Study
from .uncertainty import COVERAGE, run_uncertainty, verdict, with_uncertainty

#: Metrics a sweep tabulates and plots.
SWEEP_METRICS = (("Nu hot mean", "nu_hot_mean"), ("u_max at x = 0.5", "u_max"),
                 ("v_max at y = 0.5", "v_max"), ("Nu_max", "nu_max"), ("|psi| mid", "psi_mid"))


def _cell(r: dict | None, metric: str, ref) -> str:
    if r is None:
        return "not run"
    if r.get(metric) is None:
        return r["status"]
    v = r[metric]
    return with_uncertainty(v, run_uncertainty(r, metric)[0], 6) + (
        "" if ref is None else f" ({verdict(v, run_uncertainty(r, metric)[0], ref).text()} %)")


def _metric_table(label, metric, solvers, ras, by) -> Table:
    rows = []
    for ra in ras:
        ref = reference.primary(ra, metric)
        rows.append([f"{ra:g}", "—" if ref is None else f"{ref.value:.6g} ({ref.source})"]
                    + [_cell(by.get((s, ra)), metric, ref) for s in solvers])
    return Table(f"{label} against Ra", ["Ra", "primary reference"] + solvers, rows)


def _series(metric, solvers, ras, by) -> dict:
    """solver -> (Ra values, |metric|) over its runs with a nonzero value."""
    out = {}
    for s in solvers:
        vals = [(ra, by.get((s, ra), {}).get(metric)) for ra in ras]
        pts = [(ra, v) for ra, v in vals if v not in (None, 0)]
        if pts:
            out[s] = ([p[0] for p in pts], [abs(p[1]) for p in pts])
    return out


def _metric_figure(label, metric, solvers, ras, by):
    from . import plots

    series = _series(metric, solvers, ras, by)
    if not series or not all(ra > 0 for ra in ras):
        return None
    refs = [(ra, reference.primary(ra, metric)) for ra in ras]
    refs = [(ra, r.value) for ra, r in refs if r is not None]
    lines = {"primary reference": ([p[0] for p in refs], [p[1] for p in refs])} if refs else {}
    return plots.metric_against_ra(series, lines, metric, f"{label} against Ra")


def _runs_table(recs) -> Table:
    return Table("Runs", ["solver", "Ra", "resolution", "status", "reason", "wall s", "peak MB"],
                 [[r["solver"], f"{r['ra']:g}", str(r["resolution"]), r["status"],
                   r.get("reason") or "", fmt(r.get("wall_s"), 3),
                   fmt(r.get("peak_memory_mb"), 4)]
                  for r in sorted(recs, key=lambda r: (r["solver"], r["ra"]))])


def build_sweep_report(recs: list[dict], solvers: list[str], ras: list[float]) -> Report:
    """Tables and figures of metrics against Ra for the stored rows of a sweep."""
    by = {(r["solver"], float(r["ra"])): r for r in recs}
    tables = [_metric_table(lab, m, solvers, ras, by) for lab, m in SWEEP_METRICS]
    figures = [f for f in (_metric_figure(lab, m, solvers, ras, by) for lab, m in SWEEP_METRICS)
               if f is not None]
    return Report(title=f"cavitybench sweep: Ra = {', '.join(ra_tag(r) for r in ras)}",
                  intro=["Each solver at its stated resolution over the Ra range; errors "
                         "against the primary reference of each (Ra, quantity) "
                         "(reference_data/primary.csv).",
                         f"Cells: value ± u ({COVERAGE}; where the run gives one) and the "
                         "error in %, flagged [> 1 %], [> 10 %] and [u < |e|] where the "
                         "uncertainties do not cover the error."],
                  tables=tables + [_runs_table(recs)], figures=figures)


@dataclasses.dataclass
class SweepStudy(Study):
    """Each solver at one resolution over a list of Ra."""

    solvers: list
    ras: list
    resolutions: dict = dataclasses.field(default_factory=dict)

    kind = "sweep"

    def cases(self) -> list:
        from .runner import Case

        return [Case(s, scene_for_ra(ra), self.resolutions.get(s)) for s in self.solvers
                for ra in self.ras]

    @classmethod
    def render(cls, record, store) -> Report:
        return build_sweep_report(store.records(record.keys), record.params["solvers"],
                                  record.params["ras"])
