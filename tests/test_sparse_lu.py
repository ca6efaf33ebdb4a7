"""Fill-reducing orders and the ordered SuperLU factors (cavitybench.numerics.sparse_lu)."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from cavitybench.numerics.sparse_lu import (SymmetricOrderLU, factorise_ordered,
                                            grid_nested_dissection)


@pytest.mark.parametrize("nx,ny,width,stride", [(7, 5, 2, 1), (41, 41, 2, 1), (33, 65, 2, 1),
                                                (25, 25, 1, 2), (49, 17, 1, 2), (3, 3, 1, 2)])
def test_nested_dissection_orders_every_node_once(nx, ny, width, stride):
    order = grid_nested_dissection(nx, ny, width=width, stride=stride)
    assert np.array_equal(np.sort(order), np.arange(nx * ny))


def test_stride_puts_every_separator_on_a_vertex_line():
    """With stride 2 the last nodes of the order (the top separator) are one whole line of
    even index: on the P2 node grid a vertex line, which no element crosses."""
    nx = ny = 33
    order = grid_nested_dissection(nx, ny, width=1, stride=2)
    top = order[-ny:]
    i, j = np.divmod(top, ny)
    assert np.all(i == i[0]) and i[0] % 2 == 0 and np.array_equal(np.sort(j), np.arange(ny))


def _fem_jacobian(n=12, ra=1e5):
    from cavitybench_solvers.fem.discretisation import TaylorHood

    m = TaylorHood(n, ra, 0.71)
    z = m.conduction_state() + 0.01 * np.random.default_rng(1).standard_normal(m.N)
    return m, m.jacobian_free(z)


def test_fem_order_fills_less_than_colamd_and_solves_alike():
    """The FEM's nested-dissection order of its free DOFs (the matrix as Newton factorises
    it) gives fewer nonzeros in L + U than SuperLU's own COLAMD order on the same matrix, and
    the same solution (measured at 12^2: 0.30M against 0.50M)."""
    m, A = _fem_jacobian()
    b = A @ np.random.default_rng(2).standard_normal(A.shape[0])  # a consistent right side
    ordered = SymmetricOrderLU(A)
    colamd = spla.splu(A)
    assert ordered.fill < 0.8 * (colamd.L.nnz + colamd.U.nnz)
    x = ordered.solve(b)
    assert np.linalg.norm(A @ x - b) <= 1e-11 * np.linalg.norm(b)
    assert np.linalg.norm(A @ colamd.solve(b) - b) <= 1e-11 * np.linalg.norm(b)
    # the global numbering (no order) fills far more: the order is what does it
    back = np.argsort(m.free_order)
    natural = SymmetricOrderLU(A.tocsr()[back][:, back].tocsc())
    assert ordered.fill < 0.5 * natural.fill


def test_factorise_ordered_takes_and_returns_the_matrix_own_order():
    m, A = _fem_jacobian(8)
    rng = np.random.default_rng(3)
    perm = rng.permutation(A.shape[0])
    B = A.tocsr()[perm][:, perm].tocsc()  # a scrambled copy; perm^-1 restores the order
    solve = factorise_ordered(B, np.argsort(perm))
    b = B @ rng.standard_normal(A.shape[0])
    assert np.linalg.norm(B @ solve(b) - b) <= 1e-9 * np.linalg.norm(b)
