"""Reports: rendering, escaping, and a sweep that survives failing runs."""

import re
from pathlib import Path

import numpy as np
import pytest

from cavitybench.api.solver import Capabilities, Solution, Solver, Status
from cavitybench.cli import main
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry
from cavitybench.report.model import Report, Table, to_html, to_markdown


def test_html_escapes_user_strings():
    rep = Report("<script>alert(1)</script>", intro=["a & b"],
                 tables=[Table("t", ["<b>x</b>"], [["<i>scene</i>"]])])
    html = to_html(rep)
    assert "<script>" not in html and "&lt;script&gt;" in html
    assert "<i>scene</i>" not in html and "&amp;" in html
    assert "| &lt;" not in to_markdown(rep)  # Markdown keeps text as text


class _Exploding(Solver):
    name = "exploding-test"
    description = "raises at Ra >= 1e4, diverges below"
    capabilities = Capabilities(modes=("steady",))
    resolution_meaning = "n"
    default_resolution = 5
    min_resolution = 3
    refinement_ladder = (3, 5, 9)

    def solve(self, scene, resolution, options, progress):
        if scene.ra >= 1e4:
            raise ZeroDivisionError("boom")
        return Solution.failed(self.name, resolution, Status.DIVERGED, "NaN at step 12, t = 0.3",
                               unknowns=25, steps=12)


@pytest.fixture
def exploding():
    registry.register_solver(_Exploding)
    yield
    registry.unregister_solver("exploding-test")


def test_compare_survives_failures_and_marks_cells(tmp_path, exploding, monkeypatch):
    monkeypatch.chdir(tmp_path)
    main(["compare", "--solvers", "exploding-test,fd", "--ra", "1e3,1e4",
          "--resolution", "exploding-test=5,fd=11"])
    md = (tmp_path / "results" / "reports" / "compare.md").read_text()
    assert "diverged" in md and "error" in md
    assert "ZeroDivisionError: boom" in md
    df = ResultStore(tmp_path / "results").load()
    by = {(r.solver, r.ra): r for r in df.itertuples()}
    assert by[("exploding-test", 1e3)].status == "diverged"
    assert by[("exploding-test", 1e4)].status == "error"
    assert by[("fd", 1e4)].status == "converged"
    assert np.isnan(by[("exploding-test", 1e3)].nu_hot_mean)


def test_unsupported_scene_is_skipped_with_reason(tmp_path, exploding):
    from cavitybench.api.scene import Scene
    from cavitybench.harness.runner import Case, run_case

    row, _, _ = run_case(Case("exploding-test", Scene(mode="transient"), 5))
    assert row["status"] == "skipped" and "transient" in row["reason"]


def test_markdown_escapes_user_strings_and_marks_large_errors():
    """A scene name with Markdown in it stays text; a verdict above 10 % and a failed run
    stand out (bold in Markdown, a class in HTML); a plain cell does not."""
    rep = Report("scene *bold* _x_", tables=[Table("t [link](x)", ["a|b"], [
        ["<img src=x>"], ["+20.123 [> 10 %]"], ["+1.5 [> 1 %]"], ["diverged"], ["+0.1"],
        ["timeout: hard time limit 60 s"], ["diverged runs are rows"]])])
    md = to_markdown(rep)
    assert "# scene \\*bold\\* \\_x\\_" in md and "## t \\[link\\](x)" in md
    assert "| a\\|b |" in md and "| \\<img src=x\\> |" in md
    assert "| **+20.123 \\[\\> 10 %\\]** |" in md and "| **diverged** |" in md
    assert "| +0.1 |" in md
    html = to_html(rep)
    assert '<td class="bad">+20.123 [&gt; 10 %]</td>' in html
    assert '<td class="warn">+1.5 [&gt; 1 %]</td>' in html
    assert '<td class="bad">diverged</td>' in html and "<td>+0.1</td>" in html
    assert '<td class="bad">timeout: hard time limit 60 s</td>' in html
    assert "<td>diverged runs are rows</td>" in html
    assert "Marked cells" in html and "Marked cells" not in to_html(Report("plain"))


def test_compare_draws_profiles_against_the_reference_and_speed_against_accuracy(tmp_path,
                                                                               monkeypatch):
    """With a spectral run in the comparison, the profile figure shows every other solver's
    profiles minus the spectral ones, with the literature's extrema at their measured offset
    (a few percent of u_max at 11^2, not the whole value); one speed-against-accuracy figure."""
    from cavitybench.report import plots
    from cavitybench.report.model import Figure

    drawn = {}

    def spy(entries, reference, ref_method, ref_label, literature, title):
        drawn[title] = (entries, reference, ref_method, ref_label, literature)
        return Figure(title, b"")
    monkeypatch.setattr(plots, "profile_differences", spy)
    monkeypatch.chdir(tmp_path)
    main(["compare", "--solvers", "fd,spectral", "--ra", "1e3", "--resolution",
          "fd=11,spectral=24"])
    md = (tmp_path / "results" / "reports" / "compare.md").read_text()
    assert "Ra = 1e3: profiles minus the reference" in md and "Speed against accuracy" in md
    entries, reference, ref_method, ref_label, literature = \
        drawn["Ra = 1e3: profiles minus the reference"]
    assert ref_label == "spectral 24 of this comparison" and [e[0] for e in entries] == ["fd (11)"]
    from cavitybench.analysis.reference import resample
    source, y, u_max = next(p for p in literature["u(y) at x = 0.5"]
                            if p[0] == "de Vahl Davis 1983")
    at = resample(reference, "profile_x0.5_u", "profile_x0.5_u_s", np.array([y]),
                  ref_method)[0]
    assert abs(u_max - at) < 0.01 * u_max  # the spectral profile passes through the extremum
    # with the scene's in-house reference stored, it is the reference (on uniform points:
    # interpolated by a spline; a polynomial through them put this point off by u_max itself)
    main(["reference", "--ra", "1e3", "--resolutions", "24,32", "--cross-check", "none"])
    main(["compare", "--solvers", "fd,spectral", "--ra", "1e3", "--resolution",
          "fd=11,spectral=24"])
    entries, reference, ref_method, ref_label, literature = \
        drawn["Ra = 1e3: profiles minus the reference"]
    assert ref_label == "in-house spectral 32" and len(entries) == 2
    at = resample(reference, "profile_x0.5_u", "profile_x0.5_u_s", np.array([y]),
                  ref_method)[0]
    assert abs(u_max - at) < 0.01 * u_max


#: The provenance line a rendered report closes with (:func:`cavitybench.studies.base.provenance`).
_MADE = re.compile(r"^Made from the \d+ stored runs? it shows(?:, run [\d-]+(?: to [\d-]+)?,)? "
                   r"by cavitybench [^:]+: (.+)\.$", re.M)


def committed_versions() -> dict[str, list[tuple[str, str]]]:
    """{report file: [(solver, version), ...]} of the committed reports that carry the line."""
    found = {}
    for md in sorted((Path(__file__).parents[1] / "reports").glob("*.md")):
        m = _MADE.search(md.read_text(encoding="utf-8"))
        if m:
            found[md.name] = re.findall(r"([\w-]+) version (\S+) \(\d+\)", m.group(1))
    return found


def test_committed_reports_are_of_the_installed_solver_versions():
    """A solver's version changes with its results: a committed report made by another
    version of one of its solvers is regenerated, or opens with the stale notice that
    rendering it now would give."""
    found = committed_versions()
    assert len(found) >= 10  # the regenerated reports carry the line
    stale = []
    for name, pairs in found.items():
        assert pairs, name
        text = (Path(__file__).parents[1] / "reports" / name).read_text(encoding="utf-8")
        for solver, version in pairs:
            entry = registry.entry(solver)
            if entry.cls is not None and str(entry.cls.version) != version \
                    and "**Stale**" not in text:
                stale.append(f"{name}: {solver} version {version}, installed {entry.cls.version}")
    assert not stale, stale
