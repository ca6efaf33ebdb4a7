"""Shared SPH numerics, written once for every SPH solver.

- :mod:`.kernels`: the quintic spline with its 2-D normalisation;
- :mod:`.ghosts`: mirror particles across the box walls (no-slip, temperature and buoyant
  pressure rules as affine maps) and periodic images;
- :mod:`.operators`: pair lists (k-d tree), the pair-weight formulas of the seed's operators
  (32), (34), (36), (37), (58)-(59), and those operators as CSR matrices (the grid solver builds
  them once);
- :mod:`.neighbours`: cell-linked-list pair search compiled with numba (moving particles rebuild
  it every step);
- :mod:`.pairsum`: compiled pair sums that apply the same operators straight from the pairs, and
  the pressure Poisson matrix assembled from pairs into CSR;
- :mod:`.shifting`: Fickian particle shifting; :mod:`.interpolation`: moment-corrected (linear
  MLS) interpolation and gradients at arbitrary points.

Nothing here loops over particles in Python: the loops are vectorised or compiled.
"""

from .ghosts import Box, GhostSet, MirrorMap, make_ghosts, periodic_ghosts
from .kernels import QuinticSpline
from .operators import ParticleOperators, pair_list

__all__ = ["Box", "GhostSet", "MirrorMap", "ParticleOperators", "QuinticSpline", "make_ghosts",
           "pair_list", "periodic_ghosts"]
