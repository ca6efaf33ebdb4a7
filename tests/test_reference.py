"""The in-house reference (profiles and scalars) and its study."""

import json

import numpy as np
import pytest

from cavitybench.analysis.reference import (load_reference, profile_errors, reference_for,
                                            reference_value)
from cavitybench.api.scene import load_scene
from cavitybench.cli import main
from cavitybench.harness.store import ResultStore


def test_fem_richardson_reference_and_profile_errors(tmp_path, monkeypatch):
    """An algebraic solver's ladder extrapolated into reference profiles; profile errors
    shrink with refinement and appear in the compare report."""
    monkeypatch.chdir(tmp_path)
    main(["reference", "--ra", "1e4", "--solver", "fem", "--resolutions", "6,8,12",
          "--cross-check", "none"])
    md = (tmp_path / "results" / "reports" / "reference-ra1e4.md").read_text()
    assert "Richardson-extrapolated from fem at 6/8/12" in md
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "21"])
    main(["compare", "--solvers", "fd", "--ra", "1e4", "--resolution", "41"])
    md = (tmp_path / "results" / "reports" / "compare.md").read_text()
    assert "Profile errors against the in-house reference" in md

    store = ResultStore(tmp_path / "results")
    df = store.load()
    scene = json.loads(df["scene"].iloc[0])
    ref = load_reference(store.root, scene)
    errs = {int(r.resolution): profile_errors(store.arrays(r.key), ref)
            for r in df[df.solver == "fd"].itertuples()}
    for label in ("u(y) at x = 0.5", "T(x) at y = 0.5", "Nu(y) hot wall"):
        assert errs[41][label][0] < 0.5 * errs[21][label][0]  # L2 error falls with refinement


def test_spectral_reference_is_a_converged_ladder_with_a_fem_cross_check(tmp_path,
                                                                         monkeypatch):
    """The default reference: spectral from its degree for the scene, 16 more at a time until
    the two finest agree; every scalar with its change as uncertainty; FEM Richardson beside
    it, within its own uncertainty of the spectral value for Nu."""
    monkeypatch.chdir(tmp_path)
    main(["reference", "--ra", "1e4", "--tolerance", "1e-6"])
    store = ResultStore(tmp_path / "results")
    scene = load_scene("dvd-1e4").key_dict()
    ref = load_reference(store.root, scene)
    assert ref["meta"]["kind"] == "converged" and ref["meta"]["converged"]
    assert ref["meta"]["resolutions"] == [32, 48] and ref["meta"]["change"] <= 1e-6
    cross = load_reference(store.root, scene, "crosscheck")
    nu, u = ref["scalars"]["nu_hot_mean"], ref["uncertainty"]["nu_hot_mean"]
    assert u < 1e-7 * nu
    assert abs(cross["scalars"]["nu_hot_mean"] - nu) <= 2 * cross["uncertainty"]["nu_hot_mean"]
    md = (tmp_path / "results" / "reports" / "reference-ra1e4.md").read_text()
    assert "cross-check (fem, Richardson)" in md and "agree to the stated tolerance" in md


def test_a_scene_outside_the_literature_is_judged_against_its_spectral_reference(
        tmp_path, monkeypatch):
    """compare at Pr = 2 builds the scene's reference first and reports every solver's error
    against it; a literature scene keeps the literature as its primary reference."""
    monkeypatch.chdir(tmp_path)
    main(["compare", "--solvers", "fd,fem", "--ra", "3e4", "--pr", "2"])
    md = (tmp_path / "results" / "reports" / "compare-pr2.md").read_text()
    assert "Pr = 2" in md and "outside the literature" in md
    assert "in-house spectral" in md
    store = ResultStore(tmp_path / "results")
    scene = load_scene("dvd-1e4").with_(ra=3e4, pr=2.0).key_dict()
    ref = reference_for(scene, "nu_hot_mean", store.root)
    assert ref.source.startswith("in-house spectral") and ref.uncertainty < 1e-6
    rows = {r["solver"]: r for r in store.records() if r["pr"] == 2.0}
    fd_err = rows["fd"]["nu_hot_mean"] / ref.value - 1
    assert 1e-4 < abs(fd_err) < 1e-2  # second order at 81 nodes: a real, small error
    from cavitybench.harness.runner import row_to_json

    verdict = row_to_json(rows["fd"], store.root)["verdict"]["nu_hot_mean"]
    assert verdict["reference"].startswith("in-house spectral")
    assert verdict["error"] == pytest.approx(fd_err)
    assert row_to_json(rows["fd"])["verdict"] == {}  # no store, no in-house reference
    literature = load_scene("dvd-1e4").key_dict()
    assert reference_for(literature, "nu_hot_mean", store.root).source == \
        "Hortmann1990_FV_extrapolated"
    assert reference_value(store.root, literature, "nu_hot_mean") is None


def test_reference_study_refuses_a_short_ladder_before_running(tmp_path, monkeypatch):
    from cavitybench.base.errors import InputError
    from cavitybench.studies.reference import ReferenceStudy

    with pytest.raises(InputError, match="at least 2"):
        ReferenceStudy(1e4, "spectral", [32])
    with pytest.raises(InputError, match="at least 3"):
        ReferenceStudy(1e4, "fem", [8, 16])
    with pytest.raises(InputError, match="pr"):
        ReferenceStudy(1e4, pr=-1.0)


def test_a_tie_for_the_largest_profile_error_goes_to_the_smallest_coordinate():
    """A centro-symmetric error, as large at x as at 1 - x but for round-off, is placed at the
    smaller x whichever of the two round-off makes larger (and a clear maximum where it is)."""
    from cavitybench.analysis.reference import PROFILES

    _, name, coord = next(p for p in PROFILES if p[0] == "T(x) at y = 0.5")
    s = np.linspace(0.0, 1.0, 201)
    g = 1.0 - s
    bump = np.exp(-((s - 0.1) / 0.02) ** 2) + np.exp(-((s - 0.9) / 0.02) ** 2)
    ref = {"arrays": {name: g, coord: s}}
    for larger_at in (0.1, 0.9):
        f = g + 1e-3 * bump
        f[np.argmin(np.abs(s - larger_at))] += 1e-18 if larger_at < 0.5 else 1e-15
        err = profile_errors({name: f, coord: s}, ref, "spline")["T(x) at y = 0.5"]
        assert err[2] == pytest.approx(0.1)
    f = g + 1e-3 * bump * np.where(s > 0.5, 1.01, 1.0)  # the right one is 1 % larger
    err = profile_errors({name: f, coord: s}, ref, "spline")["T(x) at y = 0.5"]
    assert err[2] == pytest.approx(0.9)


def test_polynomial_resampling_is_the_same_every_time():
    """The polynomial resampling (spectral profiles) draws a permutation of the nodes; it is
    seeded, so a report re-rendered gives the same digits whatever was drawn before."""
    from cavitybench.analysis.reference import PROFILES, resample

    _, name, coord = PROFILES[2]
    x = 0.5 - 0.5 * np.cos(np.pi * np.arange(65) / 64)  # Gauss-Lobatto points on [0, 1]
    arrays = {coord: x, name: np.sin(7 * x) * np.exp(-x)}
    s = np.linspace(0.0, 1.0, 201)
    first = resample(arrays, name, coord, s, "polynomial")
    for seed in range(5):
        np.random.seed(seed)
        np.random.default_rng(seed).random(3)
        assert np.array_equal(resample(arrays, name, coord, s, "polynomial"), first)


def test_a_study_stored_as_inhouse_reads_as_reference_and_keeps_its_stem(tmp_path):
    """Stores written before the study took the name 'reference' (kind 'inhouse') still
    load, render and re-render under their stored file names."""
    from cavitybench.studies.base import Study, StudyRecord, load_records

    StudyRecord("inhouse", "inhouse-ra1e3", {"ra": 1e3}, []).save(tmp_path)
    (record,) = load_records(tmp_path)
    assert record.kind == "reference" and record.stem == "inhouse-ra1e3"
    assert Study.from_name(record.kind).__name__ == "ReferenceStudy"
