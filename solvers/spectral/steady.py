"""The steady spectral solve: Newton with the exact dense Jacobian, continuation in Ra on a
coarse grid, then grid sequencing to the requested degree.

The dense LU is the whole cost (n^3 / 3 for n unknowns; n = (N - 1)^2 on the symmetric half),
so the continuation, which needs several Newton iterations per stage, runs on a coarse grid
(degree ``coarse_fraction`` N) whose LU is ~1/64 as dear at half the degree; its solution,
interpolated exactly (:meth:`.discretisation.StreamfunctionTemperature.interpolate_from`), starts
Newton on the final grid two to four iterations from convergence. Near convergence the last
factors are reused (chord steps) while the updates stay small.
"""

from __future__ import annotations

import math
import time

import numpy as np

from cavitybench.api import NewtonFailure, RunFailure, RunInfo, Solution, Status, compute_metrics
from cavitybench.numerics.eigen import record_eigenvalues
from cavitybench.numerics.newton import continuation, newton_solve

from .discretisation import StreamfunctionTemperature
from .fields import SpectralFields, wall_nusselt
from .stability import leading_eigenvalues

#: The residual Newton must reach, relative to its first one. Collocated fourth derivatives
#: have a round-off floor that grows with the degree (the entries of D^4 grow as N^8: at
#: N = 48, Ra = 1e4 the residual stalled at 6e-11 relative), so convergence is judged by the
#: Newton step (``newton_tol``; near the root the step is the error) and the residual is only
#: asked to have fallen this far.
RESIDUAL_TOL = 1e-8


#: The lowest degree of the continuation grid (grid sequencing).
COARSEST = 24


class DenseNewtonSystem:
    """Newton updates J^-1 F of one model at one Ra: LAPACK LU of the dense Jacobian, reused
    (a chord step) while the last relative update was below ``reuse_below``."""

    def __init__(self, model, ra: float, reuse_below: float = 1e-3):
        self.model, self.ra, self.reuse_below = model, ra, reuse_below
        self.lu, self.last = None, math.inf
        self.factorisations = 0

    def residual(self, z):
        return self.model.residual(z, self.ra)

    def update(self, z, F):
        import scipy.linalg as sl  # SciPy loads on first use (start-up: tests/test_startup.py)

        if self.lu is None or self.last >= self.reuse_below:
            self.lu = None  # free the old factors before the new Jacobian exists
            self.lu = sl.lu_factor(self.model.jacobian(z, self.ra), overwrite_a=True,
                                   check_finite=False)
            self.factorisations += 1
        dz = sl.lu_solve(self.lu, F, check_finite=False)
        self.last = float(np.max(np.abs(dz))) / max(float(np.max(np.abs(z))), 1.0)
        return dz


def _even(n: float, floor: int) -> int:
    return max(floor, 2 * int(round(n / 2)))


def solve_steady(solver, scene, resolution: int, options: dict, progress) -> Solution:
    """The steady state of ``scene`` at degree ``resolution`` (see the module docstring), with
    the rightmost eigenvalues of its linearisation when the scene asks for ``eigenvalues``
    (:mod:`.stability`)."""
    common = dict(solver=solver.name, resolution=resolution,
                  unknowns=int((resolution + 1) * (solver.degree_y(resolution, scene.aspect) + 1)))
    t0 = time.perf_counter()
    try:
        fine, z, run = steady_state(solver, scene, resolution, options, progress)
    except RunFailure as exc:
        return Solution.failed(**common, status=exc.status, reason=str(exc),
                               solve_s=time.perf_counter() - t0)
    record_eigenvalues(run, scene, options,
                       lambda shifts: leading_eigenvalues(fine, z, scene.ra, shifts,
                                                          classes=options["eigen_classes"]))
    sol = solution_of(fine, z, scene.aspect, common, run)
    tail_uncertainty(sol, solver, fine, z, scene, common)
    return sol


def solution_of(model, z, aspect: float, common: dict, run) -> Solution:
    """The Solution of the unknowns ``z`` of ``model``, read through its polynomials."""
    nodal = model.nodal_fields(z)
    wall = wall_nusselt(model, nodal)
    fields = SpectralFields(model.x, model.y, {k: nodal[k] for k in ("u", "v", "T", "psi", "qx")},
                            model.nx, model.ny, aspect)
    return Solution(**common, run=run, nu_hot_mean=wall["mean"]["hot"],
                    nu_cold_mean=wall["mean"]["cold"], wall_nu=wall["nodes"],
                    wall_nu_function=wall["function"], fields=fields)


#: Degrees below the run's at which its own solution is interpolated for its error estimate:
#: the largest change over several, since two interpolants can agree by accident at a point
#: (an extremum, a node they share).
TAILS = (3, 4, 5)


def tail_uncertainty(sol: Solution, solver, fine, z, scene, common: dict) -> None:
    """The discretisation error of every metric, bounded by the tail of the solution's
    Chebyshev expansion: the largest change of the metric between the solution and its
    interpolants at degrees N - :data:`TAILS`. With the coefficients decaying
    geometrically, what the last few degrees carry bounds what the degrees beyond N would; no
    new solve."""
    here = compute_metrics(sol, scene.aspect)
    lows = [fine.nx - k for k in TAILS if fine.nx - k >= solver.min_resolution]
    if not lows:
        return
    change: dict = {}
    for n in lows:
        low = StreamfunctionTemperature(n, solver.degree_y(n, scene.aspect), scene.pr,
                                        scene.aspect, scene.horizontal_walls)
        coarse = solution_of(low, low.interpolate_from(fine, z), scene.aspect, common, sol.run)
        for m, c in compute_metrics(coarse, scene.aspect).items():
            v = here.get(m)
            if v is not None and c is not None and math.isfinite(v) and math.isfinite(c):
                change[m] = max(change.get(m, 0.0), abs(v - c))
    kind = (f"discretisation: bound from the Chebyshev tail (the largest change to the "
            f"solution's interpolants at degrees {min(lows)}-{max(lows)}, from {fine.nx})")
    for m, u in change.items():
        sol.uncertainty[m] = u
        sol.uncertainty_kind[m] = kind


def steady_state(solver, scene, resolution: int, options: dict, progress):
    """(model, unknowns, RunInfo) of the converged steady state; raises
    :class:`~cavitybench.base.errors.RunFailure` when Newton or the continuation fails."""
    t0 = time.perf_counter()
    deadline = progress.deadline

    def model(n):
        return StreamfunctionTemperature(n, solver.degree_y(n, scene.aspect), scene.pr,
                                         scene.aspect, scene.horizontal_walls,
                                         reduced=options["symmetry_reduction"])

    fine = model(resolution)
    start = options["continuation_start"]
    n_coarse = resolution
    if scene.ra > start and options["coarse_fraction"] < 1.0:
        # never below degree 24, where the continuation at Ra ~ 1e6 would start to fail
        n_coarse = min(resolution, _even(max(resolution * options["coarse_fraction"],
                                             COARSEST), solver.min_resolution))
    coarse = fine if n_coarse == resolution else model(n_coarse)
    setup = time.perf_counter() - t0
    counts = {"iterations": 0, "factorisations": 0, "residual": None}

    def newton(m, z, ra, tol):
        system = DenseNewtonSystem(m, ra)
        try:
            res = newton_solve(system.residual, system.update, z, tol, options["max_newton"],
                               deadline, residual_tol=max(tol, RESIDUAL_TOL))
        finally:
            counts["factorisations"] += system.factorisations
        counts["iterations"] += res.iterations
        counts["residual"] = res.residual
        return res.x

    def stage(r, z):
        z = coarse.conduction_state() if z is None else z
        final = r == scene.ra and coarse is fine
        tol = options["newton_tol"] if final else max(options["stage_tol"], options["newton_tol"])
        return newton(coarse, z, r, tol)

    t1 = time.perf_counter()
    z, stages = continuation(stage, scene.ra, options["continuation_factor"], start=start,
                             first_floor=min(start, 1e3),
                             on_stage=lambda r: progress.update(None, f"Ra = {r:.3g}"))
    t2 = time.perf_counter()
    levels = []
    if coarse is not fine:
        z, levels = _sequence(coarse, z, fine, model, newton, scene.ra, options["newton_tol"])
    else:
        t2 = t1
    t3 = time.perf_counter()
    run = RunInfo(Status.CONVERGED, "Newton converged", steps=counts["iterations"],
                  residual=counts["residual"], residual_kind="newton", setup_s=setup,
                  warmup_s=t2 - t1, solve_s=t3 - t2,
                  extra={"continuation": [float(r) for r in stages],
                         "continuation_degree": int(coarse.nx), "levels": levels,
                         "degree_y": int(fine.ny), "newton_unknowns": int(fine.n_unknowns),
                         "factorisations": counts["factorisations"]})
    return fine, z, run


def _sequence(coarse, z, fine, model, newton, ra, tol):
    """Newton on the fine grid from the coarse solution; if it fails, through the degree half
    way between (once). Returns the solution and the degrees solved."""
    try:
        return newton(fine, fine.interpolate_from(coarse, z), ra, tol), [int(fine.nx)]
    except NewtonFailure:
        mid = model(_even((coarse.nx + fine.nx) / 2, coarse.nx + 2))
        if mid.nx >= fine.nx:
            raise
        z_mid = newton(mid, mid.interpolate_from(coarse, z), ra, tol)
        return newton(fine, fine.interpolate_from(mid, z_mid), ra, tol), [int(mid.nx),
                                                                          int(fine.nx)]
