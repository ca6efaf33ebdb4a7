"""Fields on a solver's own nodes, with the sampling the metrics need.

The metrics (:mod:`cavitybench.api.metrics`) read fields only through this interface:

- ``line(name, axis, at)``: values on the solver's own points along a mid-line, for nodal
  extrema ("no interpolation", as the seed reports them) and their quadratic refinement;
- ``points(name)``: every node with its value, for 2-D extrema (psi_max);
- ``sample(name, x, y)``: values at arbitrary points;
- ``integrate(name)``: the integral over the cavity with the solver's own quadrature.

:class:`TensorGridFields` implements it for node sets that are tensor products (finite
differences, grid ISPH, structured finite-element meshes sampled on their nodes).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


class FieldSet(ABC):
    """Named scalar fields on a solver's nodes."""

    names: tuple[str, ...]

    @abstractmethod
    def line(self, name: str, axis: str, at: float) -> tuple[np.ndarray, np.ndarray]:
        """Values along a straight line at the solver's own points.

        Parameters
        ----------
        axis : {"x", "y"}
            The coordinate that varies along the line: ``axis="y", at=0.5`` is the vertical
            mid-line x = 0.5.
        at : float
            The fixed coordinate.

        Returns
        -------
        s, values : ndarray
            Positions along the line (increasing) and the values there.
        """

    @abstractmethod
    def points(self, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """All nodes ``(x, y, values)`` as flat arrays."""

    @abstractmethod
    def sample(self, name: str, x, y) -> np.ndarray:
        """Values at arbitrary points (arrays broadcast together)."""

    @abstractmethod
    def integrate(self, name: str) -> float:
        """Integral over the cavity."""

    def arrays(self) -> dict[str, np.ndarray]:  # pragma: no cover - optional
        """Raw arrays for storage; subclasses that can, override."""
        return {}

    def line_function(self, name: str, axis: str, at: float):
        """The solver's own field along a line between its points, as a callable
        ``f(s) -> values`` (``s`` an array of positions along the line), or None.

        Only a solver whose field is defined between its points (finite elements) provides
        it; the metrics then refine extrema on it exactly instead of by a parabola through
        three points (:func:`cavitybench.api.metrics.line_extremum`). None by default.
        """
        return None

    def field_function(self, name: str):
        """The solver's own field between its points as a callable ``f(x, y) -> values``
        (arrays broadcast together), or None.

        Only a solver whose field is defined everywhere and smooth provides it (the spectral
        interpolant); the metrics then refine 2-D extrema (psi_max) on it by optimisation
        instead of by a quadratic fit to nodal values. None by default.
        """
        return None


def trapezoid_weights(s: np.ndarray) -> np.ndarray:
    """Trapezoidal-rule weights on the (possibly non-uniform) points ``s``."""
    s = np.asarray(s, dtype=float)
    w = np.zeros_like(s)
    ds = np.diff(s)
    w[:-1] += ds / 2
    w[1:] += ds / 2
    return w


class TensorGridFields(FieldSet):
    """Fields on the nodes of a tensor-product grid ``x[i], y[j]``; arrays indexed ``[i, j]``.

    Sampling between nodes is bicubic (spline through the nodal values, so nodal values are
    reproduced exactly); a mid-line that falls between node lines is interpolated the same way
    across it, at the nodes along it.
    """

    def __init__(self, x: np.ndarray, y: np.ndarray, fields: dict[str, np.ndarray]):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        self._fields = {k: np.asarray(v, dtype=float) for k, v in fields.items()}
        for name, arr in self._fields.items():
            if arr.shape != (self.x.size, self.y.size):
                raise ValueError(f"field {name} has shape {arr.shape}, grid is "
                                 f"{(self.x.size, self.y.size)}")
        self.names = tuple(self._fields)
        self._splines: dict = {}  # name -> scipy RectBivariateSpline, built when sampled

    def _spline(self, name):
        if name not in self._splines:
            k = 3 if min(self.x.size, self.y.size) > 3 else 1
            from scipy.interpolate import RectBivariateSpline  # 0.7 s to import: on demand

            self._splines[name] = RectBivariateSpline(self.x, self.y, self._fields[name],
                                                      kx=k, ky=k, s=0)
        return self._splines[name]

    def __getitem__(self, name: str) -> np.ndarray:
        return self._fields[name]

    def line(self, name, axis, at):
        data = self._fields[name]
        if axis == "y":  # vertical line x = at
            nodes, across, along = self.x, self.y, lambda i: data[i, :]
        elif axis == "x":  # horizontal line y = at
            nodes, across, along = self.y, self.x, lambda j: data[:, j]
        else:
            raise ValueError(f"axis must be 'x' or 'y', not {axis!r}")
        hit = np.flatnonzero(np.isclose(nodes, at, rtol=0, atol=1e-12 * (1 + abs(at))))
        if hit.size:
            return across.copy(), along(hit[0]).copy()
        if axis == "y":
            return self.y.copy(), self._spline(name)(np.full_like(self.y, at), self.y, grid=False)
        return self.x.copy(), self._spline(name)(self.x, np.full_like(self.x, at), grid=False)

    def points(self, name):
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        return X.ravel(), Y.ravel(), self._fields[name].ravel().copy()

    def sample(self, name, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        i, j = self._node_index(self.x, x.ravel()), self._node_index(self.y, y.ravel())
        if np.all(i >= 0) and np.all(j >= 0):
            # points on nodes: the spline interpolates, so its value there is the nodal one
            # (and the spline, with SciPy's interpolate package, need not be built at all)
            return self._fields[name][i, j].reshape(x.shape)
        return self._spline(name)(x.ravel(), y.ravel(), grid=False).reshape(x.shape)

    @staticmethod
    def _node_index(nodes, s):
        """Index of the node each of ``s`` sits on (the tolerance of :meth:`line`), -1 off
        the nodes."""
        k = np.clip(np.searchsorted(nodes, s), 1, nodes.size - 1)
        k = np.where(np.abs(nodes[k - 1] - s) < np.abs(nodes[k] - s), k - 1, k)
        on = np.isclose(nodes[k], s, rtol=0, atol=1e-12 * (1 + np.abs(s)))
        return np.where(on, k, -1)

    def integrate(self, name):
        wx, wy = trapezoid_weights(self.x), trapezoid_weights(self.y)
        return float(wx @ self._fields[name] @ wy)

    #: The prefix of a field's name among a run's stored arrays (:meth:`arrays`).
    PREFIX = "field_"

    def arrays(self):
        out = {"x": self.x, "y": self.y}
        out.update({f"{self.PREFIX}{k}": v for k, v in self._fields.items()})
        return out

    @classmethod
    def from_arrays(cls, arrays: dict) -> "TensorGridFields | None":
        """The fields :meth:`arrays` stored, or None where ``arrays`` holds none."""
        fields = {k[len(cls.PREFIX):]: v for k, v in arrays.items() if k.startswith(cls.PREFIX)}
        if "x" not in arrays or "y" not in arrays or not fields:
            return None
        return cls(arrays["x"], arrays["y"], fields)


def streamfunction_from_u(y: np.ndarray, U: np.ndarray) -> np.ndarray:
    """psi with u = d psi / dy and psi(x, 0) = 0: trapezoidal integration up each column.

    ``U`` has shape (nx, ny) on a tensor grid with node coordinates ``y`` along axis 1.
    (psi = 0 on every wall holds up to the discretisation error of the velocity field.)
    """
    dy = np.diff(y)
    psi = np.zeros_like(U, dtype=float)
    psi[:, 1:] = np.cumsum(0.5 * (U[:, 1:] + U[:, :-1]) * dy, axis=1)
    return psi


def wall_derivative(s0: float, s: np.ndarray, values0, values) -> np.ndarray:
    """d f / d s at a wall ``s0`` from the wall value and the first two points off it.

    The second-order one-sided difference on unequal spacing (the derivative at ``s0`` of
    the parabola through the three points): with h1 = s[0] - s0 and h2 = s[1] - s[0],
    f'(s0) = -(2 h1 + h2) / (h1 (h1 + h2)) f0 + (h1 + h2) / (h1 h2) f1
    - h1 / (h2 (h1 + h2)) f2. ``values`` has the two points along its first axis; ``s``
    may run away from the wall in either direction (h1 < 0 on a wall at the far end).
    """
    h1, h2 = float(s[0] - s0), float(s[1] - s[0])
    f0, f1, f2 = np.asarray(values0, float), np.asarray(values[0], float), np.asarray(
        values[1], float)
    return (-(2 * h1 + h2) / (h1 * (h1 + h2)) * f0 + (h1 + h2) / (h1 * h2) * f1
            - h1 / (h2 * (h1 + h2)) * f2)


def grid_fields(x, y, u, v, T, psi=None, p=None) -> TensorGridFields:
    """The fields the metrics read (u, v, T, psi, qx) from velocity and temperature on a
    tensor grid that includes the walls, for solvers that give only those (the external
    codes' adapters): psi from u when not given (:func:`streamfunction_from_u`), qx = u T -
    dT/dx with second-order differences (one-sided at the walls, NumPy's ``gradient``)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    u, v, T = (np.asarray(a, float) for a in (u, v, T))
    if psi is None:
        psi = streamfunction_from_u(y, u)
    Tx = np.gradient(T, x, axis=0, edge_order=2)
    arrays = {"u": u, "v": v, "T": T, "psi": np.asarray(psi, float), "qx": u * T - Tx}
    if p is not None:
        arrays["p"] = np.asarray(p, float)
    return TensorGridFields(x, y, arrays)


def consistent_wall_nusselt(y, r) -> tuple[np.ndarray, np.ndarray]:
    """Local Nu on a wall from the variationally consistent flux of a P2 finite-element
    temperature: the wall DOFs' residuals ``r`` (positive into the fluid) at the P2 trace
    nodes ``y`` (any order), projected onto the continuous P1 trace. Returns the wall
    vertices and Nu there.

    The residual of the energy equation at a wall DOF is the flux tested with that DOF's
    basis function. Its L2 projection onto the P2 trace zig-zags between vertex and mid-edge
    nodes (24^2, Ra = 1e6: 17.49 / 17.40 / 17.47 near the peak), so the location of Nu_max
    jumps under refinement. Tested with the P1 hats instead, whose restriction to the wall is
    phi_v + (phi_m- + phi_m+) / 2 in the P2 trace basis, the load is R_v + (R_m- + R_m+) / 2,
    and the projection (tridiagonal P1 mass matrix) is smooth: Nu_max and its location then
    converge monotonically (measured with the fem solver 16^2 ... 64^2 at Ra = 1e6: 17.640,
    17.620, 17.586, 17.558, 17.549 at y = 0.0446 ... 0.0396; Le Quere 17.54 at 0.039).
    """
    # SciPy loads on first use (start-up: tests/test_startup.py)
    from scipy.linalg import solve_banded

    y, r = np.asarray(y, float), np.asarray(r, float)
    order = np.argsort(y)
    y, r = y[order], r[order]  # vertices at even places, edge midpoints at odd ones
    load = r[0::2].copy()
    load[:-1] += 0.5 * r[1::2]
    load[1:] += 0.5 * r[1::2]
    yv = y[0::2]
    h = np.diff(yv)
    diag = np.zeros(yv.size)
    diag[:-1] += h / 3
    diag[1:] += h / 3
    bands = np.zeros((3, yv.size))
    bands[0, 1:], bands[1], bands[2, :-1] = h / 6, diag, h / 6
    return yv, solve_banded((1, 1), bands, load)
