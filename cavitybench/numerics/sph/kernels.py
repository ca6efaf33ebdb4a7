"""SPH kernels."""

from __future__ import annotations

import numpy as np


class QuinticSpline:
    """The quintic spline of Schoenberg (1946), seed eq. (19), in two dimensions.

    W(r, h) = sigma / h^2 * w(q), q = r / h, support 3h, with::

        w(q) = (3-q)^5 - 6 (2-q)^5 + 15 (1-q)^5   0 <= q < 1
               (3-q)^5 - 6 (2-q)^5                1 <= q < 2
               (3-q)^5                            2 <= q < 3

    and the 2-D normalisation sigma = 7 / (478 pi) (Morris, Fox & Zhu 1997), which makes the
    integral of W over the plane 1. The seed prints 3/(478 pi), which is not a 2-D
    normalisation: with particle volumes dx^2 a wrong constant c scales every operator by c and
    silently solves the problem at Ra/c, so this is not a free choice.

    Parameters
    ----------
    h : float
        Smoothing length.
    """

    support_factor = 3.0
    sigma = 7.0 / (478.0 * np.pi)

    def __init__(self, h: float):
        self.h = float(h)

    @property
    def support(self) -> float:
        return self.support_factor * self.h

    @staticmethod
    def _pieces(q, k):
        """sum_i c_i max(a_i - q, 0)^k with (a, c) = (3, 1), (2, -6), (1, 15)."""
        q = np.asarray(q, dtype=float)
        return sum(c * np.clip(a - q, 0, None) ** k for a, c in ((3, 1), (2, -6), (1, 15)))

    @classmethod
    def _w(cls, q):
        return cls._pieces(q, 5)

    @classmethod
    def _dw(cls, q):
        return -5 * cls._pieces(q, 4)

    @classmethod
    def _d2w(cls, q):
        return 20 * cls._pieces(q, 3)

    def value(self, r):
        """W(r)."""
        return self.sigma / self.h**2 * self._w(np.asarray(r) / self.h)

    def dwdr(self, r):
        """dW/dr (<= 0)."""
        r = np.asarray(r, dtype=float)
        if r.ndim == 1 and r.size > 1000:  # pair arrays: the compiled loop, same formula
            from .pairsum import quintic_dw  # numba: compiled on first use

            return self.sigma / self.h**3 * quintic_dw(r / self.h)
        return self.sigma / self.h**3 * self._dw(r / self.h)

    def d2wdr2(self, r):
        return self.sigma / self.h**4 * self._d2w(np.asarray(r) / self.h)

    def laplacian(self, r):
        """The 2-D Laplacian of W at distance r: W'' + W'/r (W''(0) * 2 at r = 0)."""
        r = np.asarray(r, dtype=float)
        out = 2 * self.d2wdr2(r)
        nz = r > 0
        out = np.where(nz, self.d2wdr2(r) + np.divide(self.dwdr(r), r, out=np.zeros_like(r),
                                                       where=nz), out)
        return out
