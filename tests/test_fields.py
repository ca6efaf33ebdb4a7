"""Field sets (cavitybench.api.fields): sampling tensor-grid fields."""

import subprocess
import sys
import textwrap

import numpy as np

from cavitybench.api.fields import TensorGridFields


def _fields():
    x = np.linspace(0.0, 1.0, 21)
    y = np.linspace(0.0, 1.0, 11) ** 1.2
    f = np.sin(3 * x)[:, None] * np.cos(2 * y)[None, :] + x[:, None] * y[None, :] ** 2
    return TensorGridFields(x, y, {"f": f}), x, y, f


def test_sampling_on_nodes_returns_the_nodal_values_the_spline_has_there():
    F, x, y, f = _fields()
    pts_x, pts_y = x[[0, 10, 20, 7]], y[[0, 4, 10, 3]]
    on = F.sample("f", pts_x, pts_y)
    assert np.array_equal(on, f[[0, 10, 20, 7], [0, 4, 10, 3]])
    spline = F._spline("f")(pts_x, pts_y, grid=False)
    assert np.allclose(on, spline, rtol=0, atol=1e-13)
    # a point off the nodes: the bicubic spline answers for all
    px, py = np.array([x[3], 0.512]), np.array([y[2], 0.3])
    assert np.array_equal(F.sample("f", px, py), F._spline("f")(px, py, grid=False))


def test_a_small_fd_run_does_not_import_scipy_interpolate():
    """The cost of starting: a run whose samples fall on nodes (fd, odd resolution: the
    centre is a node) never imports SciPy's interpolate package (0.18 s, with scipy.special
    and scipy.optimize)."""
    code = textwrap.dedent("""
        import sys
        from cavitybench.harness.runner import Case, run_case
        from cavitybench.api.scene import Scene
        row, _, _ = run_case(Case("fd", Scene(ra=1e3), 11))
        assert row["status"] == "converged" and row["psi_mid"] > 0
        print("scipy.interpolate" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False"
