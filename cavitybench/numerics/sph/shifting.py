"""Fickian particle shifting (Lind et al. 2012, with the diffusion coefficient of Skillen et
al. 2013) and the Taylor correction of the shifted fields.

Particles that follow the flow cluster along streamlines and open voids across them; shifting
moves each particle down the gradient of the particle concentration C_i = sum_j V_j W_ij:

    delta r_i = -D_i grad C_i,   grad C_i = sum_j V_j grad_i W_ij,
    D_i = A h max(|u_i|, u_floor) dt                      (Skillen et al. 2013, A in [1, 6])

capped at ``cap`` in length. The floor keeps shifting active where the flow is slow (the core of
the cavity), where Skillen's D would vanish and disorder would accumulate. A shifted particle
carries its values to the new position by the first-order Taylor expansion
phi(r + delta r) = phi + delta r . grad phi.
"""

from __future__ import annotations

import numpy as np

from .pairsum import plain_sum


def fickian_shift(indptr, gxV, gyV, speed, h: float, dt: float, coefficient: float,
                  u_floor: float, cap: float):
    """The shifting displacement of every particle.

    Parameters
    ----------
    indptr : (n + 1,) array
        Pairs grouped by target.
    gxV, gyV : (n_pairs,) arrays
        V_j grad_i W_ij per pair (uncorrected kernel gradients, sources with mirror images).
    speed : (n,) array
        |u_i|.
    h, dt, coefficient, u_floor, cap : float
        Smoothing length, time step, A, the velocity floor and the maximum displacement.

    Returns
    -------
    (n, 2) array
    """
    cx, cy = plain_sum(indptr, gxV), plain_sum(indptr, gyV)
    D = coefficient * h * np.maximum(speed, u_floor) * dt
    dr = -np.column_stack([D * cx, D * cy])
    length = np.hypot(dr[:, 0], dr[:, 1])
    scale = np.where(length > cap, cap / np.maximum(length, 1e-300), 1.0)
    return dr * scale[:, None]
