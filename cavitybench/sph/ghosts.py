"""Mirror (ghost) particles across the straight walls of a box (Morris, Fox & Zhu 1997).

Every particle within the kernel support of a wall gets a mirror image across it, and one
across the corner (double reflection) when it is near two walls. A particle that sits on a wall
is not mirrored across that wall (it would coincide with its image). The ghost values are
affine maps of the particle values, :class:`MirrorMap` ``ghost = S @ values + c``:

- velocity, no slip: u_ghost = -u_source (every ghost, corner ghosts included);
- temperature: across an isothermal wall T_ghost = 2 T_wall - T_source (T_wall taken at the
  foot of the reflection); across an adiabatic wall T_ghost = T_source; corner ghosts compose
  the two reflections;
- pressure, buoyant: p_ghost = p_source + f . (r_ghost - r_source) with f the buoyancy per unit
  mass, f = Ra Pr (T_source - 1/2) e_y. This is the hydrostatic balance the wall must carry: a
  plain Neumann copy p_ghost = p_source drops the buoyancy term, which is not zero on the
  horizontal walls. It is linear in p and in T: ``p_ghost = S p + S_T T + c``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Wall identifiers (bit flags).
LEFT, RIGHT, BOTTOM, TOP = 1, 2, 4, 8


@dataclass(frozen=True)
class Box:
    """The rectangle [x0, x1] x [y0, y1] with its walls."""

    x0: float = 0.0
    x1: float = 1.0
    y0: float = 0.0
    y1: float = 1.0


@dataclass
class MirrorMap:
    """``ghost = S @ values + c`` (and, for pressure, ``+ S_T @ T``)."""

    S: sp.csr_matrix
    c: np.ndarray
    S_T: sp.csr_matrix | None = None


@dataclass
class GhostSet:
    """Ghost positions, the particle each mirrors, and the walls it was reflected across."""

    positions: np.ndarray  # (m, 2)
    source: np.ndarray  # (m,) int
    walls: np.ndarray  # (m,) int bit flags
    n_particles: int

    @property
    def size(self) -> int:
        return self.source.size

    def _selection(self, signs) -> sp.csr_matrix:
        m = self.size
        return sp.csr_matrix((np.broadcast_to(signs, (m,)).astype(float),
                              (np.arange(m), self.source)), shape=(m, self.n_particles))

    def velocity_map(self) -> MirrorMap:
        """No slip: u_ghost = -u_source."""
        return MirrorMap(self._selection(-1.0), np.zeros(self.size))

    def temperature_map(self, wall_temperature: dict) -> MirrorMap:
        """T across each wall crossed: Dirichlet 2 T_w - T, adiabatic T.

        Parameters
        ----------
        wall_temperature : dict
            ``{LEFT: value, RIGHT: value, BOTTOM: None or callable(x), TOP: ...}``; None means
            adiabatic. A callable gives the wall temperature at the foot of the reflection
            (the source's x on a horizontal wall: T = 1 - x for conducting walls).
        """
        src = self.positions_source
        sign = np.ones(self.size)
        const = np.zeros(self.size)
        # Corner ghosts compose the two reflections (horizontal wall first, then vertical);
        # with constant vertical-wall temperatures the order does not matter.
        for wall in (BOTTOM, TOP, LEFT, RIGHT):
            hit = (self.walls & wall) != 0
            tw = wall_temperature.get(wall)
            if tw is None or not np.any(hit):
                continue
            value = tw(src[hit, 0]) if callable(tw) else np.full(hit.sum(), float(tw))
            const[hit] = 2 * value - const[hit]  # T_new = 2 T_w - T_old on the affine map
            sign[hit] = -sign[hit]
        return MirrorMap(self._selection(sign), const)

    def pressure_map(self, buoyancy: float) -> MirrorMap:
        """p_ghost = p_source + Ra Pr (T_source - 1/2) (y_ghost - y_source)."""
        dy = self.positions[:, 1] - self.positions_source[:, 1]
        S_T = sp.csr_matrix((buoyancy * dy, (np.arange(self.size), self.source)),
                            shape=(self.size, self.n_particles))
        return MirrorMap(self._selection(1.0), -0.5 * buoyancy * dy, S_T)

    positions_source: np.ndarray = None  # set by make_ghosts


def make_ghosts(positions: np.ndarray, box: Box, reach: float, tol: float = 1e-12) -> GhostSet:
    """Mirror every particle within ``reach`` of a wall across it (and across corners).

    Parameters
    ----------
    positions : (n, 2) array
    box : Box
    reach : float
        Kernel support radius: particles farther than this from a wall need no image.
    """
    x, y = positions[:, 0], positions[:, 1]
    n = positions.shape[0]
    idx = np.arange(n)
    out_pos, out_src, out_walls = [], [], []
    near = {
        LEFT: (x - box.x0 > tol) & (x - box.x0 < reach),
        RIGHT: (box.x1 - x > tol) & (box.x1 - x < reach),
        BOTTOM: (y - box.y0 > tol) & (y - box.y0 < reach),
        TOP: (box.y1 - y > tol) & (box.y1 - y < reach),
    }
    def reflect_x(px, wall):
        return 2 * (box.x0 if wall == LEFT else box.x1) - px

    def reflect_y(py, wall):
        return 2 * (box.y0 if wall == BOTTOM else box.y1) - py

    for wall in (LEFT, RIGHT):
        sel = near[wall]
        out_pos.append(np.column_stack([reflect_x(x[sel], wall), y[sel]]))
        out_src.append(idx[sel])
        out_walls.append(np.full(sel.sum(), wall))
    for wall in (BOTTOM, TOP):
        sel = near[wall]
        out_pos.append(np.column_stack([x[sel], reflect_y(y[sel], wall)]))
        out_src.append(idx[sel])
        out_walls.append(np.full(sel.sum(), wall))
    for xw in (LEFT, RIGHT):
        for yw in (BOTTOM, TOP):
            # corner images: particles off both walls and within reach of both (particles on
            # one wall are imaged across the other by the strip passes above)
            sel = near[xw] & near[yw]
            out_pos.append(np.column_stack([reflect_x(x[sel], xw), reflect_y(y[sel], yw)]))
            out_src.append(idx[sel])
            out_walls.append(np.full(sel.sum(), xw | yw))
    g = GhostSet(np.concatenate(out_pos), np.concatenate(out_src).astype(int),
                 np.concatenate(out_walls).astype(int), n)
    g.positions_source = positions[g.source]
    return g
