"""Metrics on analytic fields whose extrema lie between nodes."""

import numpy as np
import pytest

from cavitybench.api.fields import TensorGridFields
from cavitybench.api.metrics import compute_metrics, field_maximum, line_extremum, parabola_vertex
from cavitybench.api.solver import RunInfo, Solution, Status


def test_parabola_vertex_is_exact_for_a_parabola_on_uneven_points():
    s = np.array([0.1, 0.25, 0.45])
    f = 3.0 - 2.0 * (s - 0.3) ** 2
    assert parabola_vertex(s, f) == pytest.approx((0.3, 3.0), abs=1e-14)


def test_line_extremum_between_nodes_refined_beats_nodal():
    s = np.linspace(0, 1, 21)
    f = np.cos(2 * (s - 0.4237))  # maximum 1 at s = 0.4237, off the nodes (h = 0.05)
    e = line_extremum(s, f, "max")
    assert e.location_node == pytest.approx(0.4)
    assert abs(e.location - 0.4237) < 1e-3 < abs(e.location_node - 0.4237)
    # the parabola's interpolation error is O(h^3 f'''): 2e-6 here, against 1e-3 at the node
    assert abs(e.value - 1) < 1e-5 and abs(e.value_node - 1) > 1e-3


def test_line_extremum_on_the_solvers_own_function_finds_a_maximum_beside_a_kink():
    """Piecewise quadratic with a kink at the nodal maximum s = 0.5 and its true maximum at
    s = 0.47 inside the left piece: the parabola through three nodes misses it, the search on
    the function itself finds it to 1e-9."""
    def f(s):
        s = np.asarray(s, dtype=float)
        return np.where(s < 0.5, 1.0 - 40.0 * (s - 0.47) ** 2, 0.964 - 2.0 * (s - 0.5))
    s = np.linspace(0.0, 1.0, 11)
    plain = line_extremum(s, f(s))
    exact = line_extremum(s, f(s), evaluate=f)
    assert exact.value == pytest.approx(1.0, abs=1e-9)
    assert exact.location == pytest.approx(0.47, abs=1e-5)
    assert abs(plain.value - 1.0) > 1e-2
    assert exact.value_node == plain.value_node == pytest.approx(0.964)
    mins = line_extremum(s, -f(s), "min", evaluate=lambda t: -f(t))
    assert mins.value == pytest.approx(-1.0, abs=1e-9)


def test_line_extremum_at_end_point_is_not_refined():
    s = np.linspace(0, 1, 11)
    e = line_extremum(s, 1 + s, "min")
    assert (e.value, e.location) == (1.0, 0.0) == (e.value_node, e.location_node)


def test_field_maximum_refined_in_2d():
    x, y = np.meshgrid(np.linspace(0, 1, 41), np.linspace(0, 1, 41), indexing="ij")
    f = 5 - (x - 0.3127) ** 2 - 2 * (y - 0.6481) ** 2
    (v, xm, ym), (vn, xn, yn) = field_maximum(x, y, f)
    assert (xm, ym) == pytest.approx((0.3127, 0.6481), abs=1e-9)
    assert v == pytest.approx(5, abs=1e-12)
    assert (xn, yn) == pytest.approx((0.325, 0.65))  # the nearest nodes (spacing 0.025)


def _analytic_solution(n=33):
    x = np.linspace(0, 1, n)
    y = np.linspace(0, 1, n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    u = np.sin(np.pi * Y) * np.exp(-((Y - 0.7123) ** 2) / 0.02) * np.ones_like(X)
    v = 2 * np.sin(np.pi * X) * np.exp(-((X - 0.1777) ** 2) / 0.01) * np.ones_like(Y)
    psi = -np.sin(np.pi * X) * np.sin(np.pi * Y)
    T = 1 - X
    qx = 1.5 + 0 * X
    fields = TensorGridFields(x, y, {"u": u, "v": v, "T": T, "psi": psi, "qx": qx})
    nu = 2 + np.cos(3 * (y - 0.2049))
    return Solution("analytic", n, 1 / n, RunInfo(Status.CONVERGED), nu_hot_mean=2.5,
                    nu_cold_mean=2.5, wall_nu={"hot": (y, nu), "cold": (y, nu)}, fields=fields)


def test_compute_metrics_on_analytic_fields():
    m = compute_metrics(_analytic_solution())
    yy = np.linspace(0, 1, 200001)
    u_line = np.sin(np.pi * yy) * np.exp(-((yy - 0.7123) ** 2) / 0.02)
    assert m["u_max"] == pytest.approx(u_line.max(), rel=1e-4)
    assert m["u_max_y"] == pytest.approx(yy[u_line.argmax()], abs=2e-3)
    assert abs(m["u_max_node"] - u_line.max()) > abs(m["u_max"] - u_line.max())
    v_line = 2 * np.sin(np.pi * yy) * np.exp(-((yy - 0.1777) ** 2) / 0.01)
    # a narrow peak (width 0.1, three nodes across): the fit is good to O(h^3), not 1e-4
    assert m["v_max"] == pytest.approx(v_line.max(), rel=3e-3)
    assert abs(m["v_max_node"] - v_line.max()) > 2 * abs(m["v_max"] - v_line.max())
    assert m["v_max_x"] == pytest.approx(yy[v_line.argmax()], abs=2e-3)
    assert m["nu_max"] == pytest.approx(3.0, abs=1e-4)
    assert m["nu_max_y"] == pytest.approx(0.2049, abs=1e-3)
    # the minimum of the cosine lies beyond y = 1: the end point, not refined
    assert (m["nu_min"], m["nu_min_y"]) == pytest.approx((2 + np.cos(3 * (1 - 0.2049)), 1.0))
    assert m["psi_mid"] == pytest.approx(1.0, abs=1e-12)
    assert m["psi_max"] == pytest.approx(1.0, abs=1e-12)
    assert (m["psi_max_x"], m["psi_max_y"]) == pytest.approx((0.5, 0.5))
    assert m["nu_bar"] == pytest.approx(1.5)
    assert (m["nu_hot_mean"], m["nu_cold_mean"]) == (2.5, 2.5)


def test_failed_solution_gives_none_not_nan():
    sol = Solution.failed("x", 5, Status.DIVERGED, "NaN at step 3")
    m = compute_metrics(sol)
    assert all(v is None for v in m.values())


def test_line_between_node_lines_is_interpolated():
    x = np.linspace(0, 1, 12)  # 0.5 is not a node
    X, Y = np.meshgrid(x, x, indexing="ij")
    f = TensorGridFields(x, x, {"u": X ** 2 + Y})
    s, val = f.line("u", "y", 0.5)
    assert np.allclose(val, 0.25 + x, atol=1e-12)
