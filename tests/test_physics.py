"""Physics reaches every solver: changing Pr, the aspect ratio or the horizontal walls moves
each registered solver's Nu and velocity maxima as the spectral reference says.

For each solver (its default resolution) and each change of scene, the solver's ratio
f(changed) / f(base) must match the reference's within twice the solver's own error at the
base scene (Pr = 0.71, square, adiabatic, the same Ra and resolution): a solver that ignored
Pr, say, would be off by the whole change. The scenes (Ra is based on the width):

- Pr = 2 at Ra = 3e4 (reference: Nu x 1.0275, u_max x 0.977, v_max x 1.041);
- aspect ratio 2 at Ra = 1e4 (a tall cavity: Nu x 1.048, v_max x 1.69);
- perfectly conducting horizontal walls at Ra = 1e4 (T = 1 - x on them: Nu x 0.779, u_max
  x 1.257).

A shallow cavity (aspect 0.5, Nu x 0.578) was tried first and fails this criterion for FEM at
24 (Nu error 8.5e-5 against 9.9e-6 in the square) and grid ISPH at 41 (u_max 1.1e-2 against
3.3e-3): both converge to the reference there (FEM at 96: Nu -3e-7, u_max +5e-6), so the
physics is right and the shallow cavity is harder at the same resolution; that is reported,
not tested.

The reference solver itself is not judged against itself. Noisy marching solvers (those with a
determinism case: minutes per run) are in the slow tier; Lagrangian ISPH passes the Pr and
wall changes there and misses the aspect change (a strict xfail, :data:`KNOWN_MISSES`).
"""

import pytest

from cavitybench.api.metrics import compute_metrics
from cavitybench.api.scene import scene_for_ra
from cavitybench.harness.runner import Case, solve_case
from cavitybench.plugins import registry
from cavitybench.plugins.registry import preferred_solver

METRICS = ("nu_hot_mean", "u_max", "v_max")
CHANGES = {"pr": (3e4, {"pr": 2.0}), "aspect": (1e4, {"aspect": 2.0}),
           "walls": (1e4, {"horizontal_walls": "conducting"})}

#: Measured misses, kept as strict xfails (they must keep failing until fixed): (solver, change)
#: -> what was measured.
KNOWN_MISSES = {
    # OpenFOAM at 64^2 (grading 4, central convection): its Ra = 1e4 base error is small by a
    # cancellation (Nu -1e-5, where 32^2 has -1.1e-4), so twice it is a bar the changed
    # scenes' ordinary second-order errors do not pass
    ("openfoam", "aspect"): (
        "OpenFOAM 64^2, aspect 2, Ra = 1e4: Nu moves x1.047759 against the reference's "
        "x1.047709 (4.8e-5), twice its base error being 2.0e-5"),
    ("openfoam", "walls"): (
        "OpenFOAM 64^2, conducting walls, Ra = 1e4: Nu moves x0.778515 against the "
        "reference's x0.778687 (2.2e-4), twice its base error being 2.0e-5"),
    ("lagrangian-isph", "aspect"): (
        "Lagrangian ISPH at 40 per side, aspect 2, Ra = 1e4: Nu moves x1.0432 against the "
        "reference's x1.0477 (0.43 %), twice its base error being 0.12 % (its base error "
        "+0.06 % is well inside its own batch-means uncertainty, about 0.5 %)"),
}

#: Solvers whose default-resolution runs take long for the fast tier: solver -> why.
SLOW = {"openfoam": "SIMPLE at 64^2 needs about 2400 iterations at Ra = 1e4 (20-30 s a scene)"}

_cache: dict = {}


def _metrics(solver, scene, resolution=None):
    key = (solver, scene.key(), resolution)
    if key not in _cache:
        sol = solve_case(Case(solver, scene, resolution))[0]
        assert sol.status.value == "converged", (solver, scene, sol.run.reason)
        _cache[key] = compute_metrics(sol, scene.aspect)
    return _cache[key]


def _reference(scene):
    """The spectral reference: its degree for the scene, converged far below any tolerance
    here: its change from 8 degrees fewer is checked below 1e-6 (at aspect 2 and Ra = 1e4,
    degree 32, it agrees with degree 40 to 4e-10)."""
    from cavitybench_solvers.spectral import SpectralSolver

    n = SpectralSolver.resolution_for(scene)
    fine, coarse = _metrics("spectral", scene, n), _metrics("spectral", scene, n - 8)
    for m in METRICS:
        assert abs(coarse[m] / fine[m] - 1) < 1e-6, m
    return fine


def _params():
    out = []
    for name in registry.available_solvers():
        cls = registry.get_solver_class(name)
        if "steady" not in cls.capabilities.modes:
            continue
        slow = cls.determinism_case is not None or name in SLOW
        marks = [pytest.mark.slow] if slow else []
        for change in CHANGES:
            miss = KNOWN_MISSES.get((name, change))
            extra = [pytest.mark.xfail(strict=True, reason=miss)] if miss else []
            out.append(pytest.param(name, change, marks=marks + extra, id=f"{name}-{change}"))
    return out


@pytest.mark.parametrize("solver,change", _params())
def test_a_change_of_scene_moves_the_solver_as_the_reference(solver, change):
    if solver == preferred_solver("reference", registry.available_solvers()):
        pytest.skip(f"{solver} is the reference")
    ra, fields = CHANGES[change]
    base = scene_for_ra(ra).with_(name="base")
    changed = base.with_(**fields)
    why = registry.get_solver_class(solver)().why_not(changed)
    if why:
        pytest.skip(why)
    ref_base, ref_changed = _reference(base), _reference(changed)
    got_base, got_changed = _metrics(solver, base), _metrics(solver, changed)
    for m in METRICS:
        own_error = abs(got_base[m] / ref_base[m] - 1)
        moved = got_changed[m] / got_base[m]
        should = ref_changed[m] / ref_base[m]
        assert abs(should - 1) > 0.01 or m != "nu_hot_mean"  # the change is a real one
        assert abs(moved / should - 1) <= 2 * own_error, (
            f"{solver} {change} {m}: moved by {moved:.6f}, the reference by {should:.6f}, "
            f"own error at the base scene {own_error:.2e}")
