"""Mirror (ghost) particles across the straight walls of a box (Morris, Fox & Zhu 1997).

Every particle within the kernel support of a wall gets a mirror image across it, and one
across the corner (double reflection) when it is near two walls. A particle that sits on a wall
is not mirrored across that wall (it would coincide with its image). The ghost values are
affine maps of the particle values, :class:`MirrorMap` ``ghost = S @ values + c``:

- velocity, no slip: u_ghost = -u_source across one wall; corner ghosts compose the two
  reflections (+u_source);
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
    positions_source: np.ndarray  # (m, 2) positions of the mirrored particles

    @property
    def size(self) -> int:
        return self.source.size

    def _selection(self, signs) -> sp.csr_matrix:
        m = self.size
        return sp.csr_matrix((np.broadcast_to(signs, (m,)).astype(float),
                              (np.arange(m), self.source)), shape=(m, self.n_particles))

    def velocity_signs(self) -> np.ndarray:
        """(-1)^(walls crossed) per ghost: the no-slip factor of :meth:`velocity_map`."""
        crossings = sum(((self.walls & w) != 0).astype(int) for w in (LEFT, RIGHT, BOTTOM, TOP))
        return (-1.0) ** crossings

    def velocity_map(self) -> MirrorMap:
        """No slip: each reflection negates the velocity, u_ghost = -u_source across one wall.

        A corner ghost is reflected across two walls, so it carries +u_source: the odd-odd
        extension, smooth across both walls (a plain -u there puts a kink into the corner).
        """
        return MirrorMap(self._selection(self.velocity_signs()), np.zeros(self.size))

    def temperature_map(self, wall_temperature: dict, box: "Box | None" = None) -> MirrorMap:
        """T across each wall crossed: Dirichlet 2 T_w - T, adiabatic T.

        Parameters
        ----------
        wall_temperature : dict
            ``{LEFT: T_w, RIGHT: ..., BOTTOM: ..., TOP: ...}``, each a number, a callable
            ``T_w(x, y)`` evaluated at the foot of the reflection on that wall, or None
            (adiabatic).
        box : Box
            The walls' positions (default the unit square).
        """
        box = box or Box()
        pos = self.positions_source.copy()
        sign = np.ones(self.size)
        const = np.zeros(self.size)
        # Corner ghosts compose two reflections: across the horizontal wall first (foot at the
        # source's x), then across the vertical wall (foot at the reflected y).
        for wall, axis, at in ((BOTTOM, 1, box.y0), (TOP, 1, box.y1), (LEFT, 0, box.x0),
                               (RIGHT, 0, box.x1)):
            hit = (self.walls & wall) != 0
            if not np.any(hit):
                continue
            foot = pos[hit].copy()
            foot[:, axis] = at
            pos[hit, axis] = 2 * at - pos[hit, axis]
            tw = wall_temperature.get(wall)
            if tw is None:
                continue
            value = tw(foot[:, 0], foot[:, 1]) if callable(tw) else np.full(hit.sum(), float(tw))
            const[hit] = 2 * value - const[hit]  # T_new = 2 T_w - T_old on the affine map
            sign[hit] = -sign[hit]
        return MirrorMap(self._selection(sign), const)

    def pressure_map(self, buoyancy: float, temperature: "MirrorMap | None" = None) -> MirrorMap:
        """p_ghost = p_source + Ra Pr (T_f - 1/2) (y_ghost - y_source).

        With ``temperature`` None, T_f = T_source (the buoyancy at the fluid particle). Given
        the temperature mirror map, T_f = (T_source + T_ghost) / 2: the trapezoidal rule of the
        hydrostatic integral, exact for a temperature linear in y (so a stably stratified
        fluid at rest is a discrete equilibrium).
        """
        dy = self.positions[:, 1] - self.positions_source[:, 1]
        S_T = sp.csr_matrix((buoyancy * dy, (np.arange(self.size), self.source)),
                            shape=(self.size, self.n_particles))
        c = -0.5 * buoyancy * dy
        if temperature is not None:
            D = sp.diags(buoyancy * dy)
            S_T = (0.5 * S_T + 0.5 * (D @ temperature.S)).tocsr()
            c = c + 0.5 * buoyancy * dy * temperature.c
        return MirrorMap(self._selection(1.0), c, S_T)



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
    # strictly inside the support: an image at exactly the support radius has W = 0
    lim = reach * (1 - 1e-9)
    near = {
        LEFT: (x - box.x0 > tol) & (x - box.x0 < lim),
        RIGHT: (box.x1 - x > tol) & (box.x1 - x < lim),
        BOTTOM: (y - box.y0 > tol) & (y - box.y0 < lim),
        TOP: (box.y1 - y > tol) & (box.y1 - y < lim),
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
    source = np.concatenate(out_src).astype(int)
    return GhostSet(np.concatenate(out_pos), source, np.concatenate(out_walls).astype(int), n,
                    positions[source])


def periodic_ghosts(positions: np.ndarray, box: Box, reach: float) -> GhostSet:
    """Periodic images (both directions) of every particle within ``reach`` of a side.

    The images carry no wall flags, so every mirror map copies the source value unchanged
    (velocity, temperature; the buoyant pressure rule needs Ra = 0 in a periodic box).
    """
    x, y = positions[:, 0], positions[:, 1]
    Lx, Ly = box.x1 - box.x0, box.y1 - box.y0
    idx = np.arange(positions.shape[0])
    shifts_x = {0.0: np.ones_like(x, bool), Lx: x - box.x0 < reach, -Lx: box.x1 - x < reach}
    shifts_y = {0.0: np.ones_like(y, bool), Ly: y - box.y0 < reach, -Ly: box.y1 - y < reach}
    out_pos, out_src = [], []
    for sx, mx in shifts_x.items():
        for sy, my in shifts_y.items():
            if sx == 0.0 and sy == 0.0:
                continue
            sel = mx & my
            out_pos.append(np.column_stack([x[sel] + sx, y[sel] + sy]))
            out_src.append(idx[sel])
    source = np.concatenate(out_src).astype(int)
    return GhostSet(np.concatenate(out_pos), source, np.zeros(source.size, int),
                    positions.shape[0], positions[source])
