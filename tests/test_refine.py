"""The refinement report's values table: every cell says how uncertain it is and how far off."""

from cavitybench.studies.refine import build_refine_report


def _row(n, nu, u=None, status="converged"):
    return {"solver": "lagrangian-isph", "resolution": n, "h_eff": 1.0 / n, "status": status,
            "reason": "", "steps": 10, "wall_s": 1.0, "peak_memory_mb": 100.0, "key": f"k{n}",
            "options": {}, "nu_hot_mean": nu if status == "converged" else None,
            "uncertainty": {} if u is None else {"nu_hot_mean": u},
            "uncertainty_kind": {} if u is None else {"nu_hot_mean": "time average"}}


def test_values_carry_their_uncertainty_and_flags():
    """Against Hortmann's Nu = 4.5216 at Ra = 1e5: 4.40 ± 0.01 is -2.7 %, flagged > 1 % and
    not covered by its uncertainty; 4.52 ± 0.01 is within it and unflagged; a value without
    an uncertainty has no ± and no coverage mark; a failed run shows its status."""
    rows = [_row(20, 0.0, status="diverged"), _row(40, 4.40, 0.01), _row(80, 4.52, 0.01),
            _row(160, 4.5216)]
    report = build_refine_report(rows, "lagrangian-isph", 1e5)
    table = report.tables[0]
    nu = next(r for r in table.rows if r[0] == "Nu hot mean")
    assert nu[2] == "diverged"
    assert nu[3] == "4.40000 ± 0.01 (-2.689 [> 1 %] [u < |e|] %)"
    assert nu[4] == "4.52000 ± 0.01 (-0.035 %)"
    assert nu[5] == "4.52160 (+0.000 %)"
    assert any("value ± u" in note for note in table.notes)


def test_profiles_converge_at_the_solvers_order_against_the_in_house_reference(
        tmp_path, monkeypatch):
    """With the scene's in-house reference stored, the report gives every profile's relative
    L2 and max errors per grid and the order observed between grids: fd (second order) at
    Ra = 1e3 on 21, 41, 81 nodes shows p = 2 within 0.15 on the two finer grids for every
    profile and norm, the local hot-wall Nu included (a wall flux that zig-zags, or an error
    that does not shrink in a corner, would not); without a reference there is no such
    table."""
    import re

    from cavitybench.cli import main

    monkeypatch.chdir(tmp_path)
    main(["refine", "--solver", "fd", "--ra", "1e3", "--resolutions", "21,41,81"])
    md = (tmp_path / "results" / "reports" / "refine-fd-ra1e3.md").read_text()
    assert "Profile errors" not in md
    main(["reference", "--ra", "1e3", "--cross-check", "none"])
    main(["report"])
    md = (tmp_path / "results" / "reports" / "refine-fd-ra1e3.md").read_text()
    table = md[md.index("## Profile errors"):]
    table = table[:table.index("Reference: in-house spectral")]
    rows = [line for line in table.splitlines() if " | L2 | " in line or " | max | " in line]
    assert len(rows) == 8, table
    for line in rows:
        orders = [float(p) for p in re.findall(r"\(p (-?[\d.]+)\)", line)]
        assert len(orders) == 2 and abs(orders[-1] - 2) < 0.15, line


def test_the_figure_is_titled_by_the_scene():
    """The convergence figure's title names the solver and the scene, not the last quantity
    of the table (a loop variable once shadowed the scene's label)."""
    rows = [_row(20, 4.60), _row(40, 4.55), _row(80, 4.53)]
    report = build_refine_report(rows, "lagrangian-isph", 1e5)
    assert [f.title for f in report.figures] == [
        "lagrangian-isph, Ra = 1e5: error against the reference"]


def test_an_extremum_carries_its_place():
    """Nu_max's cell ends with where it is (a value can converge while its place does not),
    and so does the reference's (Le Quere 1991 at Ra = 1e6: 17.54 at y = 0.039)."""
    rows = [_row(40, 8.4), _row(80, 8.6)]
    rows[0].update(nu_max=18.97, nu_max_y=0.0)
    rows[1].update(nu_max=18.2763, nu_max_y=0.0297)
    table = build_refine_report(rows, "lagrangian-isph", 1e6).tables[0]
    line = next(r for r in table.rows if r[0] == "Nu_max (y)")
    assert line[1].startswith("17.54, at y = 0.039 (")
    assert line[2].endswith(", at y = 0") and line[3].endswith(", at y = 0.0297")


def test_two_grids_say_why_there_is_no_three_grid_analysis():
    rows = [_row(20, 0.0, status="diverged"), _row(40, 8.4), _row(80, 8.6)]
    three = build_refine_report(rows, "lagrangian-isph", 1e6).tables[1]
    assert three.rows == [] and three.notes[0].startswith("Only 2 converged grids")


def test_the_reference_run_is_named_not_judged_against_itself(tmp_path, monkeypatch):
    """A refinement of the solver the in-house reference comes from holds the reference run
    itself: its column says so instead of round-off errors against itself (1e-14 %), both for
    a reference that names its run and for one stored before references did."""
    import json

    from cavitybench.cli import main

    monkeypatch.chdir(tmp_path)
    main(["reference", "--ra", "1e3", "--cross-check", "none"])
    ref_file = next((tmp_path / "results" / "references").glob("*.json"))
    meta = json.loads(ref_file.read_text())["meta"]
    finest = meta["resolutions"][-1]
    ladder = [finest - 16, finest - 8, finest]
    main(["refine", "--solver", "spectral", "--ra", "1e3", "--resolutions",
          ",".join(map(str, ladder))])

    md = (tmp_path / "results" / "reports" / "refine-spectral-ra1e3.md").read_text()
    # Nu cold is judged against the in-house reference (the literature gives Nu hot only)
    nu_cold = next(line for line in md.splitlines() if line.startswith("| Nu cold mean"))
    assert nu_cold.split(" | ")[-1].endswith("(the reference) |")
    assert "%" in nu_cold.split(" | ")[-2] and "the reference" not in nu_cold.split(" | ")[-2]

    def profile_rows():
        md = (tmp_path / "results" / "reports" / "refine-spectral-ra1e3.md").read_text()
        table = md[md.index("## Profile errors"):]
        return [line.split(" | ")[2:] for line in table.splitlines()
                if " | L2 | " in line or " | max | " in line]

    for rows in (profile_rows(), None):
        if rows is None:  # the same with the run's key taken out of the stored reference
            data = json.loads(ref_file.read_text())
            del data["meta"]["run_key"]
            ref_file.write_text(json.dumps(data))
            main(["report"])
            rows = profile_rows()
        assert len(rows) == 8
        for cells in rows:
            assert cells[-1].strip(" |") == "the reference"
            # the coarser runs are judged: errors above round-off
            assert all(float(c.split()[0]) > 1e-12 for c in cells[:-1]), cells
