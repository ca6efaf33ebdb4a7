"""Linear stability of the spectral steady states: the spectrum at Ra = 0 (known exactly),
shift-invert Arnoldi against a dense QZ solve of the same pencil, both symmetry classes, and
the onset search on the conducting-wall cavity (Winters 1987)."""

import json
import math

import numpy as np
import pytest

from cavitybench.api.scene import Scene
from cavitybench.api.solver import Progress
from cavitybench.cli import main
from cavitybench_solvers.spectral import SpectralSolver
from cavitybench_solvers.spectral.discretisation import StreamfunctionTemperature
from cavitybench_solvers.spectral.stability import dense_spectrum, leading_eigenvalues
from cavitybench_solvers.spectral.steady import steady_state

#: The slowest Stokes mode of the clamped unit square, lambda = -52.3447 Pr (alpha / L^2);
#: issue 13 gives the value.
STOKES = 52.3447


def _heat_modes(walls):
    """-pi^2 (m^2 + n^2): sin(m pi x) cos(n pi y), n >= 0 (adiabatic), or sin sin (n >= 1)."""
    n0 = 0 if walls == "adiabatic" else 1
    return sorted(-math.pi**2 * (m * m + n * n) for m in range(1, 6) for n in range(n0, 6))


@pytest.mark.parametrize("walls", ["adiabatic", "conducting"])
def test_conduction_spectrum_is_the_heat_modes_and_the_stokes_modes(walls):
    model = StreamfunctionTemperature(20, 20, 0.71, 1.0, walls)
    z = model.conduction_state()
    found = np.sort(np.concatenate([dense_spectrum(model, z, 0.0, p) for p in (1, -1)]).real)
    found = found[::-1]
    heat = _heat_modes(walls)[::-1][:4]
    for lam in heat:  # each heat mode is an eigenvalue, to round-off
        assert np.min(np.abs(found - lam)) < 1e-8 * abs(lam), lam
    # the rest of the rightmost eigenvalues are Stokes modes, the slowest at -52.3447 Pr
    stokes = [lam for lam in found[:8] if np.min(np.abs(np.array(_heat_modes(walls)) - lam))
              > 1e-6 * abs(lam)]
    assert abs(stokes[0] / (-STOKES * 0.71) - 1) < 2e-6, stokes[0]
    # the shift-invert search finds the same rightmost eigenvalue
    ev = leading_eigenvalues(model, z, 0.0)
    assert abs(ev["leading"][0] - found[0]) < 1e-9 * abs(found[0])


def test_shift_invert_agrees_with_dense_qz_on_both_symmetry_classes():
    scene = Scene(ra=1e5)
    model, z, _ = steady_state(SpectralSolver, scene, 16, SpectralSolver.resolve_options({}),
                               Progress())
    ev = leading_eigenvalues(model, z, 1e5)
    for name, parity in (("symmetric", 1), ("antisymmetric", -1)):
        qz = dense_spectrum(model, z, 1e5, parity)
        qz = qz[qz.imag >= -1e-9]
        for re, im in ev[name][:3]:
            assert np.min(np.abs(qz - complex(re, im))) < 1e-7 * abs(complex(re, im)), \
                (name, re, im)
        assert abs(ev[name][0][0] - qz[0].real) < 1e-7 * abs(qz[0])  # none missed on the right


def test_the_full_system_has_the_union_of_both_classes():
    """The reduction is exact for the eigenproblem too: the full Jacobian's spectrum is the
    union of the two classes'."""
    half = StreamfunctionTemperature(10, 10, 0.71, 1.0, "adiabatic")
    full = StreamfunctionTemperature(10, 10, 0.71, 1.0, "adiabatic", reduced=False)
    model, z, _ = steady_state(SpectralSolver, Scene(ra=3e4), 10,
                               SpectralSolver.resolve_options({}), Progress())
    zf = np.concatenate([half.sym.expand(z[:half.sym.n_even], 1),
                         half.sym.expand(z[half.sym.n_even:], -1)])
    both = np.concatenate([dense_spectrum(half, z, 3e4, p) for p in (1, -1)])
    whole = dense_spectrum(full, zf, 3e4)
    assert both.size == whole.size
    for lam in both[np.argsort(-both.real)][:20]:
        assert np.min(np.abs(whole - lam)) < 1e-7 * abs(lam), lam
    for lam in whole[np.argsort(-whole.real)][:20]:
        assert np.min(np.abs(both - lam)) < 1e-7 * abs(lam), lam


@pytest.mark.slow  # 110 s; the fast tier's onset search is test_onset.py's, at degree 20
def test_onset_with_conducting_walls_is_winters(tmp_path, monkeypatch, capsys):
    """Winters (1987): Ra_c = 2.1e6 (two digits, CHECKED). At degrees 24 and 32 the search is
    within 1 % of it and the two degrees agree to 0.5 %; --json prints the fields."""
    monkeypatch.chdir(tmp_path)
    capsys.readouterr()
    main(["onset", "--walls", "conducting", "--resolutions", "24,32", "--ra-start", "1e6",
          "--rtol", "1e-3", "--json"])
    text = capsys.readouterr().out
    out = json.loads(text[text.index("{"):])
    assert abs(out["ra_c"] / 2.1e6 - 1) < 0.01, out
    assert out["ra_c_uncertainty"] < 0.005 * out["ra_c"], out
    assert 1000 < out["omega_c"] < 3000 and out["omega_c_uncertainty"] is not None
    assert (tmp_path / "results" / "reports" / "onset-spectral-conducting.md").exists()


def test_a_tracked_search_finds_the_spread_search_pair_with_one_factorisation():
    """eigen_search=tracked: one shift at the frequency followed, in one class; it returns the
    pair the spread over both classes found (the onset search's economy must not move Ra_c),
    and the tracked shift alone is what it factorises."""
    from cavitybench.numerics.eigen import default_shifts

    scene = Scene(ra=1e6)
    model, z, _ = steady_state(SpectralSolver, scene, 32, SpectralSolver.resolve_options({}),
                               Progress())
    spread = leading_eigenvalues(model, z, 1e6)
    pair, cls = spread["leading_pair"], spread["leading_pair_class"]
    shifts = default_shifts(1e6, 0.71, 4, round(pair[1], 1), tracked_only=True)
    assert shifts == [1j * round(pair[1], 1)]
    tracked = leading_eigenvalues(model, z, 1e6, shifts, classes=cls)
    assert list(tracked) == [cls, "leading", "leading_class", "leading_pair",
                             "leading_pair_class"]
    assert abs(complex(*tracked["leading_pair"]) - complex(*pair)) < 1e-9 * abs(complex(*pair))
    assert default_shifts(1e6, 0.71, 4, 0.0, tracked_only=True)[0] == 0j  # nothing to track


@pytest.mark.slow  # 34 s; the fast tier checks the tracked search on one case just above
def test_a_tracked_onset_search_finds_the_spread_one(tmp_path, monkeypatch, capsys):
    """The onset with eigen_search=tracked (after a first run that spreads its shifts, one
    shift in one class a case) lands on the same crossing as the search that spreads every
    case's shifts, its tracked runs record that one shift and that one class, and a start so
    far below the onset that the leading pair there is not the one that crosses first (at
    degree 20 the antisymmetric pair near 1426i at Ra = 1.5e6, which crosses at 2.19e6, after
    the symmetric one near 1957i at 2.12e6) is refused, not answered wrongly."""
    from cavitybench.harness.store import ResultStore

    monkeypatch.chdir(tmp_path)
    out = {}
    for search, start, factor in (("spread", "2.05e6", "1.05"), ("tracked", "2.05e6", "1.05"),
                                  ("tracked", "1.5e6", "1.3")):
        capsys.readouterr()
        argv = ["onset", "--walls", "conducting", "--resolutions", "20", "--ra-start", start,
                "--factor", factor, "--rtol", "1e-3", "--option", f"eigen_search={search}",
                "--name", f"onset-{search}-{start}", "--json"]
        if start == "1.5e6":
            with pytest.raises(SystemExit) as exc:
                main(argv)
            assert exc.value.code == 2
            assert "another pair crossed first" in capsys.readouterr().err
            break
        main(argv)
        text = capsys.readouterr()
        out[search] = json.loads(text.out[text.out.index("{"):])
        if search == "tracked":
            assert abs(out["tracked"]["ra_c"] / out["spread"]["ra_c"] - 1) < 1e-9, out
            rows = [r for r in ResultStore(tmp_path / "results").records()
                    if r["options"].get("eigen_search") == "tracked"]
            assert rows and all(len(r["run_extra"]["eigen_shift_list"]) == 1 for r in rows)
            assert all(set(r["run_extra"]["eigenvalues"]) == {
                "symmetric", "leading", "leading_class", "leading_pair", "leading_pair_class"}
                for r in rows)
            report = (tmp_path / "results" / "reports" / f"onset-tracked-{start}.md").read_text()
            runs = report[report.index("## Runs of the search"):]
            assert runs.count("| tracked: ") == len(rows) and runs.count("| spread") == 2



def test_onset_starts_each_resolution_where_told(tmp_path, monkeypatch, capsys):
    """``--ra-start N=RA,...``: each resolution's bracketing begins at its own start (a finer
    grid's onset can be far from a coarser one's), and a start list that misses a resolution
    or is not numbers is refused before any run."""
    from cavitybench.harness.store import ResultStore

    monkeypatch.chdir(tmp_path)
    # the bracket of factor 1.05 is already within --rtol: the bracketing runs alone
    base = ["onset", "--walls", "conducting", "--resolutions", "20,22", "--factor", "1.05",
            "--rtol", "0.06"]
    from cavitybench.studies.onset import OnsetStudy

    study = OnsetStudy("spectral", [8, 96, 112], ra_start={112: 3e6, 8: 1e6, 96: 2e6})
    assert [study.start(n) for n in (8, 96, 112)] == [1e6, 2e6, 3e6]  # keys in any order
    for bad in ("20=2.05e6", "20=2.05e6,22=x", "20=2e6,22=2e6,24=2e6", "20:2e6,22:2e6"):
        capsys.readouterr()
        with pytest.raises(SystemExit) as exc:
            main(base + ["--ra-start", bad])
        assert exc.value.code == 2 and "--ra-start" in capsys.readouterr().err
    assert not (tmp_path / "results" / "runs").exists()  # refused before any run
    main(base + ["--ra-start", "20=2.05e6,22=1.95e6"])
    first = {}
    for r in ResultStore(tmp_path / "results").records():
        first[r["resolution"]] = min(first.get(r["resolution"], math.inf), r["scene"]["ra"])
    assert first == {20: 2.05e6, 22: 1.95e6}

# ---------------------------------------------------------------------- FEM against spectral
def test_fem_conduction_spectrum_converges_to_the_exact_one():
    """FEM at Ra = 0: the slowest heat mode -pi^2 and the slowest Stokes mode -52.3447 Pr;
    the errors fall by more than 8 from 8 to 16 elements (P2 eigenvalues converge as h^4)."""
    from cavitybench.harness.runner import Case, solve_case

    heat, stokes = [], []
    for n in (8, 16):
        sol = solve_case(Case("fem", Scene(ra=0.0, outputs=("metrics", "eigenvalues")), n))[0]
        found = [complex(*c) for c in sol.run.extra["eigenvalues"]["full"]]
        heat.append(abs(found[0].real / -math.pi**2 - 1))
        mode = min(found, key=lambda c: abs(c.real + STOKES * 0.71))
        stokes.append(abs(mode.real / (-STOKES * 0.71) - 1))
    # measured: heat 5.3e-5 -> 3.5e-6, Stokes 3.5e-3 -> 2.7e-4
    assert heat[1] < heat[0] / 8 and heat[1] < 1e-5, heat
    assert stokes[1] < stokes[0] / 8 and stokes[1] < 5e-4, stokes


def test_fem_and_spectral_agree_on_the_leading_pair_at_ra_1e6():
    """The issue's check: three digits in the leading complex pair (-67 +- 565i); measured at
    FEM 24 and spectral 40."""
    from cavitybench.harness.runner import Case, solve_case

    scene = Scene(ra=1e6, outputs=("metrics", "eigenvalues"))
    pairs = {}
    for solver, n in (("fem", 24), ("spectral", 40)):
        sol = solve_case(Case(solver, scene, n))[0]
        pairs[solver] = complex(*sol.run.extra["eigenvalues"]["leading_pair"])
    assert abs(pairs["fem"] - pairs["spectral"]) < 1e-3 * abs(pairs["spectral"]), pairs
    assert abs(pairs["spectral"] - complex(-67, 565)) < 1.0
