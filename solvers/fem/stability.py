"""Linear stability of a steady FEM solution: the rightmost eigenvalues of -J v = lambda M v.

The transient discretisation is M dz/dt + R(z) = 0 (:mod:`.transient`: M the P2 velocity and
temperature mass, zero on the pressure, which is algebraic), so the linearised dynamics about
a steady state z0 are M dv/dt = -J(z0) v on the free (non-Dirichlet) degrees of freedom. The
pencil's zero mass rows (continuity) give infinite eigenvalues, which shift-invert Arnoldi
never returns (:mod:`cavitybench.numerics.eigen`). The mesh has no symmetry reduction: both symmetry
classes of the cavity are in the one search.
"""

from __future__ import annotations

import numpy as np

from cavitybench.numerics.eigen import default_shifts, search
from cavitybench.numerics.sparse_lu import SymmetricOrderLU


def pencil(model, z: np.ndarray):
    """(-J, M) on the free degrees of freedom (in the model's ``free_order``), sparse."""
    M = model.assembly.free_block(model.assembly.pattern_data(model.mass_matrix()))
    return (-model.jacobian_free(z)).tocsc(), M.tocsr()


def leading_eigenvalues(model, z: np.ndarray, ra: float, shifts=None, k: int = 10,
                        keep: int = 6) -> dict:
    """The rightmost eigenvalues at the steady state ``z`` (one class, "full")."""
    shifts = default_shifts(ra, model.pr) if shifts is None else shifts
    # the pencil comes in the Newton matrix's nested-dissection order: factorised in it
    return search({"full": lambda: pencil(model, z)}, shifts, k, keep,
                  factorise=SymmetricOrderLU)
