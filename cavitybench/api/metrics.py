"""The Table 1 metrics, computed the same way from any Solution.

The set follows de Vahl Davis (1983) and the seed's Table 1:

- ``nu_hot_mean``, ``nu_cold_mean``: mean wall Nusselt numbers *as the solver computes them*
  (its own consistent flux; not re-integrated here);
- ``nu_bar``: the cavity average of the horizontal heat flux, (1/A) int int (u T - dT/dx) dx dy,
  which is what de Vahl Davis tabulates as Nu-bar (compare like with like: it differs from the
  wall mean by the discretisation error only at steady state);
- ``nu_max``, ``nu_min`` with their y: extrema of the local hot-wall Nusselt number;
- ``u_max`` (with y) on the vertical mid-line x = 1/2; ``v_max`` (with x) on the horizontal
  mid-line y = A/2;
- ``psi_mid``: |psi| at the centre; ``psi_max``: max |psi| over the cavity, with its location.

Extrema are given twice: at the solver's own points (suffix ``_node``; as the seed reports them,
"no interpolation is made") and refined, the refined value being the default: by a quadratic fit
through the nodal extremum and its neighbours, or, where the solver gives its field between its
points (``FieldSet.line_function``: the finite elements, the spectral interpolant), by maximising
that field itself; likewise Nu_max on the solver's wall function (``Solution.wall_nu_function``)
and psi_max on its 2-D field (``FieldSet.field_function``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Scalar metric names in report order (the ``metrics`` object of ``run --json``).
SCALARS = ("nu_hot_mean", "nu_cold_mean", "nu_bar", "psi_mid")
#: Extremum metrics: name -> name of its location coordinate(s).
EXTREMA = {
    "nu_max": ("y",),
    "nu_min": ("y",),
    "u_max": ("y",),
    "v_max": ("x",),
    "psi_max": ("x", "y"),
}


#: Labels of the Table 1 quantities, in report order: (label, metric, its location keys).
QUANTITIES = (
    ("Nu hot mean", "nu_hot_mean", ()),
    ("Nu cold mean", "nu_cold_mean", ()),
    ("Nu bar (cavity)", "nu_bar", ()),
    ("Nu_max (y)", "nu_max", ("y",)),
    ("Nu_min (y)", "nu_min", ("y",)),
    ("u_max (y) at x=0.5", "u_max", ("y",)),
    ("v_max (x) at y=0.5", "v_max", ("x",)),
    ("|psi| mid", "psi_mid", ()),
    ("|psi|_max (x, y)", "psi_max", ("x", "y")),
)

#: The headline metrics of the trade-off and the plan: (label, metric).
HEADLINE = (("Nu hot mean", "nu_hot_mean"), ("u_max", "u_max"), ("v_max", "v_max"))


def metric_names() -> list[str]:
    """All metric keys, refined then nodal."""
    names = list(SCALARS)
    for name, coords in EXTREMA.items():
        names.append(name)
        names += [f"{name}_{c}" for c in coords]
    for name, coords in EXTREMA.items():
        names.append(f"{name}_node")
        names += [f"{name}_{c}_node" for c in coords]
    return names


@dataclass(frozen=True)
class Extremum:
    """An extremum at the nodes and refined."""

    value: float
    location: float
    value_node: float
    location_node: float


def parabola_vertex(s: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    """Vertex ``(s*, f*)`` of the parabola through three points (any spacing)."""
    (s0, s1, s2), (f0, f1, f2) = s, f
    # Divided differences: f = f1 + a (s - s1) + b (s - s1)(s - s0) in Newton form.
    d01 = (f1 - f0) / (s1 - s0)
    d12 = (f2 - f1) / (s2 - s1)
    b = (d12 - d01) / (s2 - s0)
    if b == 0.0:
        return float(s1), float(f1)
    # f(s) = f1 + d01 (s - s1) + b (s - s1)(s - s0);  f'(s*) = 0:
    s_star = (b * (s1 + s0) - d01) / (2 * b)
    f_star = f1 + d01 * (s_star - s1) + b * (s_star - s1) * (s_star - s0)
    return float(s_star), float(f_star)


def line_extremum(s, f, kind: str = "max", evaluate=None) -> Extremum:
    """Nodal and refined extremum of samples ``f`` at increasing points ``s``.

    Refined by the parabola through the nodal extremum and its two neighbours; or, when
    ``evaluate`` (the solver's field along the line, ``evaluate(array) -> array``) is given, by
    a bounded Brent search of that field between the two neighbours, so that the refined value
    is the extremum of the discrete solution itself (for P2 elements at Ra = 1e6 on 32^2 the
    parabola through three P2 nodes was off by +0.04 % in u_max and -0.05 % in v_max). An
    extremum at an end point (Nu_min at the top corner, say) is not refined: the refined value
    is the nodal one.
    """
    s = np.asarray(s, dtype=float)
    f = np.asarray(f, dtype=float)
    if s.size == 0 or not np.all(np.isfinite(f)):
        nan = math.nan
        return Extremum(nan, nan, nan, nan)
    k = int(np.argmax(f) if kind == "max" else np.argmin(f))
    node = (float(f[k]), float(s[k]))
    if 0 < k < s.size - 1 and evaluate is not None:
        return _refine_on(evaluate, s[k - 1], s[k + 1], kind, node)
    if 0 < k < s.size - 1:
        s_star, f_star = parabola_vertex(s[k - 1:k + 2], f[k - 1:k + 2])
        if s[k - 1] <= s_star <= s[k + 1]:
            return Extremum(f_star, s_star, *node)
    return Extremum(node[0], node[1], *node)


def _refine_on(evaluate, a: float, b: float, kind: str, node) -> Extremum:
    """The extremum of ``evaluate`` on [a, b]: the best of 65 samples, then a bounded Brent
    search within one sample spacing of it. Sampling first, because the field is smooth only
    piecewise (element by element: kinks at the nodes and where the line crosses an element
    edge), so one Brent search over [a, b] can settle on a kink."""
    # SciPy loads on first use (start-up: tests/test_startup.py)
    from scipy.optimize import minimize_scalar

    sign = -1.0 if kind == "max" else 1.0
    t = np.linspace(a, b, 65)
    vals = sign * np.asarray(evaluate(t), dtype=float)
    j = int(np.argmin(vals))
    lo, hi = t[max(j - 1, 0)], t[min(j + 1, t.size - 1)]
    res = minimize_scalar(lambda r: sign * float(evaluate(np.array([r]))[0]), bounds=(lo, hi),
                          method="bounded", options={"xatol": 1e-12})
    best_s, best = (float(res.x), float(res.fun)) if res.fun < vals[j] else (t[j], vals[j])
    if best < sign * node[0]:  # never worse than the node
        return Extremum(float(sign * best), float(best_s), *node)
    return Extremum(node[0], node[1], *node)


def field_maximum(x, y, f, radius_factor: float = 1.5):
    """Nodal and refined maximum of scattered samples in 2-D.

    Refinement: a quadratic through the nodal maximum (its value kept exactly) fitted by least
    squares to the nodes within ``radius_factor`` times the nearest-neighbour distance (the 8
    neighbours on a square grid); its vertex is used when the fit is concave and the vertex lies
    in that neighbourhood, else the nodal value stands. Keeping the nodal value exact means a
    maximum that sits on a node is returned unchanged.

    Returns
    -------
    (value, x, y), (value_node, x_node, y_node)
    """
    x, y, f = (np.asarray(a, dtype=float).ravel() for a in (x, y, f))
    k = int(np.argmax(f))
    node = (float(f[k]), float(x[k]), float(y[k]))
    d = np.hypot(x - x[k], y - y[k])
    spacing = np.min(d[d > 0]) if np.any(d > 0) else 0.0
    near = (d <= radius_factor * spacing) & (d > 0)
    if near.sum() >= 5 and spacing > 0:
        dx, dy = (x[near] - x[k]) / spacing, (y[near] - y[k]) / spacing
        A = np.column_stack([dx, dy, dx * dx, dx * dy, dy * dy])
        c, *_ = np.linalg.lstsq(A, f[near] - f[k], rcond=None)
        g = c[:2]
        H = np.array([[2 * c[2], c[3]], [c[3], 2 * c[4]]])
        if np.all(np.linalg.eigvalsh(H) < 0):
            p = np.linalg.solve(H, -g)
            if np.hypot(*p) <= radius_factor:
                value = f[k] + g @ p + 0.5 * p @ H @ p
                return (float(value), float(x[k] + p[0] * spacing),
                        float(y[k] + p[1] * spacing)), node
    return node, node


def maximum_on(f, node, start) -> tuple[float, float, float]:
    """The maximum of a smooth field ``f(x, y)`` near a nodal maximum: Nelder-Mead from the
    quadratic-fit estimate ``start`` (value, x, y), to 1e-12 in position; never worse than
    the node ``node`` (value, x, y)."""
    # SciPy loads on first use (start-up: tests/test_startup.py)
    from scipy.optimize import minimize

    res = minimize(lambda p: -float(f(p[0], p[1])), x0=np.array(start[1:]),
                   method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 0.0,
                                                  "maxiter": 2000})
    if np.isfinite(res.fun) and -res.fun >= node[0]:
        return float(-res.fun), float(res.x[0]), float(res.x[1])
    return node


def _finite_or_none(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def compute_metrics(solution, aspect: float = 1.0) -> dict[str, float | None]:
    """The Table 1 set from a Solution; every key present, None where a value does not exist.

    Parameters
    ----------
    solution : cavitybench.api.solver.Solution
    aspect : float
        H/L of the scene (the horizontal mid-line is y = aspect / 2).
    """
    out: dict[str, float | None] = {name: None for name in metric_names()}
    if solution is None:
        return out
    out["nu_hot_mean"] = _finite_or_none(solution.nu_hot_mean)
    out["nu_cold_mean"] = _finite_or_none(solution.nu_cold_mean)

    hot = solution.wall_nu.get("hot") if solution.wall_nu else None
    if hot is not None:
        hot_function = (solution.wall_nu_function or {}).get("hot")
        for name, kind in (("nu_max", "max"), ("nu_min", "min")):
            e = line_extremum(hot[0], hot[1], kind, hot_function)
            out[name], out[f"{name}_y"] = e.value, e.location
            out[f"{name}_node"], out[f"{name}_y_node"] = e.value_node, e.location_node

    fields = solution.fields
    if fields is not None:
        names = set(fields.names)
        if "qx" in names:
            out["nu_bar"] = fields.integrate("qx") / aspect
        if "u" in names:
            e = line_extremum(*fields.line("u", "y", 0.5), "max",
                              fields.line_function("u", "y", 0.5))
            out["u_max"], out["u_max_y"] = e.value, e.location
            out["u_max_node"], out["u_max_y_node"] = e.value_node, e.location_node
        if "v" in names:
            e = line_extremum(*fields.line("v", "x", aspect / 2), "max",
                              fields.line_function("v", "x", aspect / 2))
            out["v_max"], out["v_max_x"] = e.value, e.location
            out["v_max_node"], out["v_max_x_node"] = e.value_node, e.location_node
        if "psi" in names:
            # |psi|: the sign of psi is a convention (de Vahl Davis tabulates magnitudes).
            out["psi_mid"] = abs(float(fields.sample("psi", 0.5, aspect / 2)))
            x, y, psi = fields.points("psi")
            refined, node = field_maximum(x, y, np.abs(psi))
            function = fields.field_function("psi")
            if function is not None:
                refined = maximum_on(lambda px, py: np.abs(function(px, py)), node, refined)
            out["psi_max"], out["psi_max_x"], out["psi_max_y"] = refined
            out["psi_max_node"], out["psi_max_x_node"], out["psi_max_y_node"] = node
    return {k: _finite_or_none(v) for k, v in out.items()}
