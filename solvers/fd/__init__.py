"""The finite-difference solver: vorticity-streamfunction, second order, node grid with walls.

Importing this module is light (numpy only); the numerics load when :meth:`solve` runs.
See :mod:`.discretisation` for the equations and boundary conditions, :mod:`.newton` for the
steady solver and :mod:`.transient` for the py-pde time march.
"""

from __future__ import annotations

import time

import numpy as np

from cavitybench.api import (TIME_STEP, Capabilities, CostModel, OptionSpec, RunFailure, RunInfo,
                             Solution, Solver, Status, TensorGridFields, trapezoid_weights)
from cavitybench.numerics.march import MarchControl
from cavitybench.numerics.newton import CONTINUATION_FACTOR, MAX_NEWTON, NEWTON_TOL


class FiniteDifferenceSolver(Solver):
    """Second-order central finite differences on a uniform node grid including the walls.

    Steady mode: Newton's method on the discrete equations with continuation in Ra (and grid
    sequencing on fine grids). Transient mode: adaptive Runge-Kutta (py-pde) from rest with
    T = 1 - x, stopped by the common steady-state criterion or at ``t_end``.
    """

    name = "fd"
    description = "2nd-order finite differences (vorticity-streamfunction); Newton steady, py-pde transient"
    version = "1"
    capabilities = Capabilities()
    resolution_meaning = "nodes per side including walls"
    default_resolution = 81
    min_resolution = 5
    refinement_ladder = (21, 41, 81, 161)
    odd_companion = True  # nodes on the walls: an odd count has the centre as a node
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(60, 0.0045, 2.1, 1.0, 7e-5, 2.2,
                           fitted_to="fd 41, 81, 161, 241 at dvd-1e5 on the project's 2-core machine, 2026-12-18 (sparse LU: ~n^2 log n)")
    conduction_tol = 1e-12
    preferred_for = ("explore",)  # the cheapest steady refinement of the registry
    smoke_resolution = 11
    options = (
        OptionSpec("wall_vorticity", "thom", "wall vorticity from psi: Thom (1st-order local, "
                   "2nd-order global) or Jensen (2nd-order local)", choices=("thom", "jensen")),
        # Default two_point: second order because T_xx = 0 on an isothermal no-slip wall, with
        # half the error constant of the 3-point formula; it gives the clean observed order
        # 1.94 at Ra = 1e4 on 41/81/161 where one_sided mixes error terms (apparent 2.58).
        OptionSpec("wall_flux", "two_point", "wall heat flux: 2-point difference (T0 - T1)/h or "
                   "3-point one-sided difference", choices=("two_point", "one_sided")),
        NEWTON_TOL,
        MAX_NEWTON,
        CONTINUATION_FACTOR,
        # a tenth of the tolerance roughly halves the adaptive step of the 4(5) pair
        OptionSpec("rk_tolerance", 1e-6, "error tolerance of the adaptive Runge-Kutta march "
                   "(transient mode)", minimum=1e-12, maximum=1e-1, role=TIME_STEP,
                   refine_factor=0.1),
    )

    def solve(self, scene, resolution, options, progress):
        # the numerics: loaded by a run, not by listing the solvers
        from .discretisation import Grid, VorticityStreamfunctionFD

        # the numerics: loaded by a run, not by listing the solvers
        from .newton import solve_steady

        t0 = time.perf_counter()
        grid = Grid.square_spacing(resolution, scene.aspect)
        deadline = progress.deadline
        common = dict(solver=self.name, resolution=resolution, unknowns=int(grid.size))

        if scene.mode == "steady":
            t_setup = time.perf_counter() - t0
            stage_times = []

            def on_stage(r):
                stage_times.append(time.perf_counter())
                progress.update(min(1.0, np.log10(max(r, 1.0)) / max(np.log10(max(scene.ra, 1.0)),
                                                                           1.0)), f"Ra = {r:.3g}")
            t1 = time.perf_counter()
            try:
                op, result, info = solve_steady(
                    grid, scene.ra, scene.pr, scene.horizontal_walls, options["wall_vorticity"],
                    options["newton_tol"], options["continuation_factor"],
                    options["max_newton"], deadline=deadline, progress=on_stage)
            except RunFailure as exc:
                return Solution.failed(**common, status=exc.status, reason=str(exc),
                                       setup_s=t_setup, solve_s=time.perf_counter() - t1)
            t2 = time.perf_counter()
            last_start = stage_times[-2] if len(stage_times) >= 2 else t1
            run = RunInfo(status=Status.CONVERGED, reason="Newton converged",
                          steps=info["newton_iterations"], residual=result.residual,
                          residual_kind="newton", setup_s=t_setup,
                          warmup_s=last_start - t1, solve_s=t2 - last_start,
                          extra={"continuation": [float(r) for r in info["stages"]],
                                 "factorisations": info["factorisations"],
                                 "coarse_grid": info["coarse_grid"]})
            X = result.x
            n = op.n
            omega, T = X[n:2 * n], X[2 * n:]
            return self._solution(op, X[:n], omega, T, options, run, common)

        # transient
        from .transient import march  # the numerics: loaded by a run, not by listing the solvers

        op = VorticityStreamfunctionFD(grid, scene.ra, scene.pr, scene.horizontal_walls,
                                       options["wall_vorticity"])
        t_setup = time.perf_counter() - t0
        t1 = time.perf_counter()
        ctl = MarchControl(scene, progress)
        out = march(op, scene, options["rk_tolerance"], options["wall_flux"], ctl)
        run = ctl.run_info(out["steps"], out["t_final"], t_setup, time.perf_counter() - t1,
                           float(out["steady_rate"]), "steady_change_rate")
        hist = ctl.history_object()
        if out["omega"] is None or run.status == Status.DIVERGED:
            sol = Solution.failed(**common, status=run.status, reason=run.reason)
            sol.run = run
            sol.history = hist
            return sol
        # the numerics: loaded by a run, not by listing the solvers
        from .transient import VorticityPDE

        psi = VorticityPDE(op).streamfunction(out["omega"])
        sol = self._solution(op, psi, out["omega"], out["T"], options, run, common)
        sol.history = hist
        return sol

    @staticmethod
    def _solution(op, psi, omega, T, options, run, common):
        g = op.grid
        u, v = op.velocity(psi)
        shape = (g.nx, g.ny)
        T2 = T.reshape(shape)
        hot, cold = op.wall_nusselt(T2, options["wall_flux"])
        wy = trapezoid_weights(g.y)
        om = np.where(op.interior, omega, op.W @ psi)
        fields = TensorGridFields(g.x, g.y, {
            "u": u.reshape(shape), "v": v.reshape(shape), "T": T2,
            "psi": psi.reshape(shape), "omega": om.reshape(shape),
            "qx": op.heat_flux_x(psi.reshape(shape), T2, options["wall_flux"]),
        })
        return Solution(**common, run=run,
                        nu_hot_mean=float(hot @ wy) / g.aspect,
                        nu_cold_mean=float(cold @ wy) / g.aspect,
                        wall_nu={"hot": (g.y.copy(), hot), "cold": (g.y.copy(), cold)},
                        fields=fields)
