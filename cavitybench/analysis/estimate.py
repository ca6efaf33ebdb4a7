"""The discretisation error of a single run, from a companion run at a coarser resolution.

Every steady run of an algebraically converging solver gets, by default, a companion solve
of the same case with h doubled (:meth:`~cavitybench.api.solver.Solver.companion_resolution`)
and from the pair a two-grid grid convergence index for every metric (Roache 1997, eq. 3.6;
Celik et al. 2008):

    u = Fs |f_h - f_2h| / (r^p - 1),   r = h_2h / h_h,   Fs = 3,

with the solver's formal order p (:attr:`~cavitybench.api.solver.Solver.formal_order`): with
the order assumed rather than observed, Roache's safety factor for two grids is 3, and the
interval is read at about 95 %. A stored ladder's three-grid GCI with Fs = 1.25
(:func:`cavitybench.analysis.uncertainty.ladder_uncertainties`) serves only rows without an
estimate of their own (:func:`cavitybench.analysis.uncertainty.combined`).

The order is assumed, not known, and on a coarse grid convergence is often slower than
formal. Where the companion's own companion (h x 4) is cheap, a deterministic solver runs it
too (:attr:`~cavitybench.api.solver.Solver.checks_order`), and the three runs test the
assumption: where they converge monotonically at an observed order below the asymptotic
range of the assumed one (below 0.7 p, the tolerance of the refinement study's check), the
bar takes the observed order instead, floored at 0.5 (:data:`ORDER_FLOOR`), with Fs still 3.
That is the order Oberkampf & Roy (2010, Verification and Validation in Scientific
Computing, ch. 8) take, min(max(0.5, p_obs), p_formal). They drop Fs to 1.25 where p_obs
is within 10 % of formal; here the check only ever widens a bar. Fs = 1.25 at the observed
order was tried on the triples in the coverage study's store, which are coarse, and it lost
coverage: seven covered values of fd, fem and grid-isph became misses.

A companion too coarse for the flow may not converge where the run does: then one at
h x 4/3 is tried, and for a solver whose repeats are realisations of a noisy march, that one
on its next realisation (:func:`cavitybench.harness.runner.companion_cases`). Where none
converges, the bar is the solver's own alone and says so.

A march to a steady state costs mostly the time to get there, and a companion marched from
rest takes about as long as its run. Where the solver says so
(:meth:`~cavitybench.api.solver.Solver.companion_start`: Lagrangian ISPH from Ra Pr = 3.3e5),
the companion starts from the run's own fields instead, and has only to relax from the run's
discretisation to its own; the kind of each bar names that start.

An exponentially converging solver (spectral) is compared with its run 16 degrees lower:
u = |f_N - f_(N-16)|, a bound, since degree N's error is far below degree N - 16's.

A solver's own uncertainty (the batch-means noise of a time average) is combined with the
discretisation part in quadrature. Each value's kind says which were used.
"""

from __future__ import annotations

import math

from cavitybench.analysis.convergence import ORDER_TOLERANCE, three_grid
from cavitybench.api.metrics import HEADLINE, metric_names

#: Roache's safety factor of a two-grid GCI with the order assumed.
TWO_GRID_SAFETY = 3.0

#: What a row says when the estimate was turned off for it.
OFF = "off"

#: Bumped when the estimate itself changes: a stored row estimated by an older one is
#: estimated again when it is next reused (its companions come from the store). 2: the
#: order check of three runs; 3: no check where its run would be less than 4/3 coarser;
#: 4: every repeat of a case has its first repeat's companions; 5: a companion that diverged
#: is tried on another realisation where the solver has them; 6: a companion starts from the
#: run's fields where the solver says so.
ESTIMATE_VERSION = 6


def stale(row: dict) -> bool:
    """Whether the row's estimate, or its attempt where no companion converged, was made by an
    older :data:`ESTIMATE_VERSION`."""
    disc = row.get("discretisation") or {}
    status = str(disc.get("status", ""))
    return ((status == "estimated" or status.startswith("none"))
            and disc.get("version", 1) < ESTIMATE_VERSION)


def own_uncertainty(row: dict) -> tuple[dict, dict]:
    """({metric: u}, {metric: kind}) of the solver's own uncertainty (a time average's
    noise), without any discretisation part an earlier estimate added."""
    disc = row.get("discretisation") or {}
    if "own" in disc:  # an estimate, or since version 5 an attempt, keeps them
        return dict(disc.get("own") or {}), dict(disc.get("own_kind") or {})
    own = {k: v for k, v in (row.get("uncertainty") or {}).items() if v is not None}
    kinds = {k: (row.get("uncertainty_kind") or {}).get(k) for k in own}
    status = str(disc.get("status", ""))
    if status.startswith("none"):  # an older attempt's note on the kind (attach_estimate)
        note = f" ({status}: no discretisation part)"
        kinds = {k: v[:-len(note)] if isinstance(v, str) and v.endswith(note) else v
                 for k, v in kinds.items()}
    return own, kinds


def two_grid(fine: float, coarse: float, ratio: float, order: float) -> float:
    """The two-grid GCI (absolute) of ``fine`` against ``coarse`` (module docstring)."""
    return TWO_GRID_SAFETY * abs(fine - coarse) / (ratio ** order - 1.0)


#: The smallest order a bar takes from three grids: below it Fs / (r^p - 1) grows without
#: bound as p -> 0, and such a triple says only that the coarse runs are far from any
#: asymptotic range.
ORDER_FLOOR = 0.5


def slow_orders(cls, fine_row: dict, coarse_row: dict, coarsest_row: dict | None) -> dict:
    """{metric: order} where the run, its companion and the companion's companion converge
    monotonically at an observed order (Celik et al. 2008) below the asymptotic range of the
    one assumed (:data:`~cavitybench.analysis.convergence.ORDER_TOLERANCE`); the order is
    floored at :data:`ORDER_FLOOR`. Empty without the third run."""
    if coarsest_row is None:
        return {}
    h = [fine_row["h_eff"], coarse_row["h_eff"], coarsest_row["h_eff"]]
    out = {}
    for m in metric_names():
        f = [fine_row.get(m), coarse_row.get(m), coarsest_row.get(m)]
        if any(v is None or not math.isfinite(v) for v in f):
            continue
        res = three_grid(h, f)
        # within the asymptotic range of the assumed order (the refinement check's
        # tolerance), the assumed order stands
        if res.behaviour == "monotone" and res.order < (1 - ORDER_TOLERANCE) * cls.order_of(m):
            out[m] = max(res.order, ORDER_FLOOR)
        # Differences of one sign that shrink too slowly for any order ("divergent") keep
        # the assumed one. The floor there was tried: it called fem 24^2 at Ra = 1e3
        # under-resolved (v_max ± 2.3 % against an error of 0.02 %, the error changing sign
        # between 12 and 24 elements), and gained one covered value in the coverage study.
    return out


def discretisation_errors(cls, fine_row: dict, coarse_row: dict,
                          coarsest_row: dict | None = None) -> tuple[dict, dict, dict]:
    """({metric: u}, {metric: kind}, {metric: order used}) of the fine run against its
    companion; a metric either lacks is left out. With ``coarsest_row``, the companion's
    companion, a metric converging slower than assumed takes its observed order
    (:func:`slow_orders`)."""
    ratio = coarse_row["h_eff"] / fine_row["h_eff"]
    exponential = cls.convergence == "exponential"
    slow = {} if exponential else slow_orders(cls, fine_row, coarse_row, coarsest_row)
    out, kinds, orders = {}, {}, {}
    for m in metric_names():
        f, c = fine_row.get(m), coarse_row.get(m)
        if f is None or c is None or not (math.isfinite(f) and math.isfinite(c)):
            continue
        if exponential:
            out[m] = abs(f - c)
            kinds[m] = (f"discretisation: bound |f_N - f_N-16| from the run at "
                        f"{coarse_row['resolution']} (exponential convergence)")
            continue
        p = orders[m] = slow.get(m, cls.order_of(m))
        if m in slow:
            how = (f"order {p:.2g} observed on {coarsest_row['resolution']}/"
                   f"{coarse_row['resolution']}/{fine_row['resolution']}, below the "
                   f"{cls.order_of(m):g} assumed")
        else:
            how = f"order {p:g} assumed"
        out[m] = two_grid(f, c, ratio, p)
        started = " started from this one's fields" if coarse_row.get("start") else ""
        kinds[m] = (f"discretisation: two-grid GCI (Fs {TWO_GRID_SAFETY:g}, {how}, "
                    f"r {ratio:.3g}) against the run at {coarse_row['resolution']}{started}")
    return out, kinds, orders


def growth_rates(cls, fine_row: dict, coarse_row: dict) -> list | None:
    """Every eigenvalue the fine run found, with the discretisation error of its growth rate:
    ``[{"eigenvalue": [re, im], "u": u, "companion": [re, im]}]``, leading first. Each one's
    counterpart is the companion's eigenvalue nearest it in the same symmetry class; ``u``
    is what the metrics' estimate gives at the velocity's order (Re lambda is assumed to
    converge as the velocity does). None without eigenvalues in both runs."""
    fine, coarse = _eigenvalues(fine_row), _eigenvalues(coarse_row)
    every = [complex(*z) for name in _classes(coarse) for z in coarse[name]]
    out = []
    for name in _classes(fine):
        there = [complex(*z) for z in coarse.get(name) or []] or every
        for z in fine[name]:
            lam = complex(*z)
            if not there:
                return None
            near = min(there, key=lambda c: abs(c - lam))
            if cls.convergence == "exponential":
                u = abs(lam.real - near.real)
            else:
                ratio = coarse_row["h_eff"] / fine_row["h_eff"]
                u = two_grid(lam.real, near.real, ratio, cls.order_of("u_max"))
            out.append({"eigenvalue": [lam.real, lam.imag], "u": u,
                        "companion": [near.real, near.imag]})
    out.sort(key=lambda e: -e["eigenvalue"][0])
    return out or None


def _eigenvalues(row: dict) -> dict:
    return (row.get("run_extra") or {}).get("eigenvalues") or {}


def _classes(found: dict) -> list[str]:
    """The symmetry classes of an eigenvalue search's result (its lists of eigenvalues)."""
    return [k for k, v in found.items() if not k.startswith("leading") and isinstance(v, list)]


def combine(own: dict, own_kind: dict, disc: dict, disc_kind: dict) -> tuple[dict, dict]:
    """Each metric's own uncertainty and its discretisation part, in quadrature."""
    u, kinds = dict(own), dict(own_kind)
    for m, d in disc.items():
        if own.get(m) is None:
            u[m], kinds[m] = d, disc_kind[m]
        else:
            u[m] = math.hypot(own[m], d)
            kinds[m] = f"{own_kind.get(m)} + {disc_kind[m]}"
    return u, kinds


#: The relative uncertainty of a headline value above which a run is under-resolved.
RESOLVED_WITHIN = 0.01

UNDER_RESOLVED, RESOLVED, UNKNOWN = "under-resolved", "resolved", "unknown"


def resolution_verdict(row: dict) -> tuple[str, str | None, float | None]:
    """(verdict, metric, relative u) of a converged run: under-resolved when the expanded
    uncertainty of a headline value (Nu, u_max, v_max) exceeds :data:`RESOLVED_WITHIN` of
    it, resolved when all three are within it, unknown without their uncertainties. The
    metric and u are the worst headline's (None when no coarser companion converged, the
    run then under-resolved for want of any)."""
    disc = row.get("discretisation") or {}
    if str(disc.get("status", "")).startswith("none"):
        # no coarser run converges, at h x 2 nor h x 4/3 (nor on its next realisation):
        # the run is at the edge of what its grid resolves; one companion alone failing
        # says nothing either way
        if len(disc.get("companions_tried") or ()) >= 2:
            return UNDER_RESOLVED, None, None
        return UNKNOWN, None, None  # the bars lack their discretisation part
    worst, worst_u = None, None
    for _, m in HEADLINE:
        v, u = row.get(m), (row.get("uncertainty") or {}).get(m)
        if v is None or u is None or not v:
            return UNKNOWN, None, None
        rel = abs(u / v)
        if worst_u is None or rel > worst_u:
            worst, worst_u = m, rel
    return (UNDER_RESOLVED if worst_u > RESOLVED_WITHIN else RESOLVED), worst, worst_u
