"""The grid-ISPH solver: the seed's method (Danis, Orhan & Ecder 2013), faithful and fast.

Light to import; the numerics load in :meth:`GridISPHSolver.solve`. See :mod:`.scheme` for the
method and its documented open choices, :mod:`.steady` for the direct steady solve.
"""

from __future__ import annotations

import time

import numpy as np

from cavitybench.solver import (Capabilities, History, OptionSpec, RunInfo, Solution, Solver,
                                Status)


class GridISPHSolver(Solver):
    """Incompressible SPH on stationary particles on a uniform grid (Eulerian form)."""

    name = "grid-isph"
    description = ("grid ISPH (Danis et al. 2013): SPH operators on a fixed node grid, "
                   "projection; Newton for steady scenes, the seed's explicit march otherwise")
    # 2: steady scenes by Newton at every resolution (1: the march above 25^2), GMRES on the
    # compact-stencil preconditioner, intermediate continuation stages to stage_tol
    version = "2"
    capabilities = Capabilities()
    resolution_meaning = "particles (nodes) per side including walls"
    default_resolution = 41
    min_resolution = 9
    refinement_ladder = (21, 41, 81, 161)
    smoke_resolution = 13
    options = (
        OptionSpec("h_ratio", 1.0, "smoothing length h / dx (not stated in the seed)",
                   minimum=0.8, maximum=2.0),
        OptionSpec("laplacian", "cleary_monaghan", "Laplacian: eq. (37) or the kernel "
                   "Laplacian eq. (36)", choices=("cleary_monaghan", "kernel")),
        OptionSpec("eta", 1e-3, "eta / h in eq. (37)", minimum=0.0, maximum=0.5),
        OptionSpec("kernel_gradient_correction", False, "eqs. (58)-(59) on every kernel "
                   "gradient"),
        OptionSpec("wall_nu", "corrected_sph_gradient", "wall heat flux at the wall nodes: SPH "
                   "gradient (32) with the kernel-gradient correction (exact for linear T), "
                   "plain (32), or the 2-point difference",
                   choices=("corrected_sph_gradient", "sph_gradient", "finite_difference")),
        OptionSpec("pressure_mirror", "buoyant_midpoint", "ghost pressure: p_s + f . dr with f "
                   "at the midpoint (exact hydrostatics for linear T), at the source, or a plain "
                   "Neumann copy", choices=("buoyant_midpoint", "buoyant_source", "neumann")),
        OptionSpec("dt_safety", 0.5, "time step = safety x the tightest stability limit",
                   minimum=1e-3, maximum=100.0),
        # Both methods reach the same fixed point (tested to 1e-8); they differ in cost only.
        # Version 1 marched above 25^2, when the Newton systems were solved by their own LU
        # (44M nonzeros, ~10 s a factorisation at 81^2). With GMRES on the compact-stencil
        # preconditioner (newton_linear_solver), measured (second core busy), Ra 1e3, 1e4,
        # 1e5, 1e6, cold start each: at 41^2 Newton 1.2, 1.0, 1.4, 1.9 s against the march's
        # 4.4, 3.0, 4.9, 39.2 s; at 81^2 3.6, 3.9, 6.4, 10.1 s against ~255 s in all; at 161^2,
        # Ra 1e6, 46-53 s and 1.45 GB peak against 584 s and 0.56 GB. Steady scenes therefore get
        # Newton, as issue 3 designs it; "march" is the seed's way, and the leaner in memory.
        OptionSpec("steady_method", "newton", "steady scenes: Newton on the fixed point of the "
                   "marched scheme, or the march itself to the steady criterion",
                   choices=("newton", "march")),
        OptionSpec("ppe_solver", "direct", "PPE: factorise once (direct) or BiCGSTAB with ILU",
                   choices=("direct", "bicgstab")),
        OptionSpec("ppe_tol", 1e-10, "BiCGSTAB relative tolerance", minimum=1e-14,
                   maximum=1e-3),
        OptionSpec("newton_tol", 1e-10, "relative Newton tolerance", minimum=1e-14,
                   maximum=1e-3),
        OptionSpec("continuation_factor", 10.0, "Ra ratio between continuation stages",
                   minimum=1.05, maximum=1e4),
        # Both end with the same Newton convergence test, so at the same fixed point; "lu"
        # was the only one in version 1 (its factorisation is the cost quoted above).
        OptionSpec("newton_linear_solver", "gmres-nearest", "Newton systems: GMRES "
                   "preconditioned with the LU of the 3 x 3-node stencil part of the Jacobian, "
                   "or the Jacobian's own LU", choices=("gmres-nearest", "lu")),
        OptionSpec("stage_tol", 1e-3, "relative Newton tolerance of the intermediate "
                   "continuation stages (only starting points for the next stage)",
                   minimum=1e-14, maximum=0.1),
        OptionSpec("max_steps", 2_000_000, "time-step limit of the march", minimum=1),
    )

    def _settings(self, options):
        from .scheme import Settings

        return Settings(h_ratio=options["h_ratio"], laplacian=options["laplacian"],
                        eta=options["eta"],
                        kernel_gradient_correction=options["kernel_gradient_correction"],
                        wall_nu=options["wall_nu"], dt_safety=options["dt_safety"],
                        pressure_mirror=options["pressure_mirror"])

    def solve(self, scene, resolution, options, progress):
        from .scheme import GridISPH

        t0 = time.perf_counter()
        settings = self._settings(options)

        def make(ra):
            return GridISPH(resolution, ra, scene.pr, scene.horizontal_walls, settings,
                            scene.aspect)

        model = make(scene.ra)
        dt, dt_info = model.time_step()
        setup = time.perf_counter() - t0
        deadline = progress.deadline
        common = dict(solver=self.name, resolution=resolution,
                      h_eff=1.0 / np.sqrt(model.n))
        extra = {"dt": dt, "dt_limiting": dt_info["limiting"],
                 "lambda_max_dx2": dt_info["lambda_max"] * model.dx**2,
                 "n_ghosts": int(model.ghosts.size)}
        method = options["steady_method"]
        extra["steady_method"] = method if scene.mode == "steady" else "march"
        if scene.mode == "steady" and method == "newton":
            from .steady import NewtonFailure, solve_steady

            t1 = time.perf_counter()
            try:
                model, system, z, its, res, counters = solve_steady(
                    make, scene.ra, dt, options["newton_tol"], options["continuation_factor"],
                    25, deadline, progress=lambda r: progress.update(None, f"Ra = {r:.3g}"),
                    linear_solver=options["newton_linear_solver"],
                    stage_tol=options["stage_tol"])
            except NewtonFailure as exc:
                status = Status.TIMEOUT if str(exc) == "timeout" else Status.DIVERGED
                return Solution.failed(**common, status=status, reason=str(exc),
                                       setup_s=setup, solve_s=time.perf_counter() - t1,
                                       extra=extra)
            u, v, p, _, T = system.split(z)
            extra.update(counters)
            run = RunInfo(Status.CONVERGED, "Newton converged", steps=its, residual=res,
                          residual_kind="newton", setup_s=setup,
                          solve_s=time.perf_counter() - t1, extra=extra)
            return self._solution(model, u, v, T, p, run, common)
        return self._march(model, scene, dt, options, progress, deadline, setup, extra, common)

    def _march(self, model, scene, dt, options, progress, deadline, setup, extra, common):
        from cavitybench.steady import SteadyStateMonitor, blowup_reason

        t1 = time.perf_counter()
        u, v, T = model.initial_state()
        p = np.zeros(model.n)
        transient = scene.mode == "transient"
        t_end = scene.t_end if transient else np.inf
        monitor = SteadyStateMonitor(scene.steady_tol)
        check_every = max(1, int(round(0.001 / dt)))
        hist_every = max(1, int(round(scene.history_interval / dt)))
        hist = {k: [] for k in ("t", "nu_hot", "nu_cold", "kinetic_energy", "max_div")}
        wy = _trapezoid(model.y)
        wx = _trapezoid(model.x)
        W = np.outer(wx, wy).ravel()
        u_limit = 100.0 * model.velocity_scale()
        status, reason = Status.MAX_STEPS, f"max_steps = {options['max_steps']} reached"
        step, t = 0, 0.0
        ppe_iterations = 0

        def record():
            hot, cold = model.wall_nusselt(T)
            hist["t"].append(t)
            hist["nu_hot"].append(float(wy @ hot) / model.aspect)
            hist["nu_cold"].append(float(wy @ cold) / model.aspect)
            hist["kinetic_energy"].append(float(0.5 * W @ (u * u + v * v)))
            hist["max_div"].append(float(np.max(np.abs(model.divergence(u, v)[model.fluid]))))

        record()
        while step < options["max_steps"]:
            u, v, T, p, its = model.step(u, v, T, dt, options["ppe_solver"], options["ppe_tol"])
            ppe_iterations += its
            step += 1
            t = step * dt
            if step % check_every == 0 or t >= t_end - 1e-12:
                why = blowup_reason(u, v, T, u_limit, step, t)
                if why:
                    status, reason = Status.DIVERGED, why
                    break
                hot, _ = model.wall_nusselt(T)
                steady = monitor.update(t, np.concatenate([u, v]), T,
                                        float(wy @ hot) / model.aspect)
                if steady and not transient:
                    status, reason = Status.CONVERGED, f"steady at t = {t:.6g} (step {step})"
                    break
                if deadline is not None and time.perf_counter() > deadline:
                    status, reason = Status.TIMEOUT, f"time budget spent at step {step}, t = {t:.6g}"
                    break
                progress.update(min(1.0, t / t_end) if transient else None, f"t = {t:.4g}")
            if step % hist_every == 0:
                record()
            if transient and t >= t_end - 1e-12:
                status, reason = Status.CONVERGED, f"reached t_end = {t_end:g}"
                if monitor.is_steady:
                    reason += " (steady)"
                break
        extra["ppe_iterations"] = ppe_iterations
        run = RunInfo(status, reason, steps=step, residual=float(monitor.rate),
                      residual_kind="steady_change_rate", t_final=t, setup_s=setup,
                      solve_s=time.perf_counter() - t1, extra=extra)
        history = History(**{k: np.asarray(val, dtype=float) for k, val in hist.items()})
        if status == Status.DIVERGED:
            sol = Solution.failed(**common, status=status, reason=reason)
            sol.run, sol.history = run, history
            return sol
        sol = self._solution(model, u, v, T, p, run, common)
        sol.history = history
        return sol

    @staticmethod
    def _solution(model, u, v, T, p, run, common):
        from cavitybench.fields import TensorGridFields, streamfunction_from_u

        shape = (model.N, model.ny)
        hot, cold = model.wall_nusselt(T)
        wy = _trapezoid(model.y)
        # the other wall-flux estimators, for the ablation (same fields)
        run.extra["nu_hot_by_estimator"] = {
            m: float(wy @ model.wall_nusselt(T, m)[0]) / model.aspect
            for m in ("corrected_sph_gradient", "sph_gradient", "finite_difference")}
        U = u.reshape(shape)
        psi = streamfunction_from_u(model.y, U)
        fields = TensorGridFields(model.x, model.y, {
            "u": U, "v": v.reshape(shape), "T": T.reshape(shape), "p": p.reshape(shape),
            "psi": psi, "qx": model.heat_flux_x(u, T).reshape(shape)})
        return Solution(**common, run=run, nu_hot_mean=float(wy @ hot) / model.aspect,
                        nu_cold_mean=float(wy @ cold) / model.aspect,
                        wall_nu={"hot": (model.y.copy(), hot), "cold": (model.y.copy(), cold)},
                        fields=fields)


def _trapezoid(s):
    from cavitybench.fields import trapezoid_weights

    return trapezoid_weights(s)
