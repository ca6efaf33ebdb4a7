"""The spectral solver: Chebyshev collocation of the streamfunction-temperature equations, built
to be the reference of every steady scene.

Light to import (numpy only); the numerics load in :meth:`SpectralSolver.solve`. See
:mod:`.chebyshev` for the collocation pieces, :mod:`.discretisation` for the equations, the
clamped basis, the centro-symmetric reduction and the exact Jacobian, :mod:`.steady` for the
Newton solve with continuation in Ra and grid sequencing, :mod:`.fields` for the metrics read
from the spectral interpolant.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from cavitybench.api import PERFORMANCE, TIME_STEP, Capabilities, CostModel, OptionSpec, Solver
from cavitybench.numerics.eigen import EIGEN_CLASSES, EIGEN_SEARCH, EIGEN_SHIFTS, EIGEN_TRACK
from cavitybench.numerics.newton import (CONTINUATION_FACTOR, CONTINUATION_START, MAX_NEWTON,
                                         STAGE_TOL)

#: Polynomial degree per unit length chosen from log10(Ra) (interpolated linearly between the
#: entries, Pr = 0.71): at these degrees every Le Quere (1991) and Hortmann et al. (1990) value
#: is met to its printed digits (two Le Quere values at 1e7 excepted, converged deviations) and
#: the self-convergence targets hold (tests/validation/test_spectral_reference.py). At 1e8,
#: N = 112 gives u_max = 321.8737 (Le Quere: 321.88), N = 128 321.8774.
DEGREE_BY_LOG_RA = ((3.0, 24), (4.0, 32), (5.0, 48), (6.0, 64), (7.0, 80), (8.0, 128))


class SpectralSolver(Solver):
    """Chebyshev collocation on Gauss-Lobatto points; steady Newton with the exact Jacobian."""

    name = "spectral"
    description = ("Chebyshev collocation (streamfunction-temperature, clamped basis) on "
                   "Gauss-Lobatto points; dense Newton on the centro-symmetric half, "
                   "continuation in Ra with grid sequencing; transient: SBDF3, the linear "
                   "part implicit, solved by fast diagonalisation")
    version = "1"
    capabilities = Capabilities()
    resolution_meaning = ("polynomial degree in x (nodes per side minus one); in y the degree "
                          "times the aspect ratio")
    default_resolution = 48
    min_resolution = 4
    refinement_ladder = (32, 48, 64, 80)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(75, 1.53e-5, 4.0, 1.0, 3.2e-11, 6.0,
                           fitted_to="spectral 32, 48, 64, 80 at dvd-1e5 on the project's 2-core machine, 2026-12-18 (dense LU of the half system: n^4 numbers, n^6 work; 128 at Ra = 1e8: 4.0 GB, reports/refine-spectral-ra1e8)",
                           eigen_s_coeff=2.8e-8, eigen_exponent=5.3,
                           eigen_fitted_to=("the spread searches of "
                                            "reports/onset-spectral-conducting (32, 40: 2.9, "
                                            "8.4 s) and onset-spectral-adiabatic (80, 96: 350, "
                                            "960 s), within 7 %"))
    conduction_tol = 1e-12
    thread_invariant = False  # the dense LU is multithreaded BLAS
    # Exponential convergence: no algebraic order; a refinement's asymptotic check sets the
    # observed order against this generous floor (any order above it is "in range").
    formal_order = {"default": 8.0}
    convergence = "exponential"
    #: its Chebyshev tail bounds the discretisation error of every metric (steady.py)
    estimates_discretisation = True
    preferred_for = ("reference",)
    smoke_resolution = 12
    options = (
        OptionSpec("newton_tol", 1e-11, "relative Newton tolerance (update and residual)",
                   minimum=1e-14, maximum=1e-3),
        MAX_NEWTON,
        CONTINUATION_FACTOR,
        STAGE_TOL,
        replace(CONTINUATION_START, maximum=1e9, invariance_tol=1e-9),
        OptionSpec("coarse_fraction", 0.5, "degree of the continuation grid relative to the "
                   "final one (grid sequencing; 1 continues on the final grid)", minimum=0.1,
                   maximum=1.0, role=PERFORMANCE, invariance_tol=1e-9, probe=(1.0,)),
        EIGEN_SHIFTS,
        replace(EIGEN_TRACK, added_in="1"),
        replace(EIGEN_SEARCH, added_in="1"),
        replace(EIGEN_CLASSES, added_in="1"),
        OptionSpec("symmetry_reduction", True, "Newton on the centro-symmetric half of the "
                   "unknowns (False: the full system)", role=PERFORMANCE,
                   invariance_tol=1e-9),
        OptionSpec("cfl", 0.5, "time step of the transient march as a fraction of its "
                   "advective estimate 1 / (U N), U = 0.25 sqrt(Ra) + 1", minimum=1e-4,
                   maximum=10.0, role=TIME_STEP, refine_factor=0.5, added_in="1"),
        OptionSpec("march_order", 3, "order of the transient march (SBDF1-3)",
                   choices=(1, 2, 3), added_in="1"),
        OptionSpec("start", "rest", "where the transient march starts: the seed's initial "
                   "state, or the steady state perturbed along its leading eigenvector "
                   "(past a Hopf bifurcation: the growing mode from the start)",
                   choices=("rest", "perturbed"), added_in="1"),
        OptionSpec("perturbation", 1e-3, "size of that perturbation: its largest psi over "
                   "the steady state's", minimum=1e-12, maximum=1.0, added_in="1"),
        # the same answer to round-off (tests/test_spectral_march.py): "lu" is the check
        OptionSpec("implicit_solver", "fast", "the transient march's implicit system: fast "
                   "diagonalisation with a rank-4 correction per direction, or the dense LU "
                   "of the whole matrix", choices=("fast", "lu"), role=PERFORMANCE,
                   invariance_tol=1e-9, added_in="1"),
    )

    @classmethod
    def degree_y(cls, resolution: int, aspect: float) -> int:
        """The degree in y: the x degree times the aspect ratio, even, at least 8."""
        return max(8, 2 * int(round(resolution * aspect / 2)))

    @classmethod
    def resolution_for(cls, scene) -> int:
        """The degree meeting the targets at the scene's Ra (:data:`DEGREE_BY_LOG_RA`); a
        smaller Pr thins the velocity boundary layer like a larger Ra, so log10(Ra) is raised
        by log10(0.71 / Pr) below Pr = 0.71."""
        log_ra = math.log10(max(scene.ra, 1.0)) + max(0.0, math.log10(0.71 / scene.pr))
        xs, ns = zip(*DEGREE_BY_LOG_RA)
        degree = float(np.interp(log_ra, xs, ns, left=ns[0], right=None))
        if log_ra > xs[-1]:  # beyond the table: its last slope
            degree = ns[-1] + (log_ra - xs[-1]) * (ns[-1] - ns[-2]) / (xs[-1] - xs[-2])
        return int(8 * math.ceil(degree / 8 - 1e-9))

    def solve(self, scene, resolution, options, progress):
        # the numerics: loaded by a run, not by listing the solvers
        if scene.mode == "transient":
            from .transient import solve_transient

            return solve_transient(self, scene, resolution, options, progress)
        from .steady import solve_steady

        return solve_steady(self, scene, resolution, options, progress)
