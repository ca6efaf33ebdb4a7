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


def test_the_key_of_a_run_not_stored_is_refused_with_how_to_store_it(tmp_path):
    """`run --json` prints a key also when it stores nothing: `export` of it says that `run`
    stores its run with --store, whether or not the default store exists (exit code 2, one
    line)."""
    import subprocess
    import sys

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "cavitybench.cli", *args], cwd=tmp_path,
                              capture_output=True, text=True)

    out = cli("run", "dvd-1e3", "--solver", "fd", "--resolution", "9", "--json")
    key = json.loads(out.stdout)["key"]
    for store in (None, "results"):  # no store at all, then one without the run
        if store:
            cli("run", "dvd-1e4", "--solver", "fd", "--resolution", "9", "--store", store)
        refused = cli("export", key)
        assert refused.returncode == 2, refused.stderr
        assert "--store" in refused.stderr and "cavitybench run" in refused.stderr
        assert "Traceback" not in refused.stderr and len(refused.stderr.splitlines()) == 1
