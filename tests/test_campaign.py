"""The campaign report (issue 34): a sweep over many scenes is summarised in one compact
table, the largest errors, the failed runs and one figure per metric, read through the
store's index; it re-renders to the same files."""

import pytest

from cavitybench.analysis.reference import reference_for
from cavitybench.cli import main
from cavitybench.harness.store import ResultStore
from cavitybench.report.model import cell_class
from cavitybench.studies import campaign
from cavitybench.studies.campaign import build_campaign_report, is_campaign
from cavitybench.studies.scenes import study_scene
from cavitybench.studies.sweep import SWEEP_METRICS, sweep_scenes

METRICS = [m for _, m in SWEEP_METRICS]


def _row(solver, ra, error, status="converged", key=None, u=None):
    """A row of the literature's scene at ``ra`` whose every metric is off by ``error``."""
    sd = study_scene(ra).key_dict()
    row = {"key": key or f"{solver}-{ra:g}", "solver": solver, "resolution": 21,
           "status": status, "reason": "" if status == "converged" else "blew up",
           "wall_s": 1.5, "scene": sd, "uncertainty": None, "uncertainty_kind": None}
    for m in METRICS:
        ref = reference_for(sd, m)
        row[m] = None if status != "converged" else ref.value * (1 + error)
    if u is not None:
        row["uncertainty"] = {m: abs(u * row[m]) for m in METRICS}
    return row


def test_summary_medians_largest_errors_and_failures():
    rows = [_row("fd", 1e3, 0.001, u=0.01), _row("fd", 1e4, 0.002, u=0.001),
            _row("fd", 1e5, 0.2), _row("fd", 1e6, 0, status="diverged"),
            _row("fem", 1e3, -0.0004), _row("fem", 1e4, -0.0004)]
    report = build_campaign_report(rows, ["fd", "fem"], [1e3, 1e6], SWEEP_METRICS, [], None)
    summary, worst, failed = report.tables
    head = summary.columns
    fd = dict(zip(head, summary.rows[0]))
    assert (fd["solver"], fd["runs"], fd["not converged"]) == ("fd", "4", "1")
    # median of 0.1 %, 0.2 %, 20 %, and the largest flagged
    assert fd["nu_hot_mean |e| %"] == "0.2 / 20 [> 10 %]"
    # the bars: 1 % covers 0.1 %, 0.1 % does not cover 0.2 %; the 20 % run has none
    assert fd["bars covering |e|"] == f"{len(METRICS)} of {2 * len(METRICS)}"
    fem = dict(zip(head, summary.rows[1]))
    assert fem["u_max |e| %"] == "0.04 / 0.04" and fem["bars covering |e|"] == "—"
    largest = {(r[0], r[1]): r for r in worst.rows}
    assert largest[("fd", "v_max")][2] == "+20" and largest[("fd", "v_max")][5] == "fd-100000"
    assert largest[("fem", "nu_max")][2] == "-0.04"
    assert [r[3] for r in failed.rows] == ["diverged"] and "(1)" in failed.title
    assert len(report.figures) == len(METRICS)
    assert cell_class(fd["nu_hot_mean |e| %"]) == "bad"  # shown as a large error


def test_failed_runs_past_the_shown_ones_are_counted(monkeypatch):
    monkeypatch.setattr(campaign, "FAILED_SHOWN", 2)
    rows = [_row("fd", 1e3, 0.0, status="diverged", key=f"k{k}") for k in range(5)]
    report = build_campaign_report(rows, ["fd"], [1e3], SWEEP_METRICS, [], None)
    failed = report.tables[-1]
    assert len(failed.rows) == 2 and "3 more runs" in failed.notes[0]
    assert report.figures == []  # nothing converged, nothing to plot


def test_a_campaign_is_a_sweep_past_its_scene_count():
    assert not is_campaign(sweep_scenes([1e3, 1e4], {}, {"pr": [0.71, 2]}))
    many = sweep_scenes([1e3 * k for k in range(1, 11)], {},
                        {"pr": [0.71, 2, 7], "horizontal_walls": ["adiabatic", "conducting"]})
    assert len(many) == 60 and not is_campaign(many)
    assert is_campaign(many + many[:1])


def test_sweep_reported_as_a_campaign_from_the_index(tmp_path, monkeypatch):
    """The sweep's report takes its rows from the index (not one row file per run), and
    re-renders from the store to the same files."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(campaign, "CAMPAIGN_SCENES", 2)
    main(["sweep", "--ra", "1e3,1e4,1e5", "--solvers", "fd", "--resolution", "11",
          "--no-estimate", "--name", "camp"])
    reports = tmp_path / "results" / "reports"
    md = (reports / "camp.md").read_text()
    assert "## Summary over the sweep" in md and "## Runs\n" not in md
    assert md.count("-fig") == len(METRICS)
    for f in reports.iterdir():
        f.unlink()

    def per_row(*args, **kwargs):
        raise AssertionError("a campaign reads its rows from the index")
    monkeypatch.setattr(ResultStore, "records", per_row)
    main(["report", "--name", "camp"])  # one study of a store that may hold hundreds
    assert (reports / "camp.md").read_text() == md
    assert sorted(p.suffix for p in reports.iterdir() if not p.name.startswith("camp-fig")) \
        == [".html", ".md"]
    with pytest.raises(SystemExit) as exc:
        main(["report", "--name", "nosuch"])
    assert exc.value.code == 2
    assert (tmp_path / "results" / "index" / "rows.parquet").exists()


def test_campaign_figure_draws_its_panels_and_failed_runs():
    from cavitybench.report import plots

    panels = {("adiabatic", 1.0): {("fd", 0.71): ([1e4, 1e3], [0.3, 0.1]),
                                   ("fem", 7.0): ([1e3, 1e4], [0.2, 0.4])}}
    fig = plots.campaign_errors(panels, {("conducting", 2.0): [1e4]}, ["adiabatic", "conducting"],
                                [0.5, 1.0, 2.0], ["fd", "fem"], "t", "walls", "aspect", "e")
    assert fig.png.startswith(b"\x89PNG") and fig.title == "t"
