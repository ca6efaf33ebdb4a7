"""The report of a campaign: a sweep over several fields at once (Ra x Pr x aspect x walls,
issue 34), summarised so that it stays readable at hundreds of runs.

A sweep over one field reads well as one table row per scene and one curve per solver
(:func:`cavitybench.studies.sweep.build_sweep_report`). A campaign of 800 runs would make
tables of 400 rows and no figure. Its report instead has

- one compact table: per solver, horizontal walls and aspect ratio, the runs, those without
  a converged state, the median wall time, and per metric the median and the largest
  |relative error| against the scene's reference, with how many of the runs' error bars cover
  their error (:func:`cavitybench.analysis.uncertainty.verdict`);
- the largest error of each solver and metric, with its scene and run key;
- the runs that did not converge (the first :data:`FAILED_SHOWN`);
- one figure per metric: |relative error| against Ra, one panel per walls and aspect ratio,
  one colour per Pr, one marker per solver (:func:`cavitybench.report.plots.campaign_errors`).

Its rows come from the store's index (:meth:`cavitybench.harness.store.ResultStore.load`), one
file for the whole campaign, not one per run.
"""

from __future__ import annotations

import json
import statistics

from cavitybench.analysis.reference import reference_for
from cavitybench.analysis.uncertainty import error_flag, run_uncertainty, verdict
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.scenes import scene_label

#: A sweep with more scenes than this is reported as a campaign.
CAMPAIGN_SCENES = 60

#: Runs without a converged state listed by name; the rest are counted.
FAILED_SHOWN = 30

#: The fields of a row a campaign report reads (from the index).
ROW_COLUMNS = ("key", "solver", "resolution", "status", "reason", "wall_s", "scene",
               "uncertainty", "uncertainty_kind")

#: What the summary table's cells are.
SUMMARY_NOTE = ("Each group is every Ra and Pr of one solver, walls and aspect ratio (height "
                "over width). An error cell is the median / largest |relative error| in % over "
                "the group's converged runs against each scene's reference; bars covering |e|: "
                "of the values with an error bar, those whose bar, combined with the "
                "reference's, covers the error (the run's discretisation estimate, README, "
                "\"Every value's error bar\").")

#: The statuses of a run with a state to judge.
GOOD = ("converged", "steady")


def is_campaign(scenes) -> bool:
    """Whether a sweep over ``scenes`` is reported as a campaign: past
    :data:`CAMPAIGN_SCENES` scenes, where a table row per scene stops being read."""
    return len(scenes) > CAMPAIGN_SCENES


def campaign_rows(store, keys, metrics) -> list[dict]:
    """The rows of ``keys`` as the report needs them, read through the store's index."""
    out = store.indexed_rows(keys, (*ROW_COLUMNS, *metrics))
    for row in out:
        for c in ("scene", "uncertainty", "uncertainty_kind"):
            if isinstance(row.get(c), str):
                row[c] = json.loads(row[c])
    return out


def _judged(rows, metrics, store_root) -> list[dict]:
    """Per row and metric with a value and a reference: its verdict (error, covered)."""
    out = []
    for row in rows:
        sd = row["scene"]
        for metric in metrics:
            value = row.get(metric)
            if value is None or row["status"] not in GOOD:
                continue
            ref = reference_for(sd, metric, store_root)
            if ref is None or ref.value == 0:
                continue
            v = verdict(value, run_uncertainty(row, metric)[0], ref)
            out.append({"row": row, "metric": metric, "error": v.error, "covered": v.covered})
    return out


def _walls(row) -> str:
    return row["scene"].get("horizontal_walls", "adiabatic")


def _aspect(row) -> float:
    return float(row["scene"].get("aspect", 1.0))


def _pct(e: float) -> str:
    return f"{100 * e:.3g}"


def _error_cell(errors: list[float]) -> str:
    """median / largest |error| in %, marked where the largest passes 1 % or 10 %."""
    if not errors:
        return "—"
    worst = max(errors)
    flag = error_flag(worst)
    return f"{_pct(statistics.median(errors))} / {_pct(worst)}" + (f" [{flag}]" if flag else "")


def _summary_table(rows, judged, solvers, metrics) -> Table:
    groups = sorted({(r["solver"], _walls(r), _aspect(r)) for r in rows},
                    key=lambda g: (solvers.index(g[0]) if g[0] in solvers else len(solvers),
                                   g[1], g[2]))
    table = []
    for solver, walls, aspect in groups:
        mine = [r for r in rows if (r["solver"], _walls(r), _aspect(r)) == (solver, walls, aspect)]
        keys = {r["key"] for r in mine}
        here = [j for j in judged if j["row"]["key"] in keys]
        bars = [j["covered"] for j in here if j["covered"] is not None]
        walls_s = [r["wall_s"] for r in mine if r.get("wall_s") is not None]
        table.append([solver, walls, f"{aspect:g}", str(len(mine)),
                      str(sum(r["status"] not in GOOD for r in mine)),
                      fmt(statistics.median(walls_s), 3) if walls_s else "—"]
                     + [_error_cell([abs(j["error"]) for j in here if j["metric"] == m])
                        for m in metrics]
                     + [f"{sum(bars)} of {len(bars)}" if bars else "—"])
    return Table("Summary over the sweep",
                 ["solver", "walls", "aspect", "runs", "not converged", "wall s (median)"]
                 + [f"{m} |e| %" for m in metrics] + ["bars covering |e|"], table,
                 notes=[SUMMARY_NOTE])


def _worst_table(judged, solvers, metrics) -> Table:
    out = []
    for solver in solvers:
        for metric in metrics:
            here = [j for j in judged if j["row"]["solver"] == solver and j["metric"] == metric]
            if not here:
                continue
            j = max(here, key=lambda j: abs(j["error"]))
            row = j["row"]
            out.append([solver, metric, f"{100 * j['error']:+.3g}", scene_label(row["scene"]),
                        str(row["resolution"]), row["key"]])
    return Table("Largest error of each solver and metric", ["solver", "metric", "error %",
                                                              "scene", "resolution", "run key"],
                 out, notes=["Run key: what `cavitybench export KEY` takes."])


def _failed_table(rows, solvers) -> Table | None:
    failed = sorted((r for r in rows if r["status"] not in GOOD),
                    key=lambda r: (r["solver"], float(r["scene"]["ra"]), r["key"]))
    if not failed:
        return None
    notes = [] if len(failed) <= FAILED_SHOWN else [
        (f"{len(failed) - FAILED_SHOWN} more runs did not converge; every run is in the "
         "store's table (`ResultStore(path).load()`).")]
    return Table(f"Runs without a converged state ({len(failed)})",
                 ["solver", "scene", "resolution", "status", "reason", "run key"],
                 [[r["solver"], scene_label(r["scene"]), str(r["resolution"]), r["status"],
                   (r.get("reason") or "")[:80], r["key"]] for r in failed[:FAILED_SHOWN]],
                 notes=notes)


def _figure(label, metric, rows, judged, solvers):
    walls = sorted({_walls(r) for r in rows})
    aspects = sorted({_aspect(r) for r in rows})
    panels = {}
    for j in judged:
        if j["metric"] != metric or j["error"] == 0:
            continue
        row = j["row"]
        panel = panels.setdefault((_walls(row), _aspect(row)), {})
        pts = panel.setdefault((row["solver"], float(row["scene"]["pr"])), ([], []))
        pts[0].append(float(row["scene"]["ra"]))
        pts[1].append(100 * abs(j["error"]))
    if not panels:
        return None
    failed = {}
    for r in rows:
        if r["status"] not in GOOD:
            failed.setdefault((_walls(r), _aspect(r)), []).append(float(r["scene"]["ra"]))
    return plots.campaign_errors(
        panels, failed, walls, aspects, solvers, f"{label}: |error| over the sweep",
        row_label="walls", col_label="aspect", ylabel=f"|{metric} error| %")


def build_campaign_report(rows: list[dict], solvers: list[str], ras: list[float],
                          metrics: tuple, varied: list[str], store_root=None) -> Report:
    """The campaign's report from its rows (:func:`campaign_rows`); ``metrics``: (label,
    field) pairs."""
    fields = [m for _, m in metrics]
    judged = _judged(rows, fields, store_root)
    scenes = {json.dumps(r["scene"], sort_keys=True) for r in rows}
    tables = [_summary_table(rows, judged, solvers, fields), _worst_table(judged, solvers, fields)]
    failed = _failed_table(rows, solvers)
    if failed is not None:
        tables.append(failed)
    figures = [f for f in (_figure(lab, m, rows, judged, solvers) for lab, m in metrics)
               if f is not None]
    converged = sum(r["status"] in GOOD for r in rows)
    title = (f"cavitybench sweep: Ra = {ra_tag(min(ras))} to {ra_tag(max(ras))}"
             + (f"; over {', '.join(varied)}" if varied else ""))
    intro = (f"A campaign of {len(rows)} runs ({converged} converged) of {', '.join(solvers)} "
             f"over {len(scenes)} scenes, summarised: errors against each scene's reference "
             "(the primary literature value where the literature covers the scene, else its "
             "in-house spectral reference, built before the runs).")
    return Report(title=title, intro=[intro], tables=tables, figures=figures)
