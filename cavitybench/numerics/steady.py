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

    def state(self) -> tuple[dict, dict]:
        """The snapshots kept and the last measure, as (arrays, JSON values)
        (:mod:`cavitybench.api.checkpoint`)."""
        arrays = {}
        for i, (_, u, T, _) in enumerate(self._snapshots):
            arrays[f"{i}.u"], arrays[f"{i}.T"] = u, T
        return arrays, {"snapshots": [[t, nu] for t, _, _, nu in self._snapshots],
                        "rate": self.rate, "components": {k: float(v) for k, v in
                                                          self.components.items()}}

    def restore(self, arrays: dict, state: dict) -> None:
        """Hold again what :meth:`state` returned."""
        self._snapshots = deque((float(t), np.array(arrays[f"{i}.u"]),
                                 np.array(arrays[f"{i}.T"]), float(nu))
                                for i, (t, nu) in enumerate(state["snapshots"]))
        self.rate = float(state["rate"])
        self.components = dict(state["components"])


def coverage_factor(samples: int) -> float:
    """The two-sided 95 % Student-t factor for a standard error from ``samples`` values
    (``samples - 1`` degrees of freedom): 12.7 for 2, 3.18 for 4, 2.09 for 20."""
    from scipy.stats import t  # SciPy loads on first use (start-up: tests/test_startup.py)

    return float(t.ppf(0.975, samples - 1))


class BatchMeansMonitor:
    """Steady state of a noisy signal, by batch means.

    Time is cut into windows (batches) [k w, (k + 1) w); the time-weighted mean of the
    monitored quantity over a window is one batch mean m_k. Over the last 2K windows, with A
    and B the means of the first and of the last K batch means and s_A, s_B their standard
    errors from the spread of the batch means, s = std(m, ddof=1) / sqrt(K) (the batch-means
    estimate of the standard error of a time average: Flyvbjerg & Petersen 1989, valid for
    batches longer than the correlation time of the noise), the drift of the running mean is
    |B - A|. Were the signal stationary, its standard error would be sqrt(s_A^2 + s_B^2), with
    s_A = s_B; it is estimated as sqrt(2) s_B, from the later half alone, because a transient
    in the earlier half inflates s_A and with it the error it is tested against: with
    sqrt(s_A^2 + s_B^2), Lagrangian ISPH at Pr = 2, Ra = 3e4 stopped at the earliest possible
    window (drift 0.252 against an error 0.265 made of the first half's transient, while the
    second half's batch means agreed to 1e-3). The run is steady once, after at least 2K
    windows, the drift is below its standard error (or below ``floor`` |B|: a signal without
    noise is steady once its drift is negligible):

        |B - A| <= max(sqrt(2) s_B, floor * max(|B|, 1))

    A trend inflates s_B as well as the drift, but the drift by more (a linear trend of a per
    window gives |B - A| = K a against about 0.9 a for K = 4), so a drifting signal is never
    steady; identical runs stop at identical windows. The result is B with standard error s_B.

    Particle methods carry step-to-step noise that makes the pointwise criterion of
    :class:`SteadyStateMonitor` unreachable; Lagrangian ISPH uses this one.

    Parameters
    ----------
    window : float
        Window (batch) length in dimensionless time.
    batches : int
        K, batch means in each half of the compared span (at least 2).
    floor : float
        Relative drift that counts as none.
    """

    def __init__(self, window: float = 0.025, batches: int = 4, floor: float = 1e-5):
        if batches < 2:
            raise ValueError("at least two batches per half are needed for a standard error")
        self.window = float(window)
        self.batches = int(batches)
        self.floor = float(floor)
        self.means: list[float] = []
        self._k = 0
        self._sum = self._weight = 0.0

    def state(self) -> dict:
        """What the monitor holds, as JSON values (:mod:`cavitybench.api.checkpoint`)."""
        return {"means": [float(m) for m in self.means], "k": self._k, "sum": self._sum,
                "weight": self._weight}

    def restore(self, state: dict) -> None:
        """Hold again what :meth:`state` returned."""
        self.means = [float(m) for m in state["means"]]
        self._k = int(state["k"])
        self._sum, self._weight = float(state["sum"]), float(state["weight"])

    def add(self, t: float, dt: float, value: float) -> bool:
        """Add the value held over the step (t - dt, t]; True when a window closed here."""
        self._sum += dt * value
        self._weight += dt
        if t < (self._k + 1) * self.window - 1e-12 * self.window:
            return False
        self.means.append(self._sum / self._weight)
        self._k = int(np.floor(t / self.window + 1e-9))
        self._sum = self._weight = 0.0
        return True

    def _halves(self):
        K = self.batches
        m = np.asarray(self.means[-2 * K:], dtype=float)
        return m[:K], m[K:]

    @property
    def mean(self) -> float:
        """B: the mean of the last K batch means (nan before K windows)."""
        if len(self.means) < self.batches:
            return float("nan")
        return float(np.mean(self.means[-self.batches:]))

    @property
    def stderr(self) -> float:
        """s_B: the batch-means standard error of :attr:`mean` (nan before K windows)."""
        if len(self.means) < self.batches:
            return float("nan")
        return float(np.std(self.means[-self.batches:], ddof=1) / np.sqrt(self.batches))

    @property
    def drift(self) -> float:
        """|B - A| (inf before 2K windows)."""
        if len(self.means) < 2 * self.batches:
            return np.inf
        a, b = self._halves()
        return float(abs(b.mean() - a.mean()))

    @property
    def drift_error(self) -> float:
        """The standard error of the drift, sqrt(2) s_B (nan before 2K windows)."""
        if len(self.means) < 2 * self.batches:
            return float("nan")
        _, b = self._halves()
        return float(np.sqrt(2.0 / self.batches) * np.std(b, ddof=1))

    @property
    def is_steady(self) -> bool:
        if len(self.means) < 2 * self.batches:
            return False
        return bool(self.drift <= max(self.drift_error, self.floor * max(abs(self.mean), 1.0)))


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
