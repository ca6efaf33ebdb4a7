"""The finite-element solver (scikit-fem): Taylor-Hood P2/P1 + P2 temperature, monolithic Newton.

Light to import; scikit-fem loads in :meth:`FiniteElementSolver.solve`. See
:mod:`.discretisation` for the weak form, the mesh grading and the consistent Nusselt numbers.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from cavitybench.api import (TIME_STEP, Capabilities, CostModel, OptionSpec, RunFailure, RunInfo,
                             Solution, Solver, Status, TensorGridFields)
from cavitybench.numerics.eigen import EIGEN_SEARCH, EIGEN_SHIFTS, EIGEN_TRACK, record_eigenvalues
from cavitybench.numerics.march import MarchControl
from cavitybench.numerics.memory import limit_heap_retention, release_freed_memory
from cavitybench.numerics.meshes import GRADING
from cavitybench.numerics.newton import (CONTINUATION_FACTOR, CONTINUATION_START, MAX_NEWTON,
                                         NEWTON_TOL, STAGE_TOL, continuation, newton_solve)


class FiniteElementSolver(Solver):
    """Taylor-Hood finite elements: steady Newton with continuation in Ra; transient BDF2."""

    name = "fem"
    description = ("scikit-fem Taylor-Hood P2/P1 + P2 temperature on a graded mesh; "
                   "monolithic Newton with continuation (steady), BDF2 (transient)")
    # bumped whenever stored results change; the git log says what changed
    version = "3"
    capabilities = Capabilities()
    resolution_meaning = "elements per side (each square split into two triangles)"
    default_resolution = 24
    min_resolution = 2
    refinement_ladder = (8, 16, 32, 64)
    # its leading eigenvalues at 24^2 take seconds, the spectral solver's at degree 80 minutes
    preferred_for = ("eigenvalues",)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(62, 0.047, 2.05, 0.6, 0.003, 2.0,
                           fitted_to="fem 16, 32, 48, 64 at dvd-1e5 on the project's 2-core machine, 2026-12-18 (sparse LU in nested-dissection order)",
                           eigen_s_coeff=3.9e-4, eigen_exponent=2.9,
                           eigen_fitted_to=("the spread searches of reports/onset-fem-conducting "
                                            "(24, 32, 40: 5.0, 7.9, 12.3 s) and "
                                            "onset-fem-adiabatic (80, 96: 145, 212 s), within "
                                            "40 %"))
    conduction_tol = 1e-12
    # P2 point values O(h^3); wall means by the consistent (residual) flux are functionals,
    # O(h^4); local wall fluxes are derivatives on the boundary, O(h^2)
    formal_order = {"default": 3.0, "nu_hot_mean": 4.0, "nu_cold_mean": 4.0, "nu_bar": 4.0,
                    "nu_max": 2.0, "nu_min": 2.0}
    smoke_resolution = 4
    options = (
        GRADING,
        NEWTON_TOL,
        CONTINUATION_FACTOR,
        CONTINUATION_START,
        MAX_NEWTON,
        OptionSpec("dt", 1e-3, "time step of the BDF2 march (transient mode)", minimum=1e-7,
                   maximum=1.0, role=TIME_STEP, refine_factor=0.5),
        STAGE_TOL,
        replace(EIGEN_SHIFTS, added_in="3"),
        replace(EIGEN_TRACK, added_in="3"),
        replace(EIGEN_SEARCH, added_in="3"),
    )

    def solve(self, scene, resolution, options, progress):
        # the numerics: loaded by a run, not by listing the solvers
        from .discretisation import TaylorHood

        t0 = time.perf_counter()
        deadline = progress.deadline
        limit_heap_retention()

        def make(ra):
            return TaylorHood(resolution, ra, scene.pr, scene.horizontal_walls,
                              options["grading"], scene.aspect)

        model = make(scene.ra)
        release_freed_memory()  # the setup's temporaries: not part of the run's peak memory
        setup = time.perf_counter() - t0
        common = dict(solver=self.name, resolution=resolution,
                      unknowns=int(model.n_unknowns["T"]))
        if scene.mode == "transient":
            return self._transient(model, scene, options, progress, deadline, setup, common)
        last = {"its": 0}
        t1 = time.perf_counter()

        def stage(r, z):
            m = model if r == scene.ra else model.with_ra(r)
            if z is None:
                z = m.conduction_state()
            tol = options["newton_tol"] if r == scene.ra else max(options["stage_tol"],
                                                                    options["newton_tol"])
            res = newton_solve(m.reduced_residual, m.newton_update, z, tol,
                               options["max_newton"], deadline)
            last.update(its=last["its"] + res.iterations, res=res.residual)
            return res  # its iteration count steers the continuation's steps

        try:
            z, stages = continuation(stage, scene.ra, options["continuation_factor"],
                                     start=options["continuation_start"], first_floor=1e3,
                                     on_stage=lambda r: progress.update(None, f"Ra = {r:.3g}"))
        except RunFailure as exc:
            return Solution.failed(**common, status=exc.status, reason=str(exc), setup_s=setup,
                                   solve_s=time.perf_counter() - t1)
        t2 = time.perf_counter()
        model.linear_solver.release()
        run = RunInfo(Status.CONVERGED, "Newton converged", steps=last["its"],
                      residual=last["res"], residual_kind="newton", setup_s=setup,
                      solve_s=t2 - t1,
                      extra={"continuation": [float(r) for r in stages],
                             "dofs": int(model.N),
                             **model.linear_solver.counters()})
        # the numerics: loaded by a run, not by listing the solvers
        from .stability import leading_eigenvalues

        record_eigenvalues(run, scene, options,
                           lambda shifts: leading_eigenvalues(model, z, scene.ra, shifts))
        sol = self._finish(model, z, run, common)
        run.extra["post_s"] = time.perf_counter() - t2
        return sol


    def _transient(self, model, scene, options, progress, deadline, setup, common):
        from .transient import march  # the numerics: loaded by a run, not by listing the solvers

        t1 = time.perf_counter()
        ctl = MarchControl(scene, progress, max_steps=10_000_000)
        out = march(model, scene, options["dt"], ctl, options["newton_tol"])
        run = ctl.run_info(out["steps"], out["t_final"], setup, time.perf_counter() - t1,
                           float(out["steady_rate"]), "steady_change_rate",
                           {"factorisations": out["factorisations"], "dt": options["dt"]})
        history = ctl.history_object()
        if run.status == Status.DIVERGED:
            sol = Solution.failed(**common, status=run.status, reason=run.reason)
            sol.run, sol.history = run, history
            return sol
        sol = self._finish(model, out["z"], run, common)
        sol.history = history
        return sol

    @staticmethod
    def _finish(model, z, run, common):
        R = model.residual(z)
        hot, cold = model.nusselt(z, R)
        (yh, nh), (yc, nc) = model.local_nusselt(z, R)
        x2, y2 = model.sample_grid()
        fields = _FEFields(x2, y2, model.fields_on_grid(z), {"qx": model.integral_qx(z)},
                           model.bu.interpolator(z[model.iu]))
        return Solution(**common, run=run, nu_hot_mean=hot, nu_cold_mean=cold,
                        wall_nu={"hot": (yh, nh), "cold": (yc, nc)}, fields=fields)


def _FEFields(x, y, arrays, integrals, velocity):
    """Fields on the P2 node grid, with cavity integrals from the element quadrature and the
    P2 velocity itself along lines (``velocity``: scikit-fem's interpolator, points (2, n) ->
    (u, v)), on which the metrics refine the mid-line maxima."""
    class FEFields(TensorGridFields):
        def integrate(self, name):
            if name in integrals:
                return integrals[name]
            return super().integrate(name)

        def line_function(self, name, axis, at):
            if name not in ("u", "v"):
                return None
            comp = 0 if name == "u" else 1

            def along(s):
                s = np.asarray(s, dtype=float)
                fixed = np.full_like(s, at)
                pts = np.vstack([fixed, s] if axis == "y" else [s, fixed])
                return np.asarray(velocity(pts))[comp]
            return along

    return FEFields(x, y, arrays)
