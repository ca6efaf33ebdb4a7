"""Export of stored fields to VTK."""

import json

import numpy as np

from cavitybench.api.arrays import picture
from cavitybench.cli import main
from cavitybench.harness.store import ResultStore


def test_export_vtk_round_trip(tmp_path, monkeypatch):
    import meshio

    from cavitybench.api.scene import scene_for_ra
    from cavitybench.harness.runner import Case, run_case

    store = ResultStore(tmp_path / "results")
    row, _, _ = run_case(Case("fd", scene_for_ra(1e3), 11), store)
    monkeypatch.chdir(tmp_path)
    main(["export", row["key"], "--out", "f.vtu"])
    mesh = meshio.read(tmp_path / "f.vtu")
    # the solver's own 11 x 11 nodes, velocity included, exactly as stored
    arrays = store.arrays(row["key"])
    assert mesh.points.shape[0] == 11 * 11
    assert {"u", "v", "T", "psi", "velocity"} <= set(mesh.point_data)
    for name in ("u", "v", "T", "psi"):
        assert np.array_equal(mesh.point_data[name].reshape(11, 11), arrays[f"field_{name}"])
    assert np.array_equal(mesh.point_data["velocity"][:, 0], mesh.point_data["u"])
    assert np.allclose(mesh.points[:, 0].reshape(11, 11)[:, 0], arrays["x"])


def test_export_of_a_run_stored_without_its_fields_writes_the_picture_grid(tmp_path,
                                                                         monkeypatch, capsys):
    """Stores from before every run kept its fields: the picture grid, and the output says
    so."""
    import meshio

    from cavitybench.api.scene import scene_for_ra
    from cavitybench.harness.runner import Case, run_case

    store = ResultStore(tmp_path / "results")
    row, _, _ = run_case(Case("fd", scene_for_ra(1e3), 11), store)
    path = next((tmp_path / "results").rglob(f"{row['key']}*.npz"))
    kept = {k: v for k, v in np.load(path).items() if k not in ("x", "y")
            and not k.startswith("field_")}
    np.savez_compressed(path, **kept)
    # such a store predates the checksums too
    row_file = path.with_suffix(".json")
    flat = json.loads(row_file.read_text())
    for k in ("arrays_sha256", "row_sha256"):
        flat.pop(k)
    row_file.write_text(json.dumps(dict(flat, schema_version=2)))
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    main(["export", row["key"], "--out", "f.vtk"])
    assert "picture grid" in capsys.readouterr().out
    mesh = meshio.read(tmp_path / "f.vtk")
    assert mesh.points.shape[0] == 41 * 41
    assert np.allclose(mesh.point_data["T"].reshape(41, 41), kept[picture("T")])
