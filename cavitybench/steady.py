"""The one steady-state criterion shared by every time-marching solver.

A run is steady when, over a window of dimensionless time ``window``, the relative change per
unit time of the velocity and the temperature (max norm) and of the hot-wall mean Nusselt number
are all below the scene's ``steady_tol``::

    r_u  = ||u(t) - u(t - w)||_inf / (w * max(||u(t)||_inf, 1))
    r_T  = ||T(t) - T(t - w)||_inf / (w * max(||T(t)||_inf, 1))
    r_Nu = |Nu(t) - Nu(t - w)|     / (w * max(|Nu(t)|, 1))
    steady  <=>  max(r_u, r_T, r_Nu) < steady_tol

The floor 1 in the scales (the velocity unit alpha/L, the temperature difference, conduction's
Nu) keeps the measure meaningful for a fluid at rest (Ra = 0). Using one criterion for all
solvers makes their costs to steady state comparable like for like. Solvers that iterate
(Newton) report their final residual instead.
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: Window of dimensionless time over which the change is measured.
DEFAULT_WINDOW = 0.02


class SteadyStateMonitor:
    """Feed snapshots with :meth:`update`; :attr:`rate` is the current measure.

    Parameters
    ----------
    tol : float
        The scene's ``steady_tol``.
    window : float
        Length of the comparison window in dimensionless time.
    """

    def __init__(self, tol: float, window: float = DEFAULT_WINDOW):
        self.tol = float(tol)
        self.window = float(window)
        self._snapshots: deque = deque()
        self.rate = np.inf
        self.components = {"u": np.inf, "T": np.inf, "nu": np.inf}

    def update(self, t: float, u: np.ndarray, T: np.ndarray, nu_hot: float) -> bool:
        """Record a snapshot at time ``t``; return True once the state is steady.

        ``u`` holds all velocity components (any shape); copies are kept.
        """
        u = np.array(u, dtype=float, copy=True)
        T = np.array(T, dtype=float, copy=True)
        snaps = self._snapshots
        snaps.append((float(t), u, T, float(nu_hot)))
        # The reference snapshot is the latest one at least `window` before t.
        ref = None
        while snaps and snaps[0][0] <= t - self.window:
            ref = snaps.popleft()
        if ref is None:
            return False
        snaps.appendleft(ref)  # keep it: the next update may still need it
        t0, u0, T0, nu0 = ref
        w = t - t0
        self.components = {
            "u": np.max(np.abs(u - u0), initial=0.0) / (w * max(np.max(np.abs(u), initial=0.0), 1.0)),
            "T": np.max(np.abs(T - T0), initial=0.0) / (w * max(np.max(np.abs(T), initial=0.0), 1.0)),
            "nu": abs(nu_hot - nu0) / (w * max(abs(nu_hot), 1.0)),
        }
        self.rate = float(max(self.components.values()))
        return self.is_steady

    @property
    def is_steady(self) -> bool:
        return bool(np.isfinite(self.rate) and self.rate < self.tol)


class WindowMeanMonitor:
    """Steady state under noise: consecutive window means of a quantity agree.

    Time is cut into windows [k w, (k + 1) w); the time-weighted mean and standard deviation of
    the monitored quantity (the hot-wall mean Nusselt number) are formed over each. The run is
    steady once two consecutive window means differ by less than ``tol`` relative::

        |m_k - m_{k-1}| < tol * max(|m_k|, 1)

    Particle methods carry step-to-step noise that makes the pointwise criterion of
    :class:`SteadyStateMonitor` unreachable; the window mean filters it (Lagrangian ISPH:
    window 0.05, tol 1e-3).

    Parameters
    ----------
    window : float
        Window length in dimensionless time.
    tol : float
        Relative change between consecutive window means.
    """

    def __init__(self, window: float = 0.05, tol: float = 1e-3):
        self.window = float(window)
        self.tol = float(tol)
        self.means: list[float] = []
        self.stds: list[float] = []
        self._k = 0
        self._sum = self._sum2 = self._weight = 0.0

    def add(self, t: float, dt: float, value: float) -> bool:
        """Add the value held over the step (t - dt, t]; True when a window closed here."""
        self._sum += dt * value
        self._sum2 += dt * value * value
        self._weight += dt
        if t < (self._k + 1) * self.window - 1e-12 * self.window:
            return False
        mean = self._sum / self._weight
        var = max(self._sum2 / self._weight - mean * mean, 0.0)
        self.means.append(mean)
        self.stds.append(float(np.sqrt(var)))
        self._k = int(np.floor(t / self.window + 1e-9))
        self._sum = self._sum2 = self._weight = 0.0
        return True

    @property
    def change(self) -> float:
        """Relative change between the last two window means (inf before two windows)."""
        if len(self.means) < 2:
            return np.inf
        a, b = self.means[-2], self.means[-1]
        return abs(b - a) / max(abs(b), 1.0)

    @property
    def is_steady(self) -> bool:
        return bool(np.isfinite(self.change) and self.change < self.tol)


def blowup_reason(u, v, T, velocity_limit: float, step: int, t: float) -> str | None:
    """Why a march has blown up, or None: non-finite values, or |u| + |v| (max norms) beyond
    ``velocity_limit`` (marching solvers set it at 100x their a-priori velocity scale, far above
    any physical velocity: a time step above the stability limit)."""
    umax = float(np.max(np.abs(u)) + np.max(np.abs(v)))
    if not (np.isfinite(umax) and np.all(np.isfinite(T))):
        return f"non-finite values at step {step}, t = {t:.6g}"
    if umax > velocity_limit:
        return (f"velocity {umax:.3g} beyond 100x the a-priori scale at step {step}, "
                f"t = {t:.6g} (time step above the stability limit)")
    return None
