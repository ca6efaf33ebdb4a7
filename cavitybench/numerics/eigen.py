"""Rightmost eigenvalues of a linearised steady state, B dv/dt = J v: shift-invert Arnoldi,
shared by the solvers that compute them (spectral, FEM).

Eigenvalues near a shift sigma come from ARPACK (scipy's ``eigs``) on the shift-inverted
operator (J - sigma B)^-1 B, whose largest eigenvalues mu give lambda = sigma + 1 / mu; the
complex LU of J - sigma B (dense LAPACK or sparse SuperLU) is formed once per shift and is the
operator's inverse. A singular B (the zero rows of algebraic constraints: the pressure of a
velocity-pressure discretisation) only adds mu = 0, i.e. infinite lambda, which "largest mu"
never returns. The leading pair of the cavity lies far from the origin (at Ra = 1e6 near
-67 +- 565i, units alpha / L^2), so shifts are spread along the imaginary axis over
0 ... 1.5 sqrt(Ra Pr), the buoyancy frequency of a core stratified by the full temperature
difference, where the internal-wave modes live.
"""

from __future__ import annotations

import math
import time

import numpy as np

from cavitybench.api.options import OptionSpec

# The options of every solver that computes eigenvalues, declared once (a solver lists them in
# its ``options``, with ``dataclasses.replace(..., added_in=...)`` where it already had runs).
EIGEN_SHIFTS = OptionSpec("eigen_shifts", 4, "shifts on the imaginary axis, up to "
                          "1.5 sqrt(Ra Pr), of the eigenvalue search (scenes with outputs "
                          "'eigenvalues'; 0 is always one more)", minimum=1, maximum=64)
EIGEN_TRACK = OptionSpec("eigen_track", 0.0, "one more shift at i times this frequency "
                         "(alpha/L^2; 0: none); the onset search sets it to the last pair's "
                         "frequency", minimum=0.0)
EIGEN_SEARCH = OptionSpec("eigen_search", "spread", "where the eigenvalue search looks: "
                          "'spread' (0, the eigen_shifts spread and the eigen_track shift) or "
                          "'tracked' (only the eigen_track shift, when it is set: one "
                          "factorisation a class, for following one pair near its crossing)",
                          choices=("spread", "tracked"))
#: For a solver whose linearisation splits by symmetry (the spectral solver's centro-symmetric
#: reduction): which classes the search looks in. The onset search narrows it to one class.
EIGEN_CLASSES = OptionSpec("eigen_classes", "both", "the symmetry classes the eigenvalue search "
                           "looks in (the centro-symmetric reduction splits the linearisation "
                           "in two)", choices=("both", "symmetric", "antisymmetric"))


def computes_eigenvalues(solver_class) -> bool:
    """Whether a solver computes eigenvalues: it declares the search's options."""
    return EIGEN_SHIFTS.name in solver_class.option_specs()


def default_shifts(ra: float, pr: float, count: int = 4, track: float = 0.0,
                   tracked_only: bool = False) -> list[complex]:
    """0 and ``count`` points on the imaginary axis up to 1.5 sqrt(Ra Pr); with ``track`` > 0
    one more at i ``track`` (a frequency where a pair is expected: the onset search puts the
    last one it found there, so that a dense band of damped modes between the spread shifts
    cannot hide it). ``tracked_only`` (with ``track`` > 0): that shift alone, which finds the
    eigenvalues nearest it and says nothing of the spectrum elsewhere."""
    if tracked_only and track > 0:
        return [1j * track]
    top = 1.5 * math.sqrt(max(ra * pr, 1.0))
    shifts = [0j] + [1j * top * k / count for k in range(1, count + 1)]
    return shifts + ([1j * track] if track > 0 else [])


def eigenvalues_near(J, B, shift: complex, k: int = 10, tol: float = 1e-9,
                     factorise=None) -> np.ndarray:
    """The ``k`` eigenvalues of J v = lambda B v nearest ``shift``; J dense (LAPACK LU) or
    sparse (SuperLU), B sparse.

    ``factorise(A)`` (sparse J only) returns an object with ``solve``: SuperLU with COLAMD by
    default; a solver whose J comes in a fill-reducing order passes its own (the FEM:
    :class:`cavitybench.numerics.sparse_lu.SymmetricOrderLU`). Shift-invert trusts every solve, so
    such factors are checked on one seeded vector and replaced by the default's when their
    residual exceeds 1e-10.
    """
    import scipy.sparse as sp  # SciPy loads on first use (start-up: tests/test_startup.py)

    # SciPy loads on first use (start-up: tests/test_startup.py)
    from scipy.sparse.linalg import LinearOperator, eigs

    n = J.shape[0]
    if sp.issparse(J):
        # SciPy loads on first use (start-up: tests/test_startup.py)
        from scipy.sparse.linalg import splu

        A = (J.astype(complex) - shift * B).tocsc()
        solve = None
        if factorise is not None:
            solve = factorise(A).solve
            x = np.random.default_rng(0).standard_normal(n) + 0j
            b = A @ x
            if not np.linalg.norm(A @ solve(b) - b) <= 1e-10 * np.linalg.norm(b):
                solve = None
        if solve is None:
            solve = splu(A).solve
        del A
    else:
        import scipy.linalg as sl  # SciPy loads on first use (start-up: tests/test_startup.py)

        A = np.asfortranarray(J, dtype=complex)
        A -= shift * B.toarray()
        factors = sl.lu_factor(A, overwrite_a=True, check_finite=False)
        del A

        def solve(v):
            return sl.lu_solve(factors, v, check_finite=False)
    op = LinearOperator((n, n), matvec=lambda v: solve(B @ v), dtype=complex)
    k = min(k, n - 2)
    # a fixed start vector: ARPACK's own is drawn from a generator that lives on in the
    # process, so a run's eigenvalues would depend on the eigenproblems solved before it
    v0 = np.random.default_rng(n).standard_normal(n).astype(complex)
    mu = eigs(op, k=k, which="LM", tol=tol, return_eigenvectors=False,
              ncv=min(n, max(2 * k + 1, 20)), v0=v0)
    mu = mu[np.abs(mu) > 0]
    return shift + 1.0 / mu


def search(pencils: dict, shifts, k: int = 10, keep: int = 6, factorise=None) -> dict:
    """The rightmost eigenvalues of each pencil ``{class name: (J, B)}`` over ``shifts``.

    Returns ``{class: [[re, im], ...]}`` (the ``keep`` rightmost, Im >= 0, distinct), plus
    ``leading`` / ``leading_class`` (the rightmost overall) and ``leading_pair`` /
    ``leading_pair_class``: the rightmost complex pair (Im > 1e-6 |lambda|), whose crossing of
    the imaginary axis is the Hopf bifurcation (the onset of unsteadiness). ``pencils`` may
    map names to callables returning (J, B), so that one class's matrices are freed before the
    next is built. ``factorise``: as in :func:`eigenvalues_near`.
    """
    out: dict = {}
    best = best_pair = None
    for name, pencil in pencils.items():
        J, B = pencil() if callable(pencil) else pencil
        found: list[complex] = []
        for sigma in shifts:
            for lam in eigenvalues_near(J, B, sigma, k, factorise=factorise):
                lam = complex(lam.real, abs(lam.imag))
                if not any(abs(lam - f) <= 1e-7 * max(1.0, abs(f)) for f in found):
                    found.append(lam)
        del J, B
        found.sort(key=lambda c: -c.real)
        out[name] = [[float(c.real), float(c.imag)] for c in found[:keep]]
        if found and (best is None or found[0].real > best[0].real):
            best = (found[0], name)
        pairs = [c for c in found if c.imag > 1e-6 * abs(c)]
        if pairs and (best_pair is None or pairs[0].real > best_pair[0].real):
            best_pair = (pairs[0], name)
    if best is not None:
        out["leading"] = [float(best[0].real), float(best[0].imag)]
        out["leading_class"] = best[1]
    if best_pair is not None:
        out["leading_pair"] = [float(best_pair[0].real), float(best_pair[0].imag)]
        out["leading_pair_class"] = best_pair[1]
    return out


def record_eigenvalues(run, scene, options: dict, leading) -> None:
    """When ``scene`` asks for ``eigenvalues``: ``leading(shifts)`` (a solver's search at its
    steady state) on :func:`default_shifts` from the options, stored in ``run.extra`` with its
    time, which is added to ``run.solve_s`` (part of what the run cost)."""
    if "eigenvalues" not in scene.outputs:
        return
    t0 = time.perf_counter()
    shifts = default_shifts(scene.ra, scene.pr, options["eigen_shifts"],
                            options["eigen_track"],
                            options.get("eigen_search", "spread") == "tracked")
    run.extra["eigenvalues"] = leading(shifts)
    run.extra["eigen_shift_list"] = [[s.real, s.imag] for s in shifts]
    run.extra["eigenvalues_s"] = time.perf_counter() - t0
    run.solve_s += run.extra["eigenvalues_s"]
