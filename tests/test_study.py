"""The study layer: every study kind runs, stores its record and re-renders from the store."""

import pytest

from cavitybench.cli import main
from cavitybench.harness.store import ResultStore

def test_sweep_tradeoff_stability_reports_and_rerender(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    main(["sweep", "--ra", "1e3:1e5:log", "--solvers", "fd", "--resolution", "11"])
    # each study prints its answer on the terminal (issue 32), not only where it wrote it
    out = capsys.readouterr().out
    assert "Nu hot mean over the sweep" in out and "fd" in out.split("over the sweep")[1]
    # a study given parameters is named by them (the default one keeps the plain name)
    sweep = "sweep-ra-1e3-1e5-log-solvers-fd-resolution-11"
    md = (tmp_path / "results" / "reports" / f"{sweep}.md").read_text()
    assert "Nu hot mean against Ra" in md and f"{sweep}-fig1.png" in md
    assert (tmp_path / "results" / "reports" / f"{sweep}-fig1.png").read_bytes()[:4] == \
        b"\x89PNG"
    html = (tmp_path / "results" / "reports" / f"{sweep}.html").read_text()
    assert "data:image/png;base64," in html
    main(["tradeoff", "--ra", "1e4", "--solvers", "fd", "--resolutions", "fd=11/21/41"])
    out = capsys.readouterr().out
    assert "Ra = 1e4: cheapest solver at each accuracy" in out and "cheapest solver" in out
    # a name too long to read (50 characters) is the kind and a digest (issue 32)
    tradeoff = next((tmp_path / "results" / "reports").glob("tradeoff-*.md")).stem
    assert len(tradeoff) == len("tradeoff-") + 8
    md = (tmp_path / "results" / "reports" / f"{tradeoff}.md").read_text()
    assert "cost to reach" in md and "cheapest solver" in md
    main(["stability", "--solvers", "fd", "--ra", "0,1e3,1e5", "--resolutions", "5,9",
          "--hard-timeout", "60"])
    out = capsys.readouterr().out
    assert "fd: 4 stable, 2 under-resolved" in out and "all: 4 stable, 2 under-resolved" in out
    stability = next((tmp_path / "results" / "reports").glob("stability-*.md")).stem
    assert len(stability) == len("stability-ra-resolution-") + 8
    md = (tmp_path / "results" / "reports" / f"{stability}.md").read_text()
    # 5^2 has no coarser companion, 9^2 has 5^2: under-resolved but at Ra = 0 (exact)
    assert md.count("| stable |") == 4 and md.count("| under-resolved |") == 2
    n_rows = len(ResultStore(tmp_path / "results").keys())
    for f in (tmp_path / "results" / "reports").iterdir():
        f.unlink()
    main(["report"])  # re-renders every study from the store, running nothing
    assert len(ResultStore(tmp_path / "results").keys()) == n_rows
    for stem in (sweep, tradeoff, stability):
        assert (tmp_path / "results" / "reports" / f"{stem}.html").exists()


def test_a_new_study_is_one_small_class(tmp_path):
    """A study kind of a user's own: parameters, cases, report; registered by subclassing,
    run from Python, stored and re-rendered like the built-in ones."""
    import dataclasses

    from cavitybench.api.scene import Scene
    from cavitybench.harness.runner import Case
    from cavitybench.report.model import Report, Table
    from cavitybench.studies.base import Runner, Study, load_records, render, run_study

    @dataclasses.dataclass
    class PrandtlStudy(Study):
        """Nu of one solver against Pr at one Ra."""

        prs: list
        ra: float = 1e4
        kind = "test-prandtl"

        def cases(self):
            return [Case("fd", Scene(ra=self.ra, pr=pr), 11) for pr in self.prs]

        @classmethod
        def render(cls, record, store):
            rows = [[f"{r['pr']:g}", f"{r['nu_hot_mean']:.5f}"]
                    for r in store.records(record.keys)]
            return Report("Nu against Pr", tables=[Table("Nu", ["Pr", "Nu"], rows)])

    assert Study.from_name("test-prandtl") is PrandtlStudy
    runner = Runner(str(tmp_path / "results"))
    record, report = run_study(PrandtlStudy([0.1, 0.71, 10.0]), runner)
    nus = [float(r[1]) for r in report.tables[0].rows]
    assert len(nus) == 3 and nus[0] < nus[1] < nus[2]  # Nu grows with Pr at fixed Ra
    stored = [r for r in load_records(tmp_path / "results") if r.kind == "test-prandtl"]
    assert stored == [record]
    again = render(stored[0], runner.result_store())
    assert again.tables[0].rows == report.tables[0].rows


def test_a_study_from_python_equals_the_command_line(tmp_path, monkeypatch):
    from cavitybench.report.model import to_markdown
    from cavitybench.studies.base import Runner, run_study
    from cavitybench.studies.sweep import SweepStudy

    monkeypatch.chdir(tmp_path)
    main(["sweep", "--ra", "1e3,1e4", "--solvers", "fd", "--resolution", "11"])
    stem = "sweep-ra-1e3-1e4-solvers-fd-resolution-11"
    cli_md = (tmp_path / "results" / "reports" / f"{stem}.md").read_text()
    _, report = run_study(SweepStudy(["fd"], [1e3, 1e4], {"fd": 11}), Runner("results"))
    assert to_markdown(report, stem) == cli_md


def test_a_comparison_stored_before_studies_is_migrated(tmp_path, monkeypatch):
    """A store written by the layout before the study layer (compare_selection.json) still
    re-renders its comparison."""
    import json

    from cavitybench.studies.base import load_records

    monkeypatch.chdir(tmp_path)
    main(["compare", "--solvers", "fd", "--ra", "1e3", "--resolution", "11"])
    root = tmp_path / "results"
    record = json.loads((root / "studies" / "compare.json").read_text())
    (root / "studies" / "compare.json").unlink()
    (root / "compare_selection.json").write_text(json.dumps(
        {"solvers": ["fd"], "ras": [1e3], "keys": record["keys"], "reference": None}))
    [migrated] = load_records(root)
    assert migrated.kind == "compare" and migrated.keys == record["keys"]
    before = (tmp_path / "results" / "reports" / "compare.md").read_text()
    main(["report"])
    assert (tmp_path / "results" / "reports" / "compare.md").read_text() == before


def test_a_study_with_other_parameters_never_replaces_a_stored_one(tmp_path, monkeypatch,
                                                                   capsys):
    """Issue 32: a study's identity is its parameters. Before, `compare --ra 1e4` after
    `compare --ra 1e3` replaced compare.md and its record without a word."""
    from cavitybench.cli import main

    monkeypatch.chdir(tmp_path)
    base = ["compare", "--solvers", "fd", "--resolution", "11", "--no-estimate"]
    main(base + ["--ra", "1e3"])
    main(base + ["--ra", "1e4"])
    err = capsys.readouterr().err
    assert "holds a compare study with other parameters as compare; this one is compare-" in err
    reports = tmp_path / "results" / "reports"
    assert len(list(reports.glob("compare*.md"))) == 2
    assert len(list((tmp_path / "results" / "studies").glob("compare*.json"))) == 2
    main(base + ["--ra", "1e3"])  # the same parameters: the same study, rerun in place
    assert len(list(reports.glob("compare*.md"))) == 2
    with pytest.raises(SystemExit) as exit_:
        main(base + ["--ra", "1e4", "--name", "compare"])
    assert exit_.value.code == 2 and "--force replaces it" in capsys.readouterr().err
    main(base + ["--ra", "1e4", "--name", "compare", "--force"])
    assert len(list(reports.glob("compare*.md"))) == 2


def test_timings_taken_several_runs_at_once_are_marked():
    """compare's and tradeoff's reports say when a timing shared the machine with other runs."""
    from cavitybench.studies.base import parallel_note

    assert parallel_note([{"parallel_jobs": 1}, {}]) is None
    note = parallel_note([{"parallel_jobs": 1}, {"parallel_jobs": 2}, {"parallel_jobs": 4}])
    assert "2 or 4 runs at once" in note and "not comparable to serial ones" in note


def test_a_report_says_which_solver_versions_made_it_and_when_they_are_stale(tmp_path,
                                                                           monkeypatch):
    """The footer counts the runs of each solver version; a run made by a version other
    than the installed one opens the report with a stale notice (the solver's version
    changes with its results), and re-rendering after the bump says so without a run."""
    monkeypatch.chdir(tmp_path)
    from cavitybench.plugins import registry
    from cavitybench.studies.base import Runner, load_records, render, run_study
    from cavitybench.studies.sweep import SweepStudy

    runner = Runner("results", estimate=False)
    _, report = run_study(SweepStudy(["fd"], [1e3, 1e4], {"fd": 11}), runner)
    fd = registry.get_solver_class("fd")
    assert report.footer[-1].startswith("Made from the 2 stored runs it shows, run 20")
    assert f"fd version {fd.version} (2)." in report.footer[-1]
    assert not any("Stale" in p for p in report.intro)

    monkeypatch.setattr(fd, "version", fd.version + "-next")
    (record,) = load_records("results")
    again = render(record, ResultStore("results"))
    assert again.intro[0].startswith("**Stale**: 2 runs of fd version ")
    assert f"installed {fd.version}" in again.intro[0]
    assert again.footer == report.footer  # the rows did not change, only the code


def test_provenance_skips_a_solver_that_is_not_installed():
    from cavitybench.studies.base import provenance

    rows = [{"solver": "no-such-solver", "solver_version": "1",
             "timestamp": "2026-12-24T10:00:00+00:00", "cavitybench_version": "0.1.0"}]
    notice, line = provenance(rows)
    assert notice is None
    assert line == ("Made from the 1 stored run it shows, run 2026-12-24, by cavitybench 0.1.0: "
                    "no-such-solver version 1 (1).")
