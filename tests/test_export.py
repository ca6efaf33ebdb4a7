"""Export of stored fields to VTK."""

import numpy as np

from cavitybench.arrays import picture
from cavitybench.cli import main
from cavitybench.store import ResultStore


def test_export_vtk_round_trip(tmp_path, monkeypatch):
    import meshio

    from cavitybench.runner import Case, run_case
    from cavitybench.scene import scene_for_ra

    store = ResultStore(tmp_path / "results")
    row, _, _ = run_case(Case("fd", scene_for_ra(1e3), 11), store)
    monkeypatch.chdir(tmp_path)
    main(["export", row["key"], "--out", "f.vtu"])
    mesh = meshio.read(tmp_path / "f.vtu")
    assert mesh.points.shape[0] == 41 * 41 and {"psi", "T"} <= set(mesh.point_data)
    assert np.allclose(mesh.point_data["T"].reshape(41, 41),
                       store.arrays(row["key"])[picture("T")])
