"""`cavitybench sweep`: metrics against Ra per solver, with the references overlaid."""

from __future__ import annotations

import math

import pandas as pd

from . import reference
from .compare import fmt
from .report import Report, Table

#: Metrics a sweep tabulates and plots.
SWEEP_METRICS = (("Nu hot mean", "nu_hot_mean"), ("u_max at x = 0.5", "u_max"),
                 ("v_max at y = 0.5", "v_max"), ("Nu_max", "nu_max"), ("|psi| mid", "psi_mid"))


def _records(df: pd.DataFrame, keys) -> list[dict]:
    df = df[df["key"].isin(keys)]
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()}
            for r in df.to_dict("records")]


def build_sweep_report(df: pd.DataFrame, record) -> Report:
    from . import plots

    recs = _records(df, record.keys)
    solvers = record.params["solvers"]
    ras = record.params["ras"]
    by = {(r["solver"], float(r["ra"])): r for r in recs}
    tables, figures = [], []
    for label, metric in SWEEP_METRICS:
        cols = ["Ra", "primary reference"] + solvers
        rows = []
        for ra in ras:
            ref = reference.primary(ra, metric)
            line = [f"{ra:g}", "—" if ref is None else f"{ref.value:.6g} ({ref.source})"]
            for s in solvers:
                r = by.get((s, ra))
                if r is None:
                    line.append("not run")
                elif r.get(metric) is None:
                    line.append(r["status"])
                else:
                    v = r[metric]
                    line.append(fmt(v, 6) + ("" if ref is None else
                                             f" ({100 * (v / ref.value - 1):+.2f} %)"))
            rows.append(line)
        tables.append(Table(f"{label} against Ra", cols, rows))
        series = {}
        for s in solvers:
            pts = [(ra, by[(s, ra)][metric]) for ra in ras
                   if (s, ra) in by and by[(s, ra)].get(metric) not in (None, 0)]
            if pts:
                series[s] = ([p[0] for p in pts], [abs(p[1]) for p in pts])
        refs = [(ra, reference.primary(ra, metric)) for ra in ras]
        refs = [(ra, r.value) for ra, r in refs if r is not None]
        if series and all(ra > 0 for ra in ras):
            figures.append(plots.metric_against_ra(
                series, {"primary reference": ([p[0] for p in refs], [p[1] for p in refs])}
                if refs else {}, metric, f"{label} against Ra"))
    runs = Table("Runs", ["solver", "Ra", "resolution", "status", "reason", "wall s", "peak MB"],
                 [[r["solver"], f"{r['ra']:g}", str(r["resolution"]), r["status"],
                   r.get("reason") or "", fmt(r.get("wall_s"), 3),
                   fmt(r.get("peak_memory_mb"), 4)]
                  for r in sorted(recs, key=lambda r: (r["solver"], r["ra"]))])
    tables.append(runs)
    return Report(title=f"cavitybench sweep: Ra = {', '.join(f'{r:g}' for r in ras)}",
                  intro=["Each solver at its stated resolution over the Ra range; errors "
                         "against the primary reference of each (Ra, quantity) "
                         "(reference_data/primary.csv)."],
                  tables=tables, figures=figures)
