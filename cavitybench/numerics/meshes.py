"""Tensor meshes of the cavity shared by the mesh-based solvers and the external codes'
adapters, so that "the same mesh" means the same points and the same triangles.

The points are x_i = (1 - g) s_i + g (1 - cos(pi s_i)) / 2, s_i = i / n (cosine clustering
towards the walls with grading g in [0, 1]); each rectangle of the tensor product is split
into two triangles by its diagonal from (x_i, y_j) to (x_i+1, y_j+1), as scikit-fem's
``MeshTri.init_tensor`` does.
"""

from __future__ import annotations

import numpy as np

from cavitybench.api.options import OptionSpec

#: The grading g of :func:`graded_points` as a solver option (``fem`` and the ``dolfinx``
#: adapter declare this one, so that both mean the same mesh by it).
GRADING = OptionSpec("grading", 1.0, "cosine clustering towards the walls: 0 uniform, 1 full "
                     "cosine", minimum=0.0, maximum=1.0)


def graded_points(n: int, grading: float, length: float = 1.0) -> np.ndarray:
    """The n + 1 cosine-graded points on [0, length] (module docstring)."""
    s = np.linspace(0.0, 1.0, n + 1)
    return length * ((1 - grading) * s + grading * (1 - np.cos(np.pi * s)) / 2)


def tensor_triangles(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Points (N, 2) and triangles (2 nx ny, 3) of the triangulated tensor mesh x by y.

    Point (x_i, y_j) has index i (ny + 1) + j; the triangles of rectangle (i, j) are
    (i, j), (i, j+1), (i+1, j+1) and (i, j), (i+1, j), (i+1, j+1), the first of each
    rectangle in the first half (scikit-fem's numbering).
    """
    nx, ny = x.size - 1, y.size - 1
    X, Y = np.meshgrid(x, y, indexing="ij")
    points = np.column_stack([X.ravel(), Y.ravel()])
    idx = np.arange(points.shape[0]).reshape(nx + 1, ny + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return points, np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, d, c])])
