"""Chebyshev collocation on Gauss-Lobatto points: nodes, differentiation, quadrature,
interpolation, and the clamped basis of the streamfunction.

Everything is on [-1, 1] with the nodes in increasing order, x_j = -cos(pi j / n), j = 0..n,
so that the mirror image of node j is node n - j (the centro-symmetry of the cavity maps the
flattened interior grid onto itself reversed, :mod:`.discretisation`).

References: Trefethen, *Spectral Methods in MATLAB* (SIAM 2000), ch. 6 (``cheb``), ch. 12
(``clencurt``), ch. 14 (Program 38: the clamped fourth derivative); Welfert (1997), SIAM J.
Numer. Anal. 34, 1640-1657 and Weideman & Reddy (2000), ACM TOMS 26, 465-519 (the recursion
for higher derivative matrices); Berrut & Trefethen (2004), SIAM Rev. 46, 501-517
(barycentric interpolation).
"""

from __future__ import annotations

import numpy as np


def nodes(n: int) -> np.ndarray:
    """The n + 1 Gauss-Lobatto points -cos(pi j / n), increasing. The sine form
    sin(pi (2j - n) / (2n)) makes mirror nodes exact negatives of each other."""
    j = np.arange(n + 1)
    return np.sin(np.pi * (2 * j - n) / (2 * n))


def barycentric_weights(n: int) -> np.ndarray:
    """Barycentric weights of the Gauss-Lobatto points: (-1)^j, halved at both ends (any
    common factor cancels)."""
    w = (-1.0) ** np.arange(n + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    return w


def derivative_matrices(n: int, order: int) -> list[np.ndarray]:
    """[D^1, ..., D^order] on :func:`nodes` ``(n)``, each (n+1, n+1).

    D^k is built by Welfert's recursion D^k_ij = k / (x_i - x_j) (w_j / w_i D^(k-1)_ii -
    D^(k-1)_ij) off the diagonal, with the diagonal from the rows' vanishing sums (the
    derivative of a constant): more accurate than powers of D, whose round-off grows with k.
    """
    x = nodes(n)
    w = barycentric_weights(n)
    dx = x[:, None] - x[None, :]
    np.fill_diagonal(dx, 1.0)
    ratio = w[None, :] / w[:, None]  # w_j / w_i
    off = ~np.eye(n + 1, dtype=bool)
    out = []
    prev = np.eye(n + 1)
    for k in range(1, order + 1):
        D = np.zeros((n + 1, n + 1))
        D[off] = (k / dx * (ratio * np.diag(prev)[:, None] - prev))[off]
        D[np.diag_indices(n + 1)] = -D.sum(axis=1)
        out.append(D)
        prev = D
    return out


def clamped_matrices(n: int, order: int = 4) -> list[np.ndarray]:
    """[C^0, ..., C^order]: the k-th derivative at all n + 1 nodes of the polynomial
    v = (1 - x^2) q(x) with q(+-1) = 0, from the values v_j at the n - 1 interior nodes.

    Such a v vanishes with its first derivative at both ends (Trefethen 2000, Program 38):
    the clamped condition psi = d psi / dn = 0 is then exact, not a row of the system. By
    Leibniz, v^(k) = (1 - x^2) q^(k) - 2 k x q^(k-1) - k (k-1) q^(k-2), and q_j = v_j /
    (1 - x_j^2) at the interior nodes. Each matrix is (n+1, n-1).
    """
    x = nodes(n)
    D = [np.eye(n + 1)] + derivative_matrices(n, order)
    inner = slice(1, n)
    scale = 1.0 / (1.0 - x[inner] ** 2)
    out = []
    for k in range(order + 1):
        M = (1.0 - x**2)[:, None] * D[k]
        if k >= 1:
            M = M - 2 * k * x[:, None] * D[k - 1]
        if k >= 2:
            M = M - k * (k - 1) * D[k - 2]
        out.append(M[:, inner] * scale[None, :])
    return out


def clenshaw_curtis_weights(n: int) -> np.ndarray:
    """Clenshaw-Curtis quadrature weights on :func:`nodes` ``(n)`` (Trefethen 2000,
    ``clencurt``): exact for polynomials of degree n, spectrally accurate for smooth
    functions. They sum to 2."""
    theta = np.pi * np.arange(n + 1) / n
    w = np.zeros(n + 1)
    v = np.ones(n - 1)
    inner = theta[1:-1]
    if n % 2 == 0:
        w[0] = w[n] = 1.0 / (n**2 - 1)
        for k in range(1, n // 2):
            v -= 2 * np.cos(2 * k * inner) / (4 * k**2 - 1)
        v -= np.cos(n * inner) / (n**2 - 1)
    else:
        w[0] = w[n] = 1.0 / n**2
        for k in range(1, (n - 1) // 2 + 1):
            v -= 2 * np.cos(2 * k * inner) / (4 * k**2 - 1)
    w[1:-1] = 2 * v / n
    return w  # symmetric, so the increasing order of the nodes needs no flip


def interpolation_matrix(n: int, s) -> np.ndarray:
    """The matrix that maps values at :func:`nodes` ``(n)`` to the interpolating polynomial's
    values at the points ``s`` in [-1, 1] (barycentric formula of the second kind; a point on
    a node takes that node's value exactly)."""
    s = np.atleast_1d(np.asarray(s, dtype=float))
    x = nodes(n)
    w = barycentric_weights(n)
    diff = s[:, None] - x[None, :]
    exact = diff == 0.0
    diff[exact] = 1.0
    terms = w[None, :] / diff
    P = terms / terms.sum(axis=1, keepdims=True)
    hit = exact.any(axis=1)
    P[hit] = exact[hit].astype(float)
    return P
