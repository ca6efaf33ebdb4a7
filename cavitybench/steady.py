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
