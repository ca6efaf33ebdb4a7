"""Run control of a time march, shared by every marching solver (after py-pde's trackers).

A solver owns its stepping (fixed or adaptive steps, its own integrator) and hands run control
to a :class:`MarchControl`: the blow-up check, the steady-state stop, the end time, the time
budget, progress reports, the history and the final status with its reason. Each check
returns True when the march must stop and leaves the status and the reason in the control, so
a solver's loop reads::

    ctl = MarchControl(scene, progress, max_steps, velocity_limit)
    while ctl.steps_left(step):
        ...one step...
        if ctl.blown_up(u, v, T, step, t) or ctl.steady(is_steady, t, step) \\
                or ctl.out_of_time(step, t) or ctl.at_end(t):
            break
    run = ctl.run_info(...)

Statuses: ``converged`` (steady, or ``t_end`` reached in a transient scene, or the limit cycle
it asks for reached: :attr:`MarchControl.cycle`), ``diverged`` (with
the step, the time and the reason), ``timeout`` (the cooperative budget), ``max_steps``.
"""

from __future__ import annotations

import time

import numpy as np

from cavitybench.api.solver import History, RunInfo, Status
from cavitybench.numerics.steady import blowup_reason


def velocity_scale(ra: float, pr: float) -> float:
    """A priori bound of the velocity magnitude, 0.35 sqrt(Ra Pr) and at least 1: de Vahl
    Davis's v_max is 0.14 to 0.26 sqrt(Ra Pr) for Ra = 1e3 to 1e6, so this bounds it. The
    marching solvers scale their blow-up limit and time step on it."""
    return max(1.0, 0.35 * float(np.sqrt(ra * pr)))


#: History samples between two checks for a limit cycle, at least.
CYCLE_CHECK_MIN = 20

#: The series every history has (:class:`cavitybench.api.solver.History`).
HISTORY_SERIES = ("t", "nu_hot", "nu_cold", "kinetic_energy", "max_div")


class MarchControl:
    """The run control of one march.

    Parameters
    ----------
    scene : Scene
        Its mode, ``t_end`` and history interval.
    progress : Progress
        The run's progress callback and time budget.
    max_steps : int, optional
        Step limit (status ``max_steps`` when reached).
    velocity_limit : float, optional
        |u| + |v| beyond which the march has blown up (marching solvers use 100x their
        a-priori velocity scale); non-finite values always count.
    extra_series : tuple of str
        History series beyond :data:`HISTORY_SERIES`.
    """

    def __init__(self, scene, progress, max_steps: int | None = None,
                 velocity_limit: float = np.inf, extra_series: tuple = ()):
        self.transient = scene.mode == "transient"
        self.t_end = scene.t_end if self.transient else np.inf
        self.progress = progress
        self.deadline = progress.deadline
        self.max_steps = max_steps
        self.velocity_limit = velocity_limit
        self.status, self.reason = Status.MAX_STEPS, f"max_steps = {max_steps} reached"
        self.series = HISTORY_SERIES + tuple(extra_series)
        self.history = {k: [] for k in self.series}
        #: a transient scene that asks for its limit cycle stops once the hot-wall Nu has
        #: settled on one (:mod:`cavitybench.numerics.periodic`); the cycle found, or None
        self.wants_cycle = self.transient and "cycle" in scene.outputs
        self.cycle_tol = scene.cycle_tol
        self.cycle = None
        self._next_cycle_check = CYCLE_CHECK_MIN

    # ------------------------------------------------------------------ the checks
    def stop(self, status: Status, reason: str) -> bool:
        """End the march with ``status`` and ``reason`` (always True)."""
        self.status, self.reason = Status(status), reason
        return True

    def steps_left(self, step: int) -> bool:
        return self.max_steps is None or step < self.max_steps

    def blown_up(self, u, v, T, step: int, t: float) -> bool:
        """Non-finite values or a velocity beyond the limit: status ``diverged``."""
        why = blowup_reason(u, v, T, self.velocity_limit, step, t)
        return self.stop(Status.DIVERGED, why) if why else False

    def diverged(self, reason: str) -> bool:
        """A failure the solver detected itself (a failed solve, a particle past a wall)."""
        return self.stop(Status.DIVERGED, reason)

    def steady(self, is_steady: bool, t: float, step: int | None = None,
               detail: str = "") -> bool:
        """In a steady scene, stop once the solver's steady criterion holds."""
        if not is_steady or self.transient:
            return False
        where = f"t = {t:.6g}" + ("" if step is None else f" (step {step})")
        return self.stop(Status.CONVERGED, f"steady at {where}{detail}")

    def out_of_time(self, step: int | None, t: float) -> bool:
        """The cooperative time budget is spent: status ``timeout``."""
        if self.deadline is None or time.perf_counter() <= self.deadline:
            return False
        where = ("" if step is None else f"step {step}, ") + f"t = {t:.6g}"
        return self.stop(Status.TIMEOUT, f"time budget spent at {where}")

    def at_end(self, t: float, steady: bool = False) -> bool:
        """In a transient scene, stop at ``t_end`` (noting a state already steady), or once
        settled on the limit cycle it asks for."""
        if self.cycle is not None:
            return self.stop(Status.CONVERGED, f"periodic from t = {self.cycle.settled_at:.6g} "
                             f"({self.cycle.settled_cycles} cycles agree)")
        if not self.transient or t < self.t_end - 1e-12:
            return False
        return self.stop(Status.CONVERGED, f"reached t_end = {self.t_end:g}"
                         + (" (steady)" if steady else ""))

    def report(self, t: float, message: str | None = None) -> None:
        """A progress report (the fraction of t_end in a transient scene)."""
        self.progress.update(min(1.0, t / self.t_end) if self.transient else None,
                             message or f"t = {t:.4g}")

    # ------------------------------------------------------------------ results
    def record(self, **values) -> None:
        """One history sample: a value for every series. Where the scene asks for its limit
        cycle, the history is checked for one every so often (each check a pass over the
        history: after every twentieth of it, so their cost stays linear in its length)."""
        for k in self.series:
            self.history[k].append(values[k])
        n = len(self.history["t"])
        if self.wants_cycle and self.cycle is None and n >= self._next_cycle_check:
            self._next_cycle_check = n + max(CYCLE_CHECK_MIN, n // 20)
            from cavitybench.numerics.periodic import limit_cycle

            found = limit_cycle(self.history["t"], self.history["nu_hot"],
                                tol=self.cycle_tol)
            self.cycle = found if found.periodic else None

    def state(self) -> dict:
        """The history so far, as JSON values (:mod:`cavitybench.api.checkpoint`)."""
        return {"history": {k: [float(x) for x in v] for k, v in self.history.items()}}

    def restore(self, state: dict) -> None:
        """Hold again the history :meth:`state` returned."""
        self.history = {k: list(state["history"][k]) for k in self.series}

    def history_object(self) -> History:
        arrays = {k: np.asarray(v, dtype=float) for k, v in self.history.items()}
        return History(**{k: arrays.pop(k) for k in HISTORY_SERIES}, extra=arrays)

    def run_info(self, steps: int, t_final: float, setup_s: float, solve_s: float,
                 residual: float | None = None, residual_kind: str = "",
                 extra: dict | None = None) -> RunInfo:
        return RunInfo(self.status, self.reason, steps=steps, residual=residual,
                       residual_kind=residual_kind, t_final=t_final, setup_s=setup_s,
                       solve_s=solve_s, extra=extra or {})
