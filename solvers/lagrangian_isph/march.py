"""One Lagrangian ISPH run: the march to a batch-means steady state or to t_end, resumable.

:class:`ParticleMarch` holds what a run carries from step to step (the particles, the window
averages on the output grid, both walls' batch-means monitors, the next sample and history
times) so that each part of a step is a method, and all of it goes into a checkpoint and
comes back out bitwise (:meth:`ParticleMarch.save`, :meth:`ParticleMarch.restore`).
:class:`OutputGrid` averages the moment-corrected fields over each window.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

from cavitybench.api import (Solution, Status, TensorGridFields, compute_metrics, rng_state,
                             set_rng_state, streamfunction_from_u, subset, trapezoid_weights)
from cavitybench.numerics.march import MarchControl
from cavitybench.numerics.steady import BatchMeansMonitor, coverage_factor

from .scheme import LagrangianISPH, ParticleEscape, Settings

#: The solver options that are the scheme's :class:`~.scheme.Settings`.
SETTINGS = ("h_ratio", "eta", "kernel_gradient_correction", "dt_safety", "shifting",
            "shift_coefficient", "shift_cap", "shift_floor", "ppe_preconditioner", "ppe_tol",
            "amg_reuse", "lu_reuse", "pressure_mirror", "diffusion_laplacian", "wall_guard",
            "density_invariance")

#: The start's jitter of a repeat after the first, in particle spacings
#: (:meth:`.scheme.LagrangianISPH.jitter`). The first repeat starts on the lattice itself.
REPEAT_JITTER = 1e-6

#: Particle-disorder series recorded in the history beside the standard ones.
DISORDER = ("nn_spread", "nn_min", "volume_drift")


class ParticleMarch:
    """The march of one run (module docstring): make it, :meth:`run` it, take its
    :meth:`solution`."""

    def __init__(self, solver: str, scene, resolution: int, options: dict, progress):
        t0 = time.perf_counter()
        self.model = LagrangianISPH(resolution, scene.ra, scene.pr, scene.horizontal_walls,
                                    Settings(**{k: options[k] for k in SETTINGS}), scene.aspect)
        if progress.repeat > 0:  # repeats sample the realisation noise
            self.model.jitter(np.random.default_rng(progress.seed), REPEAT_JITTER)
        if progress.start is not None:  # a companion, from the run it estimates
            self.model.start_from(progress.start)
        self.grid = OutputGrid(self.model, options["steady_batches"])
        self.setup = time.perf_counter() - t0
        self.common = dict(solver=solver, resolution=resolution, unknowns=int(self.model.n))
        self.scene, self.options = scene, options
        self.ctl = MarchControl(scene, progress, options["max_steps"],
                                100.0 * self.model.velocity_scale(), extra_series=DISORDER)
        self.transient, self.t_end = self.ctl.transient, self.ctl.t_end
        window = options["steady_window"]
        self.hot = BatchMeansMonitor(window, options["steady_batches"], options["steady_floor"])
        self.cold = BatchMeansMonitor(window, options["steady_batches"], options["steady_floor"])
        self.sample_every = window / options["samples_per_window"]
        self.next_sample = self.sample_every
        self.next_history = scene.history_interval
        self.last = {"nu_hot": None, "nu_cold": None}
        self.dt_limits: dict[str, int] = {}
        self.ckpt = progress.checkpoint
        self.step, self.solved_before, self.resumed = 0, 0.0, None
        self.t1 = time.perf_counter()
        self.solve_s = 0.0

    # ---------------------------------------------------------------- the march
    def run(self) -> None:
        """March until the control, the steady criterion or an error ends it; a rerun of a
        run that was stopped resumes from its last saved state."""
        saved = self.ckpt.load()
        if saved is None:
            self.record()
        else:
            self.restore(*saved)
        while self.ctl.steps_left(self.step):
            if self.advance():
                break
        self.ckpt.end_of_march()
        self.solve_s = self.solved_before + time.perf_counter() - self.t1

    def advance(self) -> bool:
        """One time step and what follows it; True when the march is over."""
        model, ctl = self.model, self.ctl
        dt, limiting = model.time_step()
        if self.transient:
            dt = min(dt, self.t_end - model.t)
        self.dt_limits[limiting] = self.dt_limits.get(limiting, 0) + 1
        try:
            self.last = model.step(dt)
        except ParticleEscape as exc:
            return ctl.diverged(f"step {self.step + 1}: {exc}")
        except (FloatingPointError, np.linalg.LinAlgError) as exc:
            # a failed PPE solve, or a singular kernel-gradient correction (particles
            # collapsed onto a line): the run has blown up
            return ctl.diverged(f"step {self.step + 1}, t = {model.t:.6g}: "
                                f"{type(exc).__name__}: {exc}")
        self.step += 1
        t = model.t
        if self.step % 20 == 0 and ctl.blown_up(model.u, model.v, model.T, self.step, t):
            return True
        if self.history_check(t):
            return True
        if ctl.at_end(t) if self.transient else self.steady_check(t, dt):
            return True
        if self.step % 50 == 0 and self.periodic_check(t):
            return True
        if self.ckpt.due():
            self.save()
        return False

    def history_check(self, t: float) -> bool:
        """A history sample when one is due; True when taking it failed (the run diverged)."""
        if t >= self.next_history - 1e-12:
            try:
                self.record()
            except np.linalg.LinAlgError as exc:
                return self.ctl.diverged(f"step {self.step}, t = {t:.6g}: LinAlgError: {exc}")
            self.next_history += self.scene.history_interval
        return False

    def periodic_check(self, t: float) -> bool:
        """Every 50 steps: stop at the time budget (saving the state), report a transient."""
        if self.ctl.out_of_time(self.step, t):
            self.save()  # the retry under a longer budget goes on from here
            return True
        if self.transient:
            self.ctl.report(t)
        return False

    def steady_check(self, t: float, dt: float) -> bool:
        """Sample the output grid, feed both monitors; at the end of a window, True when the
        run is steady or past ``steady_max_time``."""
        if t >= self.next_sample - 1e-12:
            self.grid.accumulate()
            self.next_sample += self.sample_every
        self.cold.add(t, dt, self.last["nu_cold"])
        if not self.hot.add(t, dt, self.last["nu_hot"]):
            return False
        self.grid.close_window()
        drift = (f"drift of the mean Nu_hot {self.hot.drift:.2e}, its standard "
                 f"error {self.hot.drift_error:.2e}")
        if self.ctl.steady(self.hot.is_steady, t, self.step, f": {drift}"):
            return True
        if t >= self.options["steady_max_time"] - 1e-12:
            return self.ctl.stop(Status.NOT_STEADY, f"not steady by t = {t:.6g}: {drift}")
        self.ctl.report(t, f"t = {t:.4g}, Nu = {self.hot.means[-1]:.5g}")
        return False

    def record(self) -> None:
        """One history sample: the last step's wall Nu and the diagnostics."""
        d = self.model.diagnostics()
        self.ctl.record(t=self.model.t,
                        **{k: np.nan if self.last[k] is None else float(self.last[k])
                           for k in ("nu_hot", "nu_cold")},
                        **{k: d[k] for k in ("kinetic_energy", "max_div") + DISORDER})

    # ---------------------------------------------------------------- checkpoints
    def save(self) -> None:
        m_arrays, m_state = self.model.state()
        g_arrays, g_state = self.grid.state()
        arrays = {**{f"model.{k}": v for k, v in m_arrays.items()},
                  **{f"grid.{k}": v for k, v in g_arrays.items()}}
        self.ckpt.save(arrays, {
            "model": m_state, "grid": g_state, "ctl": self.ctl.state(),
            "hot": self.hot.state(), "cold": self.cold.state(), "step": self.step,
            "next_sample": self.next_sample, "next_history": self.next_history,
            "last": {k: None if v is None else float(v) for k, v in self.last.items()},
            "dt_limits": self.dt_limits,
            "solve_s": self.solved_before + time.perf_counter() - self.t1,
            "rng": rng_state()})

    def restore(self, arrays: dict, state: dict) -> None:
        self.model.restore(subset(arrays, "model."), state["model"])
        self.grid.restore(subset(arrays, "grid."), state["grid"])
        self.ctl.restore(state["ctl"])
        self.hot.restore(state["hot"])
        self.cold.restore(state["cold"])
        self.step, self.next_sample, self.next_history = \
            state["step"], state["next_sample"], state["next_history"]
        self.last, self.dt_limits = state["last"], state["dt_limits"]
        self.solved_before = state["solve_s"]
        set_rng_state(state["rng"])  # last: the preconditioner's rebuild drew from it
        self.resumed = {"step": self.step, "t": self.model.t}

    # ---------------------------------------------------------------- the result
    def extra(self) -> dict:
        """What the row keeps of the march besides the metrics."""
        model, hot, cold, tm = self.model, self.hot, self.cold, self.model.timings
        extra = {
            "n_particles": model.n,
            "wall_reflections": model.wall_reflections,
            "dt_limiting_steps": self.dt_limits,
            "cost_us_per_particle_step": tm.per_particle_step_us(model.n),
            "ppe_iterations_per_step": tm.ppe_iterations / max(tm.steps, 1),
            "preconditioner_setups": tm.preconditioner_setups,
            "window_means_nu_hot": hot.means[-2 * hot.batches:],
            "window_means_nu_cold": cold.means[-2 * cold.batches:],
            "drift_nu_hot": hot.drift if np.isfinite(hot.drift) else None,
            "drift_error_nu_hot": hot.drift_error,
            "final_disorder": {k: self.ctl.history[k][-1] for k in DISORDER},
            "checkpoints_saved": self.ckpt.saves,
        }
        if self.resumed is not None:
            extra["resumed_from"] = self.resumed
        return extra

    def solution(self) -> Solution:
        """The run's Solution: averaged over the steady span's windows when the run is
        steady, else the state at its end."""
        ctl, grid, last = self.ctl, self.grid, self.last
        extra = self.extra()
        if ctl.history["t"][-1] < self.model.t and ctl.status != Status.DIVERGED:
            self.record()
        history = ctl.history_object()
        drift = self.hot.drift / max(abs(self.hot.mean), 1.0)
        steady = not self.transient
        run = ctl.run_info(self.step, self.model.t, self.setup, self.solve_s,
                           float(drift) if steady and np.isfinite(drift) else None,
                           "batch_mean_drift" if steady else None, extra)
        if run.status == Status.DIVERGED or last["nu_hot"] is None:
            sol = Solution.failed(**self.common, status=run.status, reason=run.reason)
            sol.run, sol.history = run, history
            return sol
        averaged = steady and run.status == Status.CONVERGED
        if averaged:
            nu_hot, nu_cold = self.hot.mean, self.cold.mean
        else:
            # the state at the end (no steady span to average over)
            grid.windows.clear()
            grid.reset()
            grid.accumulate()
            grid.close_window()
            nu_hot, nu_cold = float(last["nu_hot"]), float(last["nu_cold"])
        fields, wall_nu = grid.result()
        run.extra["nu_hot_mls_gradient"] = float(grid.wall_mean(wall_nu["hot"][1]))
        sol = Solution(**self.common, run=run, nu_hot_mean=float(nu_hot),
                       nu_cold_mean=float(nu_cold), wall_nu=wall_nu, fields=fields)
        sol.history = history
        if averaged:
            self.time_average_uncertainty(sol)
        return sol

    def time_average_uncertainty(self, sol: Solution) -> None:
        """The expanded uncertainty (k batch-means standard errors, k the 95 % Student-t
        factor of the batches) of every metric: of the wall means from the monitors, of the
        others from their spread over the averaged windows' own fields."""
        grid = self.grid
        per_window = []
        for k in range(len(grid.windows)):
            fields, wall_nu = grid.result(k)
            one = Solution(sol.solver, sol.resolution, sol.unknowns, sol.run, 1.0, 1.0,
                           wall_nu=wall_nu, fields=fields)
            per_window.append(compute_metrics(one, self.scene.aspect))
        n = len(grid.windows)
        k = coverage_factor(n)
        kind = f"time average: {k:.3g} x batch-means standard error over {n} windows"
        for key in per_window[0]:
            vals = [m[key] for m in per_window]
            if key in ("nu_hot_mean", "nu_cold_mean") or any(v is None for v in vals):
                continue
            sol.uncertainty[key] = float(k * np.std(vals, ddof=1) / np.sqrt(n))
            sol.uncertainty_kind[key] = kind
            sol.uncertainty_dof[key] = n - 1
        for key, mon in (("nu_hot_mean", self.hot), ("nu_cold_mean", self.cold)):
            sol.uncertainty[key] = k * mon.stderr
            sol.uncertainty_kind[key] = kind
            sol.uncertainty_dof[key] = mon.batches - 1


class OutputGrid:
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
        return float(trapezoid_weights(self.y) @ nu) / self.model.aspect

    def result(self, window: int | None = None):
        """Fields and wall Nu: of one stored window, or averaged over all of them."""
        chosen = list(self.windows) if window is None else [self.windows[window]]
        f = {k: sum(w[k] for w in chosen).reshape(self.shape) / len(chosen)
             for k in chosen[0]}
        Tx = f.pop("Tx")
        f["psi"] = streamfunction_from_u(self.y, f["u"])
        wall_nu = {"hot": (self.y.copy(), -Tx[0].copy()), "cold": (self.y.copy(), -Tx[-1].copy())}
        return TensorGridFields(self.x, self.y, f), wall_nu
