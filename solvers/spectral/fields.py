"""The spectral solution read through its interpolant: fields, wall Nusselt numbers, integrals.

Every metric comes from the polynomials themselves, not from node picking: wall means by
Clenshaw-Curtis quadrature (exact for the degree-ny polynomial Nu(y)), extrema refined on the
interpolant (:func:`cavitybench.api.metrics.line_extremum` with the wall function,
``line_function`` for the mid-line velocities, ``field_function`` for psi_max), the cavity
mean of u T - dT/dx by tensor Clenshaw-Curtis.
"""

from __future__ import annotations

import numpy as np

from cavitybench.api import TensorGridFields

from . import chebyshev as cheb


class SpectralFields(TensorGridFields):
    """Nodal values on the Gauss-Lobatto grid, sampled by their interpolating polynomials."""

    def __init__(self, x, y, fields, nx: int, ny: int, aspect: float):
        super().__init__(x, y, fields)
        self.nx, self.ny, self.aspect = nx, ny, aspect
        self.wx = cheb.clenshaw_curtis_weights(nx) / 2.0  # on [0, 1]
        self.wy = cheb.clenshaw_curtis_weights(ny) * aspect / 2.0  # on [0, A]

    def _px(self, x):
        return cheb.interpolation_matrix(self.nx, 2.0 * np.asarray(x, float) - 1.0)

    def _py(self, y):
        return cheb.interpolation_matrix(self.ny, 2.0 * np.asarray(y, float) / self.aspect - 1.0)

    def sample(self, name, x, y):
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        F = self._fields[name]
        values = np.einsum("pi,ij,pj->p", self._px(x.ravel()), F, self._py(y.ravel()))
        return values.reshape(x.shape)

    def line(self, name, axis, at):
        F = self._fields[name]
        if axis == "y":
            return self.y.copy(), (self._px([at]) @ F)[0]
        if axis == "x":
            return self.x.copy(), (F @ self._py([at]).T)[:, 0]
        raise ValueError(f"axis must be 'x' or 'y', not {axis!r}")

    def line_function(self, name, axis, at):
        F = self._fields[name]
        if axis == "y":
            row = (self._px([at]) @ F)[0]
            return lambda s: self._py(s) @ row
        col = (F @ self._py([at]).T)[:, 0]
        return lambda s: self._px(s) @ col

    def field_function(self, name):
        return lambda x, y: self.sample(name, x, y)

    def integrate(self, name):
        return float(self.wx @ self._fields[name] @ self.wy)


def wall_nusselt(model, nodal: dict) -> dict:
    """Local Nu on the hot (x = 0, -dT/dx) and cold (x = 1, -dT/dx) walls at the y nodes, their
    means by Clenshaw-Curtis, and the interpolants ``{"hot": f, "cold": f}``."""
    wy = cheb.clenshaw_curtis_weights(model.ny) / 2.0  # mean over [0, A]
    out = {"nodes": {}, "mean": {}, "function": {}}
    for wall, row in (("hot", 0), ("cold", -1)):
        nu = -nodal["T_x"][row].copy()
        out["nodes"][wall] = (model.y.copy(), nu)
        out["mean"][wall] = float(wy @ nu)
        out["function"][wall] = _polynomial(model.ny, model.aspect, nu)
    return out


def _polynomial(n: int, aspect: float, values: np.ndarray):
    def f(y):
        return cheb.interpolation_matrix(n, 2.0 * np.asarray(y, float) / aspect - 1.0) @ values
    return f
