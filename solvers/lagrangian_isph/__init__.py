"""The Lagrangian ISPH solver: particles that move with the flow, mirror walls, heat.

Light to import; the numerics (numba-compiled pair loops) load in :meth:`LagrangianISPHSolver.solve`.
The method is in :mod:`.scheme`; the shared SPH numerics (kernel, mirror rules, pair weights,
neighbour search, pair sums, shifting, moment-corrected interpolation) in :mod:`cavitybench.numerics.sph`.

Steady state under particle noise, by batch means (:class:`cavitybench.numerics.steady.BatchMeansMonitor`):
windows of dimensionless time 0.025 are batches of the hot-wall Nusselt number; the run is
steady once the mean of the last four batches differs from the mean of the four before by
less than the standard error of that difference (from the later four: a start-up transient in
the earlier ones would inflate it). The reported Nusselt numbers, profiles and
fields are averages over the last four windows; every metric carries its uncertainty at 95 %,
k batch-means standard errors (the spread of the metric over those four windows / 2, k = 3.18
the Student-t factor of four batches). A run
that reaches ``steady_max_time`` first ends as ``not_steady``, with the drift and its error.
"""

from __future__ import annotations

import time

import numpy as np

from cavitybench.api import (PERFORMANCE, TIME_STEP, Capabilities, CostModel, OptionSpec, Solution,
                             Solver, Status)


class LagrangianISPHSolver(Solver):
    """Incompressible SPH with moving particles (projection, Cummins & Rudman 1999)."""

    name = "lagrangian-isph"
    description = ("Lagrangian ISPH: moving particles, projection with an AMG-CG pressure "
                   "solve, mirror walls, Fickian shifting; window-averaged steady state")
    # bumped whenever stored results change; the git log says what changed
    version = "4"
    capabilities = Capabilities()
    resolution_meaning = "particles per side (at cell centres, none on the walls)"
    default_resolution = 40
    min_resolution = 8
    refinement_ladder = (20, 40, 80, 160)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(240, 0.0073, 2.0, 5.0, 1.2e-3, 3.0,
                           fitted_to='lagrangian-isph 20, 40, 80, 160 in reports/refine-lagrangian-isph-ra1e5/1e6 (steps grow with n and with Ra)')
    smoke_resolution = 12
    # kernel-gradient-corrected operators are exact for linear fields on disordered particles:
    # first-order consistent
    formal_order = {"default": 1.0}
    # to steady through AMG rebuilds and the adaptive time step (about 1 500 steps)
    determinism_case = (1e5, 20)
    thread_invariant = True  # serial numba loops, serial sparse algebra
    # conduction gives the lattice factor of the Cleary-Monaghan wall exchange, 1 + 8e-4 at
    # h = dx (nothing moves at Ra = 0, so the lattice stays perfect)
    conduction_tol = 2e-3
    options = (
        OptionSpec("h_ratio", 1.0, "smoothing length h / dx", minimum=0.8, maximum=2.0),
        OptionSpec("eta", 1e-3, "eta / h in the Cleary-Monaghan Laplacian (37)", minimum=0.0,
                   maximum=0.5),
        # Without it a stratified fluid at rest does not stay at rest (measured: spurious
        # velocities grow to O(1) within t = 0.02 at Ra = 1e6 on 20^2) and the cavity runs
        # lose particles through the walls: the default is on.
        OptionSpec("kernel_gradient_correction", True, "eqs. (58)-(59) on the gradient and "
                   "divergence (the PPE Laplacian stays uncorrected: symmetric)"),
        OptionSpec("dt_safety", 1.0, "safety factor on dt = min(0.25 h/U, 0.125 h^2/Pr, "
                   "0.125 h^2, 0.25 sqrt(h/|f|))", minimum=1e-3, maximum=100.0,
                   role=TIME_STEP, refine_factor=0.5, moves_answer=True),
        OptionSpec("shifting", True, "Fickian particle shifting with Taylor correction"),
        # Defaults chosen on Ra = 1e3 (t in [0.4, 0.5], Nu std over that span, mean
        # nearest-neighbour spread / dx): on 12^2 A = 2, floor 0.1 blew up at t = 0.37; on
        # 24^2 it gave Nu 1.1048 +- 0.0026, spread 0.133, while A = 6, floor 0.3 gave
        # 1.1160 +- 0.0007, spread 0.093 (reference 1.118).
        OptionSpec("shift_coefficient", 6.0, "A in D = A h max(|u|, u_floor) dt (Skillen "
                   "et al. 2013 use A in [1, 6])", minimum=0.0, maximum=20.0),
        OptionSpec("shift_cap", 0.1, "largest shift per step, in dx", minimum=0.0,
                   maximum=1.0),
        OptionSpec("shift_floor", 0.3, "velocity floor of the shifting coefficient, as a "
                   "fraction of the a-priori velocity scale 0.35 sqrt(Ra Pr)", minimum=0.0,
                   maximum=10.0),
        # performance knobs: the PPE is solved to ppe_tol whichever way (on the conformance
        # case the metrics agree to ~1e-10)
        OptionSpec("ppe_preconditioner", "auto", "CG preconditioner for the PPE (auto: the LU "
                   "factors of a recent PPE matrix up to 6400 particles, AMG above)",
                   choices=("auto", "lu", "amg", "jacobi", "none"), role=PERFORMANCE,
                   invariance_tol=1e-8),
        OptionSpec("ppe_tol", 1e-8, "relative CG tolerance of the PPE", minimum=1e-14,
                   maximum=1e-3),
        OptionSpec("amg_reuse", 20, "steps an AMG hierarchy is reused (rebuilt earlier when "
                   "CG needs more than twice its first iteration count)", minimum=1,
                   role=PERFORMANCE, invariance_tol=1e-8, probe=(1,)),
        OptionSpec("lu_reuse", 10, "steps the LU preconditioner is reused (rebuilt earlier when "
                   "CG needs more than 40 iterations on it)", minimum=1, role=PERFORMANCE,
                   invariance_tol=1e-8, probe=(1,)),
        OptionSpec("pressure_mirror", "buoyant_midpoint", "ghost pressure: p_s + f . dr with "
                   "f at the midpoint, at the source, or a plain Neumann copy",
                   choices=("buoyant_midpoint", "buoyant_source", "neumann")),
        # Experimental: exact for linear fields on disordered particles, but measured worse
        # on the cavity (Ra = 1e3, 40^2: Nu 1.0639 against 1.1091 with eq. 37; reference
        # 1.118), and it stops conserving heat pairwise. Not the default until understood.
        OptionSpec("diffusion_laplacian", "cleary_monaghan", "Laplacian of the viscous and "
                   "heat terms: plain eq. (37) (conservative) or, experimental, eq. (37) on the "
                   "Taylor remainder (exact for linear fields on disordered particles)",
                   choices=("cleary_monaghan", "corrected")),
        # Measured without it: at Ra = 1e6 on 40^2 a particle crossed the bottom wall next to
        # the hot corner at t = 0.163 (step 6653). The reflections are counted and reported.
        OptionSpec("wall_guard", "reflect", "a particle closer than 1e-3 dx to a wall is "
                   "reflected back (counted in run.extra['wall_reflections']), or none: a "
                   "particle past a wall ends the run as diverged",
                   choices=("reflect", "none")),
        OptionSpec("density_invariance", 0.0, "gamma of the density-invariance term "
                   "gamma (C0 - C_i) / (C0 dt^2) added to the PPE source (C_i the kernel sum; "
                   "0: the divergence-free PPE alone)", minimum=0.0, maximum=1.0, added_in="1"),
        OptionSpec("steady_window", 0.025, "batch (window) length of the steady criterion "
                   "(dimensionless time)", minimum=1e-4, maximum=10.0),
        OptionSpec("steady_batches", 4, "batches in each half of the compared span (the "
                   "result averages the last half)", minimum=2, maximum=100),
        OptionSpec("steady_floor", 1e-5, "relative drift of the mean Nu that counts as none",
                   minimum=0.0, maximum=0.1),
        OptionSpec("steady_max_time", 3.0, "dimensionless time after which a steady run "
                   "that has not met the criterion ends as not_steady", minimum=1e-3),
        OptionSpec("samples_per_window", 5, "field samples averaged per window",
                   minimum=1, maximum=1000),
        OptionSpec("max_steps", 2_000_000, "time-step limit", minimum=1),
    )

    def solve(self, scene, resolution, options, progress):
        from cavitybench.api import rng_state, set_rng_state, subset
        from cavitybench.numerics.march import MarchControl
        from cavitybench.numerics.steady import BatchMeansMonitor

        from .scheme import LagrangianISPH, ParticleEscape, Settings

        t0 = time.perf_counter()
        settings = Settings(**{k: options[k] for k in (
            "h_ratio", "eta", "kernel_gradient_correction", "dt_safety", "shifting",
            "shift_coefficient", "shift_cap", "shift_floor", "ppe_preconditioner", "ppe_tol",
            "amg_reuse", "lu_reuse", "pressure_mirror", "diffusion_laplacian", "wall_guard",
            "density_invariance")})
        model = LagrangianISPH(resolution, scene.ra, scene.pr, scene.horizontal_walls,
                               settings, scene.aspect)
        grid = _OutputGrid(model, options["steady_batches"])
        setup = time.perf_counter() - t0
        common = dict(solver=self.name, resolution=resolution, unknowns=int(model.n))
        ctl = MarchControl(scene, progress, options["max_steps"],
                           100.0 * model.velocity_scale(),
                           extra_series=("nn_spread", "nn_min", "volume_drift"))
        transient, t_end = ctl.transient, ctl.t_end
        window = options["steady_window"]
        hot_monitor = BatchMeansMonitor(window, options["steady_batches"],
                                        options["steady_floor"])
        cold_monitor = BatchMeansMonitor(window, options["steady_batches"],
                                         options["steady_floor"])
        sample_every = window / options["samples_per_window"]
        next_sample = sample_every
        next_history = scene.history_interval
        last = {"nu_hot": None, "nu_cold": None}
        dt_limits: dict[str, int] = {}
        t1 = time.perf_counter()

        def record(nu):
            d = model.diagnostics()
            ctl.record(t=model.t, **{k: np.nan if nu[k] is None else float(nu[k])
                                     for k in ("nu_hot", "nu_cold")},
                       **{k: d[k] for k in ("kinetic_energy", "max_div", "nn_spread", "nn_min",
                                            "volume_drift")})

        # a rerun of a run that was stopped resumes from its last saved state
        ckpt = progress.checkpoint
        saved = ckpt.load()
        step, solved_before, resumed = 0, 0.0, None
        if saved is None:
            record(last)
        else:
            arrays, state = saved
            model.restore(subset(arrays, "model."), state["model"])
            grid.restore(subset(arrays, "grid."), state["grid"])
            ctl.restore(state["ctl"])
            hot_monitor.restore(state["hot"])
            cold_monitor.restore(state["cold"])
            step, next_sample, next_history = state["step"], state["next_sample"], \
                state["next_history"]
            last, dt_limits, solved_before = state["last"], state["dt_limits"], state["solve_s"]
            set_rng_state(state["rng"])  # last: the preconditioner's rebuild drew from it
            resumed = {"step": step, "t": model.t}

        def save():
            m_arrays, m_state = model.state()
            g_arrays, g_state = grid.state()
            arrays = {**{f"model.{k}": v for k, v in m_arrays.items()},
                      **{f"grid.{k}": v for k, v in g_arrays.items()}}
            ckpt.save(arrays, {
                "model": m_state, "grid": g_state, "ctl": ctl.state(),
                "hot": hot_monitor.state(), "cold": cold_monitor.state(), "step": step,
                "next_sample": next_sample, "next_history": next_history,
                "last": {k: None if v is None else float(v) for k, v in last.items()},
                "dt_limits": dt_limits, "solve_s": solved_before + time.perf_counter() - t1,
                "rng": rng_state()})

        while ctl.steps_left(step):
            dt, limiting = model.time_step()
            if transient:
                dt = min(dt, t_end - model.t)
            dt_limits[limiting] = dt_limits.get(limiting, 0) + 1
            try:
                last = model.step(dt)
            except ParticleEscape as exc:
                ctl.diverged(f"step {step + 1}: {exc}")
                break
            except (FloatingPointError, np.linalg.LinAlgError) as exc:
                # a failed PPE solve, or a singular kernel-gradient correction (particles
                # collapsed onto a line): the run has blown up
                ctl.diverged(f"step {step + 1}, t = {model.t:.6g}: {type(exc).__name__}: {exc}")
                break
            step += 1
            t = model.t
            if step % 20 == 0 and ctl.blown_up(model.u, model.v, model.T, step, t):
                break
            if t >= next_history - 1e-12:
                try:
                    record(last)
                except np.linalg.LinAlgError as exc:
                    ctl.diverged(f"step {step}, t = {t:.6g}: LinAlgError: {exc}")
                    break
                next_history += scene.history_interval
            if not transient:
                if t >= next_sample - 1e-12:
                    grid.accumulate()
                    next_sample += sample_every
                cold_monitor.add(t, dt, last["nu_cold"])
                if hot_monitor.add(t, dt, last["nu_hot"]):
                    grid.close_window()
                    drift = (f"drift of the mean Nu_hot {hot_monitor.drift:.2e}, its standard "
                             f"error {hot_monitor.drift_error:.2e}")
                    if ctl.steady(hot_monitor.is_steady, t, step, f": {drift}"):
                        break
                    if t >= options["steady_max_time"] - 1e-12:
                        ctl.stop(Status.NOT_STEADY, f"not steady by t = {t:.6g}: {drift}")
                        break
                    ctl.report(t, f"t = {t:.4g}, Nu = {hot_monitor.means[-1]:.5g}")
            elif ctl.at_end(t):
                break
            if step % 50 == 0:
                if ctl.out_of_time(step, t):
                    save()  # the retry under a longer budget goes on from here
                    break
                if transient:
                    ctl.report(t)
            if ckpt.due():
                save()
        ckpt.end_of_march()
        solve_s = solved_before + time.perf_counter() - t1
        tm = model.timings
        extra = {
            "n_particles": model.n,
            "wall_reflections": model.wall_reflections,
            "dt_limiting_steps": dt_limits,
            "cost_us_per_particle_step": tm.per_particle_step_us(model.n),
            "ppe_iterations_per_step": tm.ppe_iterations / max(tm.steps, 1),
            "preconditioner_setups": tm.preconditioner_setups,
            "window_means_nu_hot": hot_monitor.means[-2 * hot_monitor.batches:],
            "window_means_nu_cold": cold_monitor.means[-2 * cold_monitor.batches:],
            "drift_nu_hot": hot_monitor.drift if np.isfinite(hot_monitor.drift) else None,
            "drift_error_nu_hot": hot_monitor.drift_error,
            "final_disorder": {k: ctl.history[k][-1] for k in ("nn_spread", "nn_min",
                                                                "volume_drift")},
            "checkpoints_saved": ckpt.saves,
        }
        if resumed is not None:
            extra["resumed_from"] = resumed
        if ctl.history["t"][-1] < model.t and ctl.status != Status.DIVERGED:
            record(last)
        history = ctl.history_object()
        drift = hot_monitor.drift / max(abs(hot_monitor.mean), 1.0)
        run = ctl.run_info(step, model.t, setup, solve_s,
                           float(drift) if not transient and np.isfinite(drift) else None,
                           "batch_mean_drift" if not transient else None, extra)
        status = run.status
        if status in (Status.DIVERGED,) or last["nu_hot"] is None:
            sol = Solution.failed(**common, status=status, reason=run.reason)
            sol.run, sol.history = run, history
            return sol
        averaged = not transient and status == Status.CONVERGED
        if not averaged:
            # the state at the end (no steady span to average over)
            grid.windows.clear()
            grid.reset()
            grid.accumulate()
            grid.close_window()
            nu_hot, nu_cold = float(last["nu_hot"]), float(last["nu_cold"])
        else:
            nu_hot, nu_cold = hot_monitor.mean, cold_monitor.mean
        fields, wall_nu = grid.result()
        run.extra["nu_hot_mls_gradient"] = float(grid.wall_mean(wall_nu["hot"][1]))
        sol = Solution(**common, run=run, nu_hot_mean=float(nu_hot), nu_cold_mean=float(nu_cold),
                       wall_nu=wall_nu, fields=fields)
        sol.history = history
        if averaged:
            self._time_average_uncertainty(sol, grid, scene, hot_monitor, cold_monitor)
        return sol

    @staticmethod
    def _time_average_uncertainty(sol, grid, scene, hot_monitor, cold_monitor) -> None:
        """The expanded uncertainty (k batch-means standard errors, k the 95 % Student-t
        factor of the batches) of every metric: of the wall means from the monitors, of the
        others from their spread over the averaged windows' own fields."""
        from cavitybench.api import compute_metrics
        from cavitybench.numerics.steady import coverage_factor

        per_window = []
        for k in range(len(grid.windows)):
            fields, wall_nu = grid.result(k)
            one = Solution(sol.solver, sol.resolution, sol.unknowns, sol.run, 1.0, 1.0,
                           wall_nu=wall_nu, fields=fields)
            per_window.append(compute_metrics(one, scene.aspect))
        n = len(grid.windows)
        k = coverage_factor(n)
        kind = f"time average: {k:.3g} x batch-means standard error over {n} windows"
        for key in per_window[0]:
            vals = [m[key] for m in per_window]
            if key in ("nu_hot_mean", "nu_cold_mean") or any(v is None for v in vals):
                continue
            sol.uncertainty[key] = float(k * np.std(vals, ddof=1) / np.sqrt(n))
            sol.uncertainty_kind[key] = kind
        for key, mon in (("nu_hot_mean", hot_monitor), ("nu_cold_mean", cold_monitor)):
            sol.uncertainty[key] = k * mon.stderr
            sol.uncertainty_kind[key] = kind


class _OutputGrid:
    """Window averages of the moment-corrected fields on the node grid i/N (walls included).

    The local wall Nu is the moment-corrected -dT/dx at the wall nodes; its wall mean is not
    the reported Nu (the discrete wall exchange), and at Ra = 1e6 on 40^2 its maximum sits in
    the bottom corner. The consistent alternative, the wall exchange itself pair by pair where
    each pair crosses the wall, averaged onto the wall nodes, was tried (commit 6c08642) and is
    worse: exact at conduction, but the Cleary-Monaghan exchange is not consistent on
    disordered particles, so it zig-zags from node to node where particles move slowly (Ra =
    1e3) and spikes above the bottom corner, where particles crowd the wall, at every Ra.
    """

    def __init__(self, model, keep: int = 1):
        from collections import deque

        self.model = model
        self.windows = deque(maxlen=keep)  # the last `keep` window averages
        N = model.N
        self.x = np.linspace(0.0, 1.0, N + 1)
        self.y = np.linspace(0.0, model.aspect, model.ny + 1)
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        self.points = np.column_stack([X.ravel(), Y.ravel()])
        self.shape = X.shape
        self.reset()

    def reset(self):
        self.sums = None
        self.count = 0

    def accumulate(self):
        s = self.model.sample(self.points)
        T, Tx, _ = s["T"]
        u = s["u"][0]
        snap = {"u": u, "v": s["v"][0], "T": T, "p": s["p"][0] - np.mean(s["p"][0]),
                "qx": u * T - Tx, "Tx": Tx}
        if self.sums is None:
            self.sums = {k: np.zeros_like(val) for k, val in snap.items()}
        for k, val in snap.items():
            self.sums[k] += val
        self.count += 1

    def close_window(self):
        if self.count:
            self.windows.append({k: val / self.count for k, val in self.sums.items()})
        self.reset()

    def state(self) -> tuple[dict, dict]:
        """The windows kept and the open window's sums, as (arrays, JSON values)."""
        arrays = {f"w{i}.{k}": val for i, w in enumerate(self.windows) for k, val in w.items()}
        if self.sums is not None:
            arrays.update({f"sum.{k}": val for k, val in self.sums.items()})
        return arrays, {"windows": len(self.windows), "count": self.count,
                        "names": None if self.sums is None else list(self.sums),
                        "window_names": [list(w) for w in self.windows]}

    def restore(self, arrays: dict, state: dict) -> None:
        """Hold again what :meth:`state` returned."""
        self.windows.clear()
        for i, names in enumerate(state["window_names"]):
            self.windows.append({k: arrays[f"w{i}.{k}"] for k in names})
        self.sums = (None if state["names"] is None
                     else {k: np.array(arrays[f"sum.{k}"]) for k in state["names"]})
        self.count = int(state["count"])

    def wall_mean(self, nu):
        from cavitybench.api import trapezoid_weights

        return float(trapezoid_weights(self.y) @ nu) / self.model.aspect

    def result(self, window: int | None = None):
        """Fields and wall Nu: of one stored window, or averaged over all of them."""
        from cavitybench.api import TensorGridFields, streamfunction_from_u

        chosen = list(self.windows) if window is None else [self.windows[window]]
        f = {k: sum(w[k] for w in chosen).reshape(self.shape) / len(chosen)
             for k in chosen[0]}
        Tx = f.pop("Tx")
        f["psi"] = streamfunction_from_u(self.y, f["u"])
        wall_nu = {"hot": (self.y.copy(), -Tx[0].copy()), "cold": (self.y.copy(), -Tx[-1].copy())}
        return TensorGridFields(self.x, self.y, f), wall_nu
