"""Linear stability of a steady spectral solution: the rightmost eigenvalues of J v = lambda B v.

The linearised dynamics about a steady state z0 are B dv/dt = J(z0) v, with J the exact
Jacobian and B the mass matrix (:meth:`.discretisation.StreamfunctionTemperature.mass`; time in
units L^2 / alpha, like every eigenvalue here). The steady state is centro-symmetric, so the
linearisation decouples into two symmetry classes, each searched on its own half of the
unknowns: "symmetric" (psi even, T odd: the class of the steady state, which the reduced Newton
solve sees) and "antisymmetric" (psi odd, T even).

The search itself (shift-invert Arnoldi along the imaginary axis) is
:mod:`cavitybench.numerics.eigen`, shared with the FEM solver.
"""

from __future__ import annotations

import numpy as np

from cavitybench.numerics.eigen import default_shifts, search

#: The symmetry classes: name -> parity of psi.
CLASSES = {"symmetric": +1, "antisymmetric": -1}


def leading_eigenvalues(model, z: np.ndarray, ra: float, shifts=None, k: int = 10,
                        keep: int = 6, classes: str = "both") -> dict:
    """The rightmost eigenvalues of each symmetry class at the steady state ``z``
    (:func:`cavitybench.numerics.eigen.search`; a full model has one class, "full"; ``shifts`` None:
    :func:`cavitybench.numerics.eigen.default_shifts`; ``classes``: "both" or one name of
    :data:`CLASSES`, which halves the search when the class of the pair followed is known)."""
    shifts = default_shifts(ra, model.pr) if shifts is None else shifts
    if not model.sym.reduced:
        classes = {"full": +1}
    else:
        classes = CLASSES if classes == "both" else {classes: CLASSES[classes]}
    pencils = {name: (lambda p=parity: (model.jacobian(z, ra, p), model.mass(p)))
               for name, parity in classes.items()}
    return search(pencils, shifts, k, keep)


def dense_spectrum(model, z: np.ndarray, ra: float, parity: int = +1) -> np.ndarray:
    """Every eigenvalue of the pencil (J, B) by QZ (scipy.linalg.eig; small models only, the
    check of the shift-invert search), sorted by decreasing real part."""
    import scipy.linalg as sl  # SciPy loads on first use (start-up: tests/test_startup.py)

    lam = sl.eig(model.jacobian(z, ra, parity), model.mass(parity).toarray(), right=False)
    lam = lam[np.isfinite(lam)]
    return lam[np.argsort(-lam.real)]
