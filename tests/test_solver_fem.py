"""Verification of the finite-element solver (fast tier: coarse meshes)."""

import numpy as np
import pytest

from cavitybench import reference
from cavitybench.conformance import check_solver
from cavitybench.runner import Case, solve_case
from cavitybench.scene import Scene
from cavitybench.solver import Status


def solve(ra, n, options=None, **kw):
    sol, _ = solve_case(Case("fem", Scene(ra=ra, **kw), n, options))
    return sol


def test_conformance():
    check_solver("fem", conduction_tol=1e-12)


@pytest.mark.parametrize("walls", ["adiabatic", "conducting"])
def test_conduction_nu_is_one_to_round_off(walls):
    sol = solve(0.0, 6, horizontal_walls=walls)
    assert abs(sol.nu_hot_mean - 1) < 1e-12 and abs(sol.nu_cold_mean - 1) < 1e-12
    y, nu = sol.wall_nu["hot"]
    assert np.max(np.abs(nu - 1)) < 1e-10  # the projected local flux too


def test_hot_and_cold_fluxes_balance():
    sol = solve(1e5, 12)
    assert sol.nu_hot_mean == pytest.approx(sol.nu_cold_mean, rel=1e-10)


@pytest.mark.parametrize("ra,n,tol", [(1e4, 16, 1e-3), (1e5, 16, 2e-3)])
def test_nu_against_hortmann_on_coarse_meshes(ra, n, tol):
    ref = reference.primary(ra, "nu_hot_mean")
    sol = solve(ra, n)
    assert sol.status == Status.CONVERGED
    assert abs(sol.nu_hot_mean / ref.value - 1) < tol


def test_nu_converges_with_mesh_refinement():
    ref = reference.primary(1e5, "nu_hot_mean").value
    errs = [abs(solve(1e5, n).nu_hot_mean - ref) for n in (8, 16)]
    assert errs[1] < errs[0] / 4
