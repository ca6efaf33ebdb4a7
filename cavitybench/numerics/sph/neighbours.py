"""Neighbour search for moving particles: cell-linked lists, compiled with numba.

The particles and their mirror images are binned into square cells of side ``radius``; the
neighbours of a target lie in its own and the eight surrounding cells. Counting first and
filling second gives CSR-ordered pairs (grouped by target) without any Python loop per
particle. For a stationary grid the k-d tree of :func:`cavitybench.numerics.sph.operators.pair_list`
is just as good; for particles that move it is rebuilt every step, where this is ~5x faster.
"""

from __future__ import annotations

import numba
import numpy as np

from .operators import PairList


@numba.njit(cache=True)
def _bin(points, radius):
    x0 = points[:, 0].min()
    y0 = points[:, 1].min()
    ncx = int((points[:, 0].max() - x0) / radius) + 1
    ncy = int((points[:, 1].max() - y0) / radius) + 1
    m = points.shape[0]
    cell = np.empty(m, np.int64)
    for k in range(m):
        cx = int((points[k, 0] - x0) / radius)
        cy = int((points[k, 1] - y0) / radius)
        cell[k] = cx * ncy + cy
    order = np.argsort(cell, kind="mergesort")
    start = np.zeros(ncx * ncy + 1, np.int64)
    for k in range(m):
        start[cell[k] + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    return x0, y0, ncx, ncy, order, start


@numba.njit(cache=True)
def _cell_pairs(targets, sources, radius, include_coincident):
    x0, y0, ncx, ncy, order, start = _bin(sources, radius)
    # the sources' coordinates in cell order: the candidates of a target are then read from
    # three contiguous runs (cells (ax, cy - 1 .. cy + 1) are adjacent in the order) instead
    # of gathered from all over the array
    m = order.size
    sx = np.empty(m)
    sy = np.empty(m)
    for k in range(m):
        sx[k] = sources[order[k], 0]
        sy[k] = sources[order[k], 1]
    n = targets.shape[0]
    r2 = radius * radius
    counts = np.zeros(n + 1, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for i in range(n):
                counts[i + 1] += counts[i]
            total = counts[n]
            ii = np.empty(total, np.int64)
            jj = np.empty(total, np.int64)
            ddx = np.empty(total)
            ddy = np.empty(total)
            rr = np.empty(total)
        for i in range(n):
            xi, yi = targets[i, 0], targets[i, 1]
            cx = int(np.floor((xi - x0) / radius))
            cy = int(np.floor((yi - y0) / radius))
            lo_y, hi_y = max(cy - 1, 0), min(cy + 1, ncy - 1)
            pos = counts[i] if sweep == 1 else 0
            found = 0
            for ax in range(max(cx - 1, 0), min(cx + 2, ncx)):
                if lo_y > hi_y:
                    break
                for k in range(start[ax * ncy + lo_y], start[ax * ncy + hi_y + 1]):
                    dx = xi - sx[k]
                    dy = yi - sy[k]
                    d2 = dx * dx + dy * dy
                    if d2 < r2 and (d2 > 0.0 or include_coincident):
                        if sweep == 0:
                            found += 1
                        else:
                            ii[pos] = i
                            jj[pos] = order[k]
                            ddx[pos] = dx
                            ddy[pos] = dy
                            rr[pos] = np.sqrt(d2)
                            pos += 1
            if sweep == 0:
                counts[i + 1] = found
    return counts, ii, jj, ddx, ddy, rr


def cell_pair_list(targets: np.ndarray, sources: np.ndarray, radius: float,
                   include_coincident: bool = False) -> PairList:
    """All (target, source) pairs with 0 < |r_i - r_j| < ``radius``, grouped by target.

    With ``include_coincident`` pairs at distance 0 are kept too (interpolation at points
    that may coincide with particles).

    Parameters
    ----------
    targets : (n, 2) array
    sources : (m, 2) array
        Usually the particles followed by their mirror images.
    radius : float
        The kernel support.

    Returns
    -------
    PairList
        With the extra attribute ``indptr`` (n + 1,): the pairs of target i are
        ``indptr[i]:indptr[i + 1]``.
    """
    targets = np.ascontiguousarray(targets, dtype=float)
    sources = np.ascontiguousarray(sources, dtype=float)
    indptr, i, j, dx, dy, r = _cell_pairs(targets, sources, float(radius),
                                          bool(include_coincident))
    pairs = PairList(i, j, dx, dy, r, targets.shape[0], sources.shape[0])
    pairs.indptr = indptr
    return pairs
