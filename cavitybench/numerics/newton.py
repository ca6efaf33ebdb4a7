"""Damped Newton iteration and continuation in Ra, shared by the Newton-based solvers.

Solvers provide the residual and a function that returns the Newton update (they own their
Jacobians and linear solvers); the iteration, its backtracking, its convergence test and the
continuation schedule with step halving live here once.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from cavitybench.api.options import PERFORMANCE, OptionSpec
from cavitybench.base.errors import BudgetExpired, NewtonFailure
from cavitybench.numerics.memory import release_freed_memory
from cavitybench.numerics.sparse_lu import factorise_ordered

__all__ = ["BudgetExpired", "NewtonFailure", "NewtonResult", "newton_solve", "continuation",
           "NEWTON_TOL", "MAX_NEWTON", "CONTINUATION_FACTOR", "CONTINUATION_START", "STAGE_TOL"]

# The options of every Newton solver with continuation, declared once (a solver lists those it
# uses in its ``options``; tuning them never moves the converged answer beyond newton_tol).
NEWTON_TOL = OptionSpec("newton_tol", 1e-10, "relative Newton tolerance (update and residual)",
                        minimum=1e-14, maximum=1e-3)
MAX_NEWTON = OptionSpec("max_newton", 25, "Newton iterations per continuation stage",
                        minimum=1, maximum=200)
CONTINUATION_FACTOR = OptionSpec("continuation_factor", 10.0, "Ra ratio between "
                                 "continuation stages", minimum=1.05, maximum=1e4,
                                 role=PERFORMANCE, invariance_tol=1e-8, probe=(3.0,))
# Newton converges from the conduction state up to Ra = 1e4, so starting there saves a
# continuation stage; a failing first stage falls back towards 1e3.
CONTINUATION_START = OptionSpec("continuation_start", 1e4, "first Ra of the continuation "
                                "(solved from the conduction state)", minimum=1.0, maximum=1e8,
                                role=PERFORMANCE, invariance_tol=1e-8, probe=(1e3,))
STAGE_TOL = OptionSpec("stage_tol", 1e-3, "relative Newton tolerance of the intermediate "
                       "continuation stages (only starting points for the next stage)",
                       minimum=1e-14, maximum=0.1, role=PERFORMANCE, invariance_tol=1e-8,
                       probe=(1e-8,))


@dataclass
class NewtonResult:
    x: np.ndarray
    iterations: int
    residual: float
    history: list = field(default_factory=list)


def newton_solve(residual: Callable[[np.ndarray], np.ndarray],
                 update: Callable[[np.ndarray, np.ndarray], np.ndarray], x0: np.ndarray,
                 tol: float = 1e-10, max_iter: int = 25,
                 deadline: float | None = None,
                 residual_tol: float | None = None) -> NewtonResult:
    """Solve residual(x) = 0 by Newton steps x <- x - lam dx, dx = update(x, residual(x)).

    lam is halved (down to 1/16) until the max-norm of the residual decreases. Converged when
    the update is below ``tol`` max(|x|, 1) and the residual below ``residual_tol`` (default
    ``tol``) max(r0, 1) (max norms, r0 the initial residual). Raises NewtonFailure on a
    non-finite step or residual, on growth by 1e3 after six iterations or after ``max_iter``
    iterations, and BudgetExpired past ``deadline`` (``time.perf_counter()`` seconds).
    """
    rtol = tol if residual_tol is None else residual_tol
    x = np.array(x0, dtype=float, copy=True)
    F = residual(x)
    r0 = r = float(np.max(np.abs(F)))
    history = [r]
    for it in range(1, max_iter + 1):
        if deadline is not None and time.perf_counter() > deadline:
            raise BudgetExpired(f"time budget spent at Newton iteration {it}")
        dx = update(x, F)
        if not np.all(np.isfinite(dx)):
            raise NewtonFailure("non-finite Newton step")
        lam = 1.0
        while True:
            x_new = x - lam * dx
            F_new = residual(x_new)
            r_new = float(np.max(np.abs(F_new)))
            if np.isfinite(r_new) and (r_new < r or lam < 1.0 / 16 or r < 1e-13):
                break
            lam /= 2
        if not np.isfinite(r_new):
            raise NewtonFailure("non-finite residual")
        x, F, r = x_new, F_new, r_new
        history.append(r)
        step = lam * float(np.max(np.abs(dx)))
        if step <= tol * max(float(np.max(np.abs(x))), 1.0) and r <= rtol * max(r0, 1.0):
            return NewtonResult(x, it, r, history)
        if it >= 6 and r > 1e3 * r0:
            raise NewtonFailure(f"Newton diverging (residual {r:.3e})")
    raise NewtonFailure(f"no convergence in {max_iter} Newton iterations (residual {r:.3e})")


def _gmres(A, b, precondition, rtol: float, restart: int, cycles: int):
    """Left-preconditioned GMRES (SciPy) from zero: (x, converged, inner iterations).

    ``precondition(v)`` applies the preconditioner. SciPy ends a cycle on the preconditioned
    residual and checks the true one ``rtol |b|`` only then, so ``cycles`` > 1 lets a cycle
    that stopped just short be finished.
    """
    # SciPy loads on first use (start-up: tests/test_startup.py)
    import scipy.sparse.linalg as spla

    count = [0]

    def cb(_):
        count[0] += 1
    M = spla.LinearOperator(A.shape, precondition)
    x, info = spla.gmres(A, b, M=M, rtol=rtol, atol=0.0, restart=restart, maxiter=cycles,
                         callback=cb, callback_type="pr_norm")
    return x, bool(info == 0 and np.all(np.isfinite(x))), count[0]


class ReusedFactorisation:
    """Newton's linear solves J dx = r with an LU reused as the preconditioner of GMRES.

    The sparse LU dominates a Newton step of the monolithic solvers. Near convergence the
    Jacobian moves little between iterations, so the last factors precondition GMRES on the
    current Jacobian well (a few iterations); earlier in a stage, or at another value of the
    continuation parameter (``key``), they do not, and a failed GMRES costs more than it
    saves. The rule: reuse when the factors belong to the same ``key`` and the last update was
    below ``reuse_below`` relative to the iterate (2-norms); otherwise, or when GMRES does not
    reach ``rtol`` within two cycles of ``max_its`` iterations, factorise the current Jacobian.
    (Two cycles, because a cycle ends on the preconditioned residual and can leave the true one
    just above ``rtol``: measured on the FEM continuation to Ra = 1e6 at 29^2, one cycle
    failed once after 8 iterations and cost a factorisation, 13 against 12.)

    ``factorise(A)`` returns an object with ``solve(b)``: SuperLU with its COLAMD ordering by
    default; a solver with a better ordering passes its own (the FEM: the matrix already in
    nested-dissection order, :class:`cavitybench.numerics.sparse_lu.SymmetricOrderLU`). A fresh
    solve whose residual is above ``fresh_rtol`` |b| (a poor pivot of a threshold-free
    factorisation) is refined by GMRES on its own factors; if that fails, A is factorised
    again by SuperLU with COLAMD and partial pivoting.

    Attributes ``factorisations``, ``reused`` and ``gmres_iterations`` count the work.
    """

    def __init__(self, rtol: float = 1e-10, max_its: int = 12, reuse_below: float = 1e-2,
                 factorise: Callable | None = None, fresh_rtol: float = 1e-6):
        self.rtol, self.max_its, self.reuse_below = rtol, max_its, reuse_below
        self.factorise = _superlu if factorise is None else factorise
        self.fresh_rtol = fresh_rtol
        self.lu, self.key, self.last_update = None, None, math.inf
        self.factorisations = self.reused = self.gmres_iterations = 0

    def counters(self) -> dict:
        return {"factorisations": self.factorisations, "reused": self.reused,
                "gmres_iterations": self.gmres_iterations}

    def solve(self, A, b: np.ndarray, key, iterate_norm: float) -> np.ndarray:
        """x with A x = b (A in CSC); ``iterate_norm`` is |x_k| for the relative update."""
        x = None
        if (self.lu is not None and self.key == key
                and self.last_update < self.reuse_below):
            xg, ok, its = _gmres(A, b, self.lu.solve, self.rtol, self.max_its, cycles=2)
            self.gmres_iterations += its
            if ok:
                self.reused += 1
                x = xg
        if x is None:
            x = self._fresh(A, b, key)
        self.last_update = float(np.linalg.norm(x)) / max(iterate_norm, 1e-300)
        return x

    def release(self) -> None:
        """Free the factors (the largest arrays of a Newton solver) once the solve is done,
        before the post-processing allocates its own."""
        self.lu, self.key = None, None
        release_freed_memory()

    def _fresh(self, A, b, key):
        self.lu = None  # free the old factors before the new ones exist (peak memory)
        release_freed_memory()  # and what the heap kept of them and of the steps since
        self.lu, self.key = self.factorise(A), key
        self.factorisations += 1
        x = self.lu.solve(b)
        b_norm = float(np.linalg.norm(b))
        if float(np.linalg.norm(b - A @ x)) <= self.fresh_rtol * b_norm:
            return x
        xg, ok, its = _gmres(A, b, self.lu.solve, self.rtol, self.max_its, cycles=2)
        self.gmres_iterations += its
        if ok:
            return xg
        self.lu = None
        self.lu = _superlu(A)
        self.factorisations += 1
        return self.lu.solve(b)


def _superlu(A):
    # SciPy loads on first use (start-up: tests/test_startup.py)
    import scipy.sparse.linalg as spla

    return spla.splu(A)  # SuperLU, default COLAMD ordering, partial pivoting


class ApproximateFactorisation:
    """Newton's linear solves J dx = r by GMRES, preconditioned with the LU of a sparser
    approximation of J.

    Where the exact LU fills badly (the wide SPH stencils of the grid-ISPH Jacobian: at 81^2
    44M nonzeros in L + U, ~10 s a factorisation), the LU of a compact-stencil approximation
    costs an order of magnitude less and still preconditions well: the idea of the low-order
    preconditioners of spectral methods (Orszag 1980, J. Comput. Phys. 37, 70-92; Deville &
    Mund 1985, J. Comput. Phys. 60, 517-533). ``approximate(A)`` returns the matrix to
    factorise. The factors are kept across
    Newton iterations and continuation stages while GMRES converges in at most
    ``refresh_above`` iterations; after a solve that took more, the next one factorises the
    current approximation; a GMRES that fails factorises at once and retries, and a second
    failure raises :class:`NewtonFailure`.

    GMRES (restarted every ``restart`` iterations, at most three cycles) stops on the true
    residual ``rtol |b|``: its inner test is on the preconditioned residual, and one cycle can
    end there with the true residual still above ``rtol``. With ``forcing`` the tolerance is
    Eisenstat & Walker's (1996, SIAM J. Sci. Comput. 17, 16-32) choice 2, eta_k =
    0.9 (|b_k| / |b_{k-1}|)^2 with their safeguard, between ``rtol`` and 0.1: loose while
    Newton is far from the root (successive right-hand sides are Newton residuals), tight as
    it converges, so the final iterates are those of exact Newton to ``rtol``.

    ``ordering``, a permutation of the unknowns, replaces SuperLU's COLAMD column ordering:
    the factors are then of the symmetrically permuted matrix, with SuperLU in symmetric mode
    (diagonal pivots preferred, threshold 0.01). A geometric nested dissection suits a compact
    stencil on a grid (:func:`cavitybench.numerics.sparse_lu.grid_nested_dissection`).

    Attributes ``factorisations``, ``reused`` and ``gmres_iterations`` count the work, as in
    :class:`ReusedFactorisation`, whose ``solve`` signature this shares.
    """

    def __init__(self, approximate: Callable, rtol: float = 1e-10, restart: int = 100,
                 refresh_above: int = 30, forcing: bool = False,
                 ordering: np.ndarray | None = None):
        self.approximate, self.rtol, self.ordering = approximate, rtol, ordering
        self.restart, self.refresh_above, self.forcing = restart, refresh_above, forcing
        self._apply, self.stale = None, True  # the preconditioner: solve with the factors
        self._b_norm, self._eta = None, 0.1
        self.factorisations = self.reused = self.gmres_iterations = 0

    def counters(self) -> dict:
        return {"factorisations": self.factorisations, "reused": self.reused,
                "gmres_iterations": self.gmres_iterations}

    def _factorise(self, A):
        # SciPy loads on first use (start-up: tests/test_startup.py)
        import scipy.sparse.linalg as spla

        self._apply = None  # free the old factors first: they are the peak memory
        B = self.approximate(A)
        if self.ordering is None:
            self._apply = spla.splu(B.tocsc()).solve  # SuperLU, default COLAMD
        else:
            self._apply = factorise_ordered(B, self.ordering, pivot_threshold=0.01)
        self.factorisations += 1
        self.stale = False

    def solve(self, A, b: np.ndarray, key=None, iterate_norm: float | None = None) -> np.ndarray:
        """x with A x = b; ``key`` and ``iterate_norm`` are accepted and unused (the
        approximate factors serve every stage)."""
        rtol = self._tolerance(float(np.linalg.norm(b)))
        fresh = self.stale or self._apply is None
        if fresh:
            self._factorise(A)
        x, ok, its = _gmres(A, b, self._apply, rtol, self.restart, cycles=3)
        self.gmres_iterations += its
        if not ok and not fresh:  # the kept factors no longer serve: refresh them, retry
            fresh = True
            self._factorise(A)
            x, ok, its = _gmres(A, b, self._apply, rtol, self.restart, cycles=3)
            self.gmres_iterations += its
        if not ok:
            raise NewtonFailure(f"GMRES did not reach rtol {rtol:.0e} with fresh "
                                f"approximate factors")
        self.reused += not fresh
        self.stale = its > self.refresh_above
        return x

    def _tolerance(self, b_norm: float) -> float:
        """The relative GMRES tolerance of this solve (Eisenstat-Walker choice 2)."""
        if not self.forcing:
            return self.rtol
        prev, self._b_norm = self._b_norm, b_norm
        if prev is None or prev == 0.0 or b_norm >= prev:
            eta = 0.1  # first solve, or a new continuation stage (the residual jumped)
        else:
            eta = 0.9 * (b_norm / prev) ** 2
            guard = 0.9 * self._eta ** 2
            if guard > 0.1:
                eta = max(eta, guard)
        self._eta = min(0.1, max(eta, self.rtol))
        return self._eta


def ra_schedule(ra: float, factor: float, start: float = 1e3) -> list[float]:
    """Ra values from ``start`` up to ``ra``, geometric with ratio at most ``factor``."""
    if ra <= start:
        return [ra]
    steps = max(1, math.ceil(math.log(ra / start) / math.log(factor) - 1e-9))
    return [float(v) for v in start * (ra / start) ** (np.arange(steps + 1) / steps)]


def continuation(solve_at: Callable[[float, Any], Any], ra: float, factor: float,
                 start: float = 1e3, min_ratio: float = 1.02,
                 on_stage: Callable[[float], None] | None = None,
                 first_floor: float | None = None,
                 hard_stage: int = 8) -> tuple[Any, list[float]]:
    """Continuation in Ra: ``state = solve_at(r, previous_state)`` along :func:`ra_schedule`.

    A stage that raises NewtonFailure is retried half-way (in log Ra) from the last converged
    stage, and the rest of the schedule is replanned with that halved step: a jump that failed
    once is not tried again from the same state (at high Ra a failed stage costs up to
    ``max_newton`` factorisations). Once the step ratio falls below ``min_ratio`` the
    continuation has stalled. ``solve_at`` gets ``None`` as the previous state at the first
    stage. If the first stage fails and ``first_floor`` is given, the first stage is retried
    half-way (in log Ra) between ``first_floor`` and it (a bolder ``start`` with a safe
    fallback).

    ``solve_at`` returns the new state, or the :class:`NewtonResult` whose ``x`` is the state:
    then a stage that took more than ``hard_stage`` Newton iterations halves (in log Ra) the
    steps after it, before the next one fails: Newton's contraction worsens as the step
    leaves its basin (the iteration-count steplength control of den Heijer & Rheinboldt
    1981, SIAM J. Numer. Anal. 18, 925-948, in its simplest form). Steps never grow again.

    Returns
    -------
    state, stages : the final state and the Ra values solved.
    """
    todo = ra_schedule(ra, factor, start)
    state, prev, stages = None, None, []
    while todo:
        r = todo[0]
        try:
            new = solve_at(r, state)
        except NewtonFailure as exc:  # BudgetExpired is no NewtonFailure: it passes through
            if prev is None:
                if first_floor is not None and r / first_floor >= min_ratio:
                    todo.insert(0, math.sqrt(r * first_floor))
                    continue
                raise NewtonFailure(f"{exc} at Ra = {r:.4g}") from None
            ratio = math.sqrt(r / prev)
            if ratio < min_ratio:
                raise NewtonFailure(f"continuation stall at Ra = {prev:.4g}: {exc}") from None
            todo = ra_schedule(ra, ratio, prev)[1:]
            continue
        iterations = None
        if isinstance(new, NewtonResult):
            new, iterations = new.x, new.iterations
        state, prev = new, r
        stages.append(r)
        todo.pop(0)
        if on_stage is not None:
            on_stage(r)
        if iterations is not None and iterations > hard_stage and todo:
            ratio = math.sqrt(todo[0] / r)
            if ratio >= min_ratio:
                todo = ra_schedule(ra, ratio, r)[1:]
    return state, stages
