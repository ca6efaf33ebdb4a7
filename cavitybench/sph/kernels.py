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
    def _w(q):
        q = np.asarray(q, dtype=float)
        a = np.clip(3 - q, 0, None) ** 5
        b = np.clip(2 - q, 0, None) ** 5
        c = np.clip(1 - q, 0, None) ** 5
        return a - 6 * b + 15 * c

    @staticmethod
    def _dw(q):
        q = np.asarray(q, dtype=float)
        a = np.clip(3 - q, 0, None) ** 4
        b = np.clip(2 - q, 0, None) ** 4
        c = np.clip(1 - q, 0, None) ** 4
        return -5 * (a - 6 * b + 15 * c)

    @staticmethod
    def _d2w(q):
        q = np.asarray(q, dtype=float)
        a = np.clip(3 - q, 0, None) ** 3
        b = np.clip(2 - q, 0, None) ** 3
        c = np.clip(1 - q, 0, None) ** 3
        return 20 * (a - 6 * b + 15 * c)

    def value(self, r):
        """W(r)."""
        return self.sigma / self.h**2 * self._w(np.asarray(r) / self.h)

    def dwdr(self, r):
        """dW/dr (<= 0)."""
        return self.sigma / self.h**3 * self._dw(np.asarray(r) / self.h)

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
