"""The in-house reference (profiles) and its study."""

import json

from cavitybench.cli import main
from cavitybench.store import ResultStore


def test_inhouse_reference_and_profile_errors(tmp_path, monkeypatch):
    """The FEM ladder extrapolated into reference profiles; profile errors shrink with
    refinement and appear in the compare report."""
    monkeypatch.chdir(tmp_path)
    main(["reference", "--ra", "1e4", "--resolutions", "6,8,12"])
    md = (tmp_path / "results" / "reports" / "inhouse-ra1e4.md").read_text()
    assert "Richardson-extrapolated from fem at 6/8/12" in md
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "21"])
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "41"])
    md = (tmp_path / "results" / "reports" / "compare.md").read_text()
    assert "Profile errors against the in-house reference" in md
    from cavitybench.profiles import load_reference, profile_errors

    store = ResultStore(tmp_path / "results")
    df = store.load()
    scene = json.loads(df["scene"].iloc[0])
    ref = load_reference(store.root, scene)
    errs = {int(r.resolution): profile_errors(store.arrays(r.key), ref)
            for r in df[df.solver == "fd"].itertuples()}
    for label in ("u(y) at x = 0.5", "T(x) at y = 0.5", "Nu(y) hot wall"):
        assert errs[41][label][0] < 0.5 * errs[21][label][0]  # L2 error falls with refinement
