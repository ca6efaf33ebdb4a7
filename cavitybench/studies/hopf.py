"""`cavitybench hopf`: the limit cycle's amplitude and frequency just past the onset (issue 33).

Near a supercritical Hopf bifurcation at Ra_c the limit cycle's amplitude A grows as
sqrt(Ra - Ra_c) and its angular frequency tends to the critical pair's omega_c (normal form:
Guckenheimer & Holmes 1983, *Nonlinear Oscillations, Dynamical Systems, and Bifurcations of
Vector Fields*, section 3.4). So A^2 against Ra is a straight line through (Ra_c, 0). The study
runs the limit cycle (the cycle output of a transient scene) at a few Ra past the onset and
checks that picture against the onset found from the eigenvalues:

- the intercept Ra_H of the least-squares line through (Ra, A^2), with its 95 % bar from the
  fit (Student-t on n - 2 degrees of freedom);
- omega_H: the cycle frequencies' line in Ra, at Ra_H;
- the onset they are judged against: the runs' own leading eigenvalues where the solver starts
  from its steady state (the spectral solver's ``start = perturbed`` records it: the same
  discretisation), their growth rate's line in Ra crossing zero; and the store's onset study
  or the literature's (:func:`cavitybench.studies.onset.physical_onset`).

The targets of issue 33: Ra_H within 1 % of Ra_c, omega_H within 0.5 % of omega_c. A
negative slope, or an intercept below the onset beyond its bar, says the bifurcation is
subcritical; its hysteresis would need runs started from the cycle below Ra_c, which no
solver offers yet.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from cavitybench.base.errors import InputError
from cavitybench.harness.runner import Case
from cavitybench.numerics.steady import coverage_factor
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.scenes import cycle_scene

#: The targets of issue 33: relative distance of the intercept from Ra_c, and of the
#: frequency's limit from omega_c.
RA_TARGET, OMEGA_TARGET = 0.01, 0.005

#: Options of a solver's runs unless given: the spectral solver starts from its steady state
#: perturbed along the leading eigenvector (5 % of the steady psi: saturated in about a time
#: unit at 2.15e6, conducting) at its default time step.
DEFAULT_OPTIONS = {"spectral": {"start": "perturbed", "perturbation": 0.05, "cfl": 0.5}}


def line_fit(x, y) -> dict:
    """Least-squares line y = a + b x: a, b, their covariance (None with two points) and the
    residuals."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    X = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    res = y - X @ coef
    cov = None
    if x.size > 2:
        s2 = float(res @ res) / (x.size - 2)
        cov = s2 * np.linalg.inv(X.T @ X)
    return {"a": float(coef[0]), "b": float(coef[1]), "cov": cov, "residuals": res}


def zero_of(fit: dict, n: int) -> tuple[float, float | None]:
    """The zero x0 = -a / b of a :func:`line_fit` and its 95 % bar (first-order propagation
    of the covariance, Student-t on n - 2 degrees of freedom); bar None with two points."""
    a, b = fit["a"], fit["b"]
    x0 = -a / b
    if fit["cov"] is None:
        return x0, None
    grad = np.array([-1.0 / b, a / b ** 2])
    sd = math.sqrt(max(float(grad @ fit["cov"] @ grad), 0.0))
    return x0, coverage_factor(n - 1) * sd


def at(fit: dict, x: float, n: int) -> tuple[float, float | None]:
    """The fitted line's value at ``x`` and its 95 % bar."""
    value = fit["a"] + fit["b"] * x
    if fit["cov"] is None:
        return value, None
    g = np.array([1.0, x])
    return value, coverage_factor(n - 1) * math.sqrt(max(float(g @ fit["cov"] @ g), 0.0))


def hopf_result(rows: list[dict], onset: tuple | None = None) -> dict:
    """The study's numbers from its rows (any order): per-Ra points, the A^2 line's
    intercept, omega at it, the eigenvalue onset of the runs themselves, and the verdicts.
    ``onset``: (Ra_c, source, omega_c or None) known from elsewhere."""
    pts = sorted((float(r["ra"]), r) for r in rows)
    cyc = [(ra, r) for ra, r in pts if r.get("cycle_amplitude") is not None]
    out = {"points": [], "ra_h": None, "ra_h_u": None, "omega_h": None, "omega_h_u": None,
           "slope": None, "own": None, "onset": onset, "checks": []}
    for ra, r in pts:
        eig = (r.get("run_extra") or {}).get("eigenvalue")
        out["points"].append({"ra": ra, "key": r["key"], "status": r["status"],
                              "amplitude": r.get("cycle_amplitude"),
                              "amplitude_u": (r.get("uncertainty") or {}).get("cycle_amplitude"),
                              "omega": r.get("cycle_frequency"),
                              "omega_u": (r.get("uncertainty") or {}).get("cycle_frequency"),
                              "nu": r.get("nu_hot_mean"), "eigenvalue": eig})
    eigs = [(p["ra"], p["eigenvalue"]) for p in out["points"] if p["eigenvalue"]]
    if len(eigs) >= 2:
        growth = line_fit([e[0] for e in eigs], [e[1][0] for e in eigs])
        ra_c, ra_c_u = zero_of(growth, len(eigs))
        omega_c, omega_c_u = at(line_fit([e[0] for e in eigs], [abs(e[1][1]) for e in eigs]),
                                ra_c, len(eigs))
        out["own"] = {"ra_c": ra_c, "ra_c_u": ra_c_u, "omega_c": omega_c,
                      "omega_c_u": omega_c_u}
    if len(cyc) < 2:
        return out
    ras = [ra for ra, _ in cyc]
    a2 = line_fit(ras, [r["cycle_amplitude"] ** 2 for _, r in cyc])
    out["slope"] = a2["b"]
    out["ra_h"], out["ra_h_u"] = zero_of(a2, len(cyc))
    out["omega_h"], out["omega_h_u"] = at(line_fit(ras, [r["cycle_frequency"] for _, r in cyc]),
                                          out["ra_h"], len(cyc))
    judges = []
    if out["own"] is not None:
        judges.append(("the runs' own eigenvalues", out["own"]["ra_c"], out["own"]["omega_c"]))
    if onset is not None:
        judges.append((onset[1], onset[0], onset[2]))
    for source, ra_c, omega_c in judges:
        d_ra = out["ra_h"] / ra_c - 1
        check = {"against": source, "ra_c": ra_c, "ra_error": d_ra,
                 "ra_ok": abs(d_ra) <= RA_TARGET, "omega_c": omega_c, "omega_error": None,
                 "omega_ok": None}
        if omega_c:
            check["omega_error"] = out["omega_h"] / omega_c - 1
            check["omega_ok"] = abs(check["omega_error"]) <= OMEGA_TARGET
        out["checks"].append(check)
    out["kind"] = bifurcation_kind(out)
    return out


def bifurcation_kind(res: dict) -> str:
    """'supercritical' when A^2 grows with Ra and its line meets zero at the onset (within the
    intercept's bar or the 1 % target); 'subcritical' when it falls, or meets zero below the
    onset beyond both; 'undecided' without an onset to compare."""
    if res["slope"] is None:
        return "undecided"
    if res["slope"] <= 0:
        return "subcritical"
    if not res["checks"]:
        return "undecided"
    ra_c = res["checks"][0]["ra_c"]
    room = max(res["ra_h_u"] or 0.0, RA_TARGET * ra_c)
    return "subcritical" if res["ra_h"] < ra_c - room else "supercritical"


@dataclasses.dataclass
class HopfStudy(Study):
    """The limit cycle at a few Ra just past the onset, one solver and resolution.

    Parameters
    ----------
    ras : list of float
        At least two Rayleigh numbers past the onset (four or five for a fit with a bar).
    solver, resolution, options :
        The runs; the options given go over :data:`DEFAULT_OPTIONS` (the spectral solver
        from its perturbed steady state: it records the leading eigenvalue it starts along
        and reaches the cycle in few periods).
    pr, aspect, horizontal_walls :
        The scene besides Ra.
    t_end, history_interval, cycle_tol :
        Of each run's scene (:func:`~cavitybench.studies.scenes.cycle_scene`). Close to the
        onset the cycle is approached at twice the small growth rate, slowly, so ``t_end``
        is generous: a run stops once settled.
    """

    ras: list = dataclasses.field(default_factory=lambda: [2.12e6, 2.13e6, 2.14e6, 2.15e6])
    solver: str = "spectral"
    resolution: int = 32
    options: dict = dataclasses.field(default_factory=dict)
    pr: float = 0.71
    aspect: float = 1.0
    horizontal_walls: str = "conducting"
    t_end: float = 10.0
    history_interval: float = 2e-5
    cycle_tol: float = 1e-5

    kind = "hopf"
    answer_tables = ("Hopf consistency",)

    def __post_init__(self):
        cls = registry.get_solver_class(self.solver)
        if "transient" not in cls.capabilities.modes:
            raise InputError("--solver", self.solver, "a solver with a transient mode")
        self.options = {**DEFAULT_OPTIONS.get(self.solver, {}), **self.options}
        cls.resolve_options(self.options)  # checked now
        self.ras = sorted(float(r) for r in self.ras)
        if len(set(self.ras)) < 2:
            raise InputError("--ra", self.ras, "at least two different Rayleigh numbers")
        for ra in self.ras:
            self._scene(ra)  # every scene's fields checked now

    def _scene(self, ra: float):
        return cycle_scene(ra, self.pr, self.aspect, self.horizontal_walls, self.t_end,
                           self.history_interval, self.cycle_tol)

    def stem(self) -> str:
        return f"hopf-{self.solver}-{self.horizontal_walls}"

    def cases(self) -> list:
        return [Case(self.solver, self._scene(ra), self.resolution, self.options)
                for ra in self.ras]

    @classmethod
    def render(cls, record, store) -> Report:
        from cavitybench.studies.onset import physical_onset

        p = record.params
        onset = physical_onset(p, store, with_frequency=True)
        res = hopf_result(store.records(record.keys), onset)
        return hopf_report(p, res)


def _pm(value, u, digits: int = 6) -> str:
    if value is None:
        return "—"
    return f"{value:.{digits}g}" + ("" if u is None else f" ± {u:.2g}")


def hopf_report(p: dict, res: dict) -> Report:
    """Tables and figure of a Hopf study from :func:`hopf_result`."""
    runs = []
    for q in res["points"]:
        eig = q["eigenvalue"]
        runs.append([f"{q['ra']:.6g}", q["status"], _pm(q["amplitude"], q["amplitude_u"]),
                     "—" if q["amplitude"] is None else f"{q['amplitude'] ** 2:.6g}",
                     _pm(q["omega"], q["omega_u"], 7), _pm(q["nu"], None, 7),
                     "—" if not eig else f"{eig[0]:.4g} ± {abs(eig[1]):.6g}i", q["key"]])
    checks = []
    for c in res["checks"]:
        checks.append([c["against"], f"{c['ra_c']:.6g}", _pm(res["ra_h"], res["ra_h_u"]),
                       f"{100 * c['ra_error']:+.3f} %", "yes" if c["ra_ok"] else "NO",
                       "—" if c["omega_c"] is None else f"{c['omega_c']:.6g}",
                       _pm(res["omega_h"], res["omega_h_u"]),
                       "—" if c["omega_error"] is None else f"{100 * c['omega_error']:+.3f} %",
                       "—" if c["omega_ok"] is None else ("yes" if c["omega_ok"] else "NO")])
    intro = [(f"{p['solver']} {p['resolution']}, Pr = {p['pr']:g}, aspect {p['aspect']:g}, "
              f"{p['horizontal_walls']} horizontal walls; each run marches to its limit cycle "
              f"(successive cycles agree within {p['cycle_tol']:g}). For a supercritical Hopf "
              "bifurcation A^2 is linear in Ra and vanishes at the onset; the cycle's "
              "frequency tends to the critical pair's.")]
    if res["ra_h"] is not None:
        intro.append(f"A^2 line: intercept Ra_H = {_pm(res['ra_h'], res['ra_h_u'])}, slope "
                     f"{res['slope']:.4g} per unit Ra; omega at Ra_H = "
                     f"{_pm(res['omega_h'], res['omega_h_u'])}. The bifurcation is "
                     f"{res.get('kind', 'undecided')}. Bars: 95 % from the fits (Student-t); "
                     "they leave out the runs' own discretisation error.")
    if res.get("kind") == "subcritical":
        intro.append("Subcritical: the cycle should then also exist below Ra_c (hysteresis); "
                     "showing it needs runs started from the cycle below the onset, which no "
                     "solver offers yet.")
    tables = [Table("Hopf consistency", [
        "onset from", "Ra_c", "Ra_H (A^2 = 0)", "difference", f"within {100 * RA_TARGET:g} %",
        "omega_c", "omega at Ra_H", "difference", f"within {100 * OMEGA_TARGET:g} %"], checks),
              Table("Limit cycle per Ra", [
                  "Ra", "status", "amplitude A", "A^2", "omega", "mean Nu",
                  "leading eigenvalue at the start", "run key"], runs)]
    fig = plots.hopf(res, f"Hopf consistency: {p['solver']} {p['resolution']}, "
                          f"{p['horizontal_walls']} walls")
    return Report(title=f"cavitybench Hopf consistency: {p['solver']}, "
                        f"{p['horizontal_walls']} walls, Pr = {p['pr']:g}",
                  intro=intro, tables=tables, figures=[] if fig is None else [fig])
