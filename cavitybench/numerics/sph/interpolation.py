"""First-order-consistent (moment-corrected) SPH interpolation at arbitrary points.

Plain Shepard interpolation, f(x) = sum_j V_j f_j W(x - x_j) / sum_j V_j W(x - x_j), reproduces
constants only: next to a wall, or where particles are disordered, it is biased by the first
moment of the stencil. The linear moving-least-squares estimate (Dilts 1999; the
"moment-corrected" interpolation of Bonet & Lok 1999) fits f(x_j) ~ a + b . (x_j - x) with
weights V_j W(x - x_j) and returns a = f(x) and b = grad f(x); it is exact for linear fields,
so it interpolates walls (with mirror images in the stencil) and disordered particles without
that bias, and gives the wall gradient (local Nusselt number) from the same fit.
"""

from __future__ import annotations

import numpy as np

from .kernels import QuinticSpline
from .neighbours import cell_pair_list


def moment_corrected(points: np.ndarray, sources: np.ndarray, volumes: np.ndarray,
                     kernel: QuinticSpline, values: dict) -> dict:
    """Linear-MLS value and gradient of each field at ``points``.

    Parameters
    ----------
    points : (q, 2) array
    sources : (m, 2) array
        Particles and their mirror images.
    volumes : (m,) array
    kernel : QuinticSpline
    values : dict of name -> (m,) array
        Field values at the sources (ghost values by the mirror rules).

    Returns
    -------
    dict of name -> (value, d/dx, d/dy), each a (q,) array.
    """
    pairs = cell_pair_list(points, sources, kernel.support, include_coincident=True)
    q = points.shape[0]
    w = volumes[pairs.j] * kernel.value(pairs.r)
    h = kernel.h
    # d = (x_j - x) / h: scaled for conditioning
    d1, d2 = -pairs.dx / h, -pairs.dy / h
    basis = (np.ones_like(d1), d1, d2)
    M = np.empty((q, 3, 3))
    for a in range(3):
        for b in range(a, 3):
            M[:, a, b] = M[:, b, a] = np.bincount(pairs.i, w * basis[a] * basis[b], minlength=q)
    out = {}
    names = list(values)
    rhs = np.empty((q, 3, len(names)))
    for c, name in enumerate(names):
        fj = np.asarray(values[name], float)[pairs.j]
        for a in range(3):
            rhs[:, a, c] = np.bincount(pairs.i, w * basis[a] * fj, minlength=q)
    coef = np.linalg.solve(M, rhs)
    for c, name in enumerate(names):
        out[name] = (coef[:, 0, c], coef[:, 1, c] / h, coef[:, 2, c] / h)
    return out
