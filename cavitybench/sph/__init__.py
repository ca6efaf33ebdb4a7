"""Shared SPH numerics: kernel, pair lists, mirror (ghost) particles, operators as CSR matrices.

Written once for every SPH solver: the grid ISPH solver builds its operators once (stationary
particles); a Lagrangian solver rebuilds them from a new pair list each step. Nothing here
loops over particles in Python: pairs come from a k-d tree and every operator is assembled
from pair arrays straight into a sparse matrix.
"""

from .ghosts import Box, GhostSet, MirrorMap, make_ghosts
from .kernels import QuinticSpline
from .operators import ParticleOperators, pair_list

__all__ = ["Box", "GhostSet", "MirrorMap", "ParticleOperators", "QuinticSpline", "make_ghosts",
           "pair_list"]
