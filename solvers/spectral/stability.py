"""Linear stability of a steady spectral solution: the rightmost eigenvalues of J v = lambda B v.

The linearised dynamics about a steady state z0 are B dv/dt = J(z0) v, with J the exact
Jacobian and B the mass matrix (:meth:`.discretisation.StreamfunctionTemperature.mass`; time in
units L^2 / alpha, like every eigenvalue here). The steady state is centro-symmetric, so the
linearisation decouples into two symmetry classes, each searched on its own half of the
unknowns: "symmetric" (psi even, T odd: the class of the steady state, which the reduced Newton
solve sees) and "antisymmetric" (psi odd, T even).

Eigenvalues near a shift sigma come from ARPACK (scipy's ``eigs``) on the shift-inverted
operator (J - sigma B)^-1 B, whose largest eigenvalues mu give lambda = sigma + 1 / mu; the
complex LU of J - sigma B is formed once per shift. The leading pair of the cavity lies far
from the origin (at Ra = 1e6 near -67 +- 565i), so shifts are spread along the imaginary axis
over 0 ... 1.5 sqrt(Ra Pr) (the buoyancy frequency of a core stratified by the full
temperature difference), where the internal-wave modes live.
"""

from __future__ import annotations

import math

import numpy as np

#: The symmetry classes: name -> parity of psi.
CLASSES = {"symmetric": +1, "antisymmetric": -1}


def default_shifts(ra: float, pr: float, count: int = 4) -> list[complex]:
    """0 and ``count`` points on the imaginary axis up to 1.5 sqrt(Ra Pr)."""
    top = 1.5 * math.sqrt(max(ra * pr, 1.0))
    return [0j] + [1j * top * k / count for k in range(1, count + 1)]


def eigenvalues_near(J: np.ndarray, B, shift: complex, k: int = 10,
                     tol: float = 1e-9) -> np.ndarray:
    """The ``k`` eigenvalues of J v = lambda B v nearest ``shift`` (shift-invert ARPACK; a
    complex LU of J - shift B as its inverse operator)."""
    import scipy.linalg as sl
    from scipy.sparse.linalg import LinearOperator, eigs

    n = J.shape[0]
    A = np.asfortranarray(J, dtype=complex)
    A -= shift * B.toarray()
    lu = sl.lu_factor(A, overwrite_a=True, check_finite=False)
    del A
    op = LinearOperator((n, n), matvec=lambda v: sl.lu_solve(lu, B @ v, check_finite=False),
                        dtype=complex)
    k = min(k, n - 2)
    mu = eigs(op, k=k, which="LM", tol=tol, return_eigenvectors=False,
              ncv=min(n, max(2 * k + 1, 20)))
    return shift + 1.0 / mu


def leading_eigenvalues(model, z: np.ndarray, ra: float, shifts=None, k: int = 10,
                        keep: int = 6) -> dict:
    """The rightmost eigenvalues of each symmetry class at the steady state ``z``.

    Returns
    -------
    dict
        ``{class: [[re, im], ...]}`` (the ``keep`` rightmost, Im >= 0, distinct), plus
        ``leading``: [re, im] of the rightmost over both classes and ``leading_class``, and
        ``leading_pair`` / ``leading_pair_class``: the rightmost complex pair (Im > 1e-6 |lambda|),
        whose crossing of the imaginary axis is the Hopf bifurcation (the onset of
        unsteadiness).
    """
    shifts = default_shifts(ra, model.pr) if shifts is None else shifts
    out = {}
    best = best_pair = None
    classes = CLASSES if model.sym.reduced else {"full": +1}  # a full model: one search
    for name, parity in classes.items():
        J = model.jacobian(z, ra, parity)
        B = model.mass(parity)
        found: list[complex] = []
        for sigma in shifts:
            for lam in eigenvalues_near(J, B, sigma, k):
                lam = complex(lam.real, abs(lam.imag))
                if not any(abs(lam - f) <= 1e-7 * max(1.0, abs(f)) for f in found):
                    found.append(lam)
        del J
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


def dense_spectrum(model, z: np.ndarray, ra: float, parity: int = +1) -> np.ndarray:
    """Every eigenvalue of the pencil (J, B) by QZ (scipy.linalg.eig; small models only, the
    check of the shift-invert search), sorted by decreasing real part."""
    import scipy.linalg as sl

    lam = sl.eig(model.jacobian(z, ra, parity), model.mass(parity).toarray(), right=False)
    lam = lam[np.isfinite(lam)]
    return lam[np.argsort(-lam.real)]
