"""In-house references of a scene: a converged spectral ladder, or a Richardson-extrapolated one.

(The reference data, the profile errors and the reference values of any scene; the study that
builds them and its report are :mod:`cavitybench.studies.reference`.)

The literature gives a handful of scalars for a handful of scenes; every other scene, and the
full mid-line profiles and the local wall Nusselt number of every scene, are compared against an
in-house reference instead. Two kinds:

- from a solver that converges exponentially (the spectral solver, the default):
  :func:`build_converged_reference`, the finest run of a ladder refined until its two finest
  runs agree to a stated tolerance; each scalar's uncertainty is the difference between them,
  and the profiles are the finest run's polynomials sampled on common points;
- from a solver that converges algebraically (FEM, kept as the cross-check):
  :func:`build_reference`. The three finest converged runs are resampled on common points and
  extrapolated pointwise,

    f_ext(s) = f_1(s) + (f_1(s) - f_2(s)) / (r21^p - 1),

with the refinement ratio r21 = h_2 / h_1 of the two finest grids and the order p observed for the
hot-wall Nu on the triplet (Celik et al. 2008); where that triplet does not converge monotonically
the finest run is the reference and the report says so. Scalars are extrapolated the same way.
The reference is stored in the store (``references/<scene key>.npz`` and ``.json``; a cross-check
as ``<scene key>-crosscheck``), and every run of the scene gets relative L2 (RMS) and max-norm
errors of its profiles against it (:func:`profile_errors`), normalised by the reference's max |f|,
and the errors of its scalars where the literature has none (:func:`reference_for`).
"""

from __future__ import annotations

import hashlib
import io
import json
import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from cavitybench.analysis import literature
from cavitybench.analysis.literature import ReferenceValue
from cavitybench.api import arrays as names
from cavitybench.api.scene import physical_part
from cavitybench.api.solver import Status
from cavitybench.base.atomic import write_bytes, write_text
from cavitybench.plugins import registry

#: (label, stored array, its coordinate array): the compared profiles.
PROFILES = (("u(y) at x = 0.5", *names.profile("x0.5", "u")),
            ("v(x) at y = 0.5", *names.profile("y0.5", "v")),
            ("T(x) at y = 0.5", *names.profile("y0.5", "T")),
            ("Nu(y) hot wall", *names.wall_nu("hot")))

#: Coordinates that run over the cavity's height (the rest over its width).
_VERTICAL = (names.profile("x0.5", "u")[1], names.wall_nu("hot")[1])

#: Points of the common resampling.
POINTS = 201


def _physics_key(scene_dict: dict) -> str:
    keep = physical_part(scene_dict)
    return hashlib.sha256(json.dumps(keep, sort_keys=True).encode()).hexdigest()[:16]


#: The scalar metrics a reference keeps (with their locations), in report order.
SCALARS = ("nu_hot_mean", "nu_cold_mean", "nu_bar", "nu_max", "nu_max_y", "nu_min", "nu_min_y",
           "u_max", "u_max_y", "v_max", "v_max_x", "psi_mid", "psi_max", "psi_max_x",
           "psi_max_y")


def resample(arrays: dict, name: str, coord: str, s: np.ndarray,
             method: str = "spline") -> np.ndarray | None:
    """A stored profile at the points ``s``: by a cubic spline through its points, or
    (``method="polynomial"``) by the polynomial through them (barycentric form: exact for a
    spectral solver's profile on its Gauss-Lobatto points)."""
    if name not in arrays or coord not in arrays:
        return None
    x, f = np.asarray(arrays[coord], float), np.asarray(arrays[name], float)
    order = np.argsort(x)
    x, f = x[order], f[order]
    if method == "polynomial":
        # SciPy loads on first use (start-up: tests/test_startup.py)
        from scipy.interpolate import BarycentricInterpolator

        # SciPy computes the weights over a random permutation of the nodes (for stability):
        # unseeded, the resampled profile and so a report's errors would change in round-off
        # from one rendering to the next, and with them the place of a tied maximum
        return BarycentricInterpolator(x, f, rng=0)(s)
    # SciPy loads on first use (start-up: tests/test_startup.py)
    from scipy.interpolate import CubicSpline

    return CubicSpline(x, f)(s)


def build_converged_reference(rows: list[dict], arrays, scene_dict: dict,
                              tolerance: float) -> dict:
    """The reference from the finest of a ladder of an exponentially converging solver.

    ``rows``: its converged runs (any order). Each scalar's uncertainty is its change between
    the two finest runs; ``meta["converged"]`` says whether the headline scalars (Nu, u_max,
    v_max) changed by at most ``tolerance`` (relative) there.
    """
    rows = sorted([r for r in rows if r["status"] == Status.CONVERGED], key=lambda r: r["resolution"])
    if len(rows) < 2:
        raise ValueError("a converged reference needs two converged runs")
    coarse, fine = rows[-2], rows[-1]
    change = {m: abs(fine[m] - coarse[m]) for m in SCALARS
              if fine.get(m) is not None and coarse.get(m) is not None}
    worst = max(change[m] / abs(fine[m]) for m in ("nu_hot_mean", "u_max", "v_max")
                if m in change and fine[m])
    aspect = float(scene_dict.get("aspect", 1.0))
    ref = {"meta": {"solver": fine["solver"], "resolutions": [int(r["resolution"]) for r in rows],
                    "run_key": fine["key"], "kind": "converged", "tolerance": tolerance, "change": worst,
                    "converged": bool(worst <= tolerance), "extrapolated": False,
                    "order": None, "scene": physical_part(scene_dict)},
           "arrays": {}, "scalars": {m: fine[m] for m in change}, "uncertainty": change}
    for _, name, coord in PROFILES:
        length = aspect if coord in _VERTICAL else 1.0
        s = np.linspace(0.0, length, POINTS)
        f = resample(arrays(fine["key"]), name, coord, s, "polynomial")
        if f is not None:
            ref["arrays"][name], ref["arrays"][coord] = f, s
    return ref


def build_reference(rows: list[dict], arrays, scene_dict: dict) -> dict:
    """The extrapolated reference from converged rows of one solver (any order given)."""
    # grid convergence: not needed by a small run
    from cavitybench.analysis.convergence import three_grid

    rows = sorted([r for r in rows if r["status"] == Status.CONVERGED], key=lambda r: -r["h_eff"])
    if len(rows) < 3:
        raise ValueError("an in-house reference needs three converged runs")
    fine3 = rows[-3:]
    h = [r["h_eff"] for r in fine3]
    trip = three_grid(h, [r["nu_hot_mean"] for r in fine3])
    extrapolate = trip.behaviour == "monotone" and trip.order is not None
    r21 = h[1] / h[2]
    factor = 1.0 / (r21 ** trip.order - 1.0) if extrapolate else 0.0
    aspect = float(scene_dict.get("aspect", 1.0))
    ref = {"meta": {"solver": fine3[0]["solver"], "resolutions": [int(r["resolution"]) for r in fine3],
                    "kind": "richardson", "order": trip.order, "extrapolated": bool(extrapolate),
                    "scene": physical_part(scene_dict)},
           "arrays": {}, "scalars": {}, "uncertainty": {}}
    ref["arrays"] = _extrapolated_profiles(arrays(fine3[2]["key"]), arrays(fine3[1]["key"]),
                                           factor, aspect)
    for m in SCALARS:
        vals = [r.get(m) for r in fine3]
        if all(v is not None and math.isfinite(v) for v in vals):
            ref["scalars"][m], ref["uncertainty"][m] = _extrapolated_scalar(h, vals)
    return ref


def _extrapolated_profiles(fine: dict, medium: dict, factor: float, aspect: float) -> dict:
    """Each profile of the two finest grids' arrays on :data:`POINTS` points, extrapolated:
    f1 + factor (f1 - f2); the profiles one of them lacks are left out."""
    out = {}
    for _, name, coord in PROFILES:
        length = aspect if coord in _VERTICAL else 1.0
        s = np.linspace(0.0, length, POINTS)
        f1, f2 = resample(fine, name, coord, s), resample(medium, name, coord, s)
        if f1 is not None and f2 is not None:
            out[name] = f1 + factor * (f1 - f2)
            out[coord] = s
    return out


def _extrapolated_scalar(h: list, vals: list) -> tuple[float, float]:
    """(value, uncertainty) of a scalar from three grids: Richardson's extrapolation and its
    distance from the finest value where the triplet converges monotonically, else the finest
    value and its change from the grid before."""
    from cavitybench.analysis.convergence import three_grid  # not needed by a small run

    res = three_grid(h, vals)
    if res.behaviour == "monotone":
        return res.extrapolated, abs(res.extrapolated - vals[-1])
    return vals[-1], abs(vals[-1] - vals[-2])


def _stem(scene_dict: dict, variant: str | None) -> str:
    return _physics_key(scene_dict) + ("" if variant is None else f"-{variant}")


def save_reference(store_root, scene_dict: dict, ref: dict, variant: str | None = None) -> Path:
    """Store ``ref`` as the scene's reference (``variant`` None) or beside it (a cross-check:
    ``variant="crosscheck"``)."""
    folder = Path(store_root) / "references"
    key = _stem(scene_dict, variant)
    buf = io.BytesIO()
    np.savez(buf, **ref["arrays"])
    write_bytes(folder / f"{key}.npz", buf.getvalue())
    write_text(folder / f"{key}.json", json.dumps(
        {"meta": ref["meta"], "scalars": ref["scalars"],
         "uncertainty": ref.get("uncertainty", {})}, indent=1))
    return folder / f"{key}.json"


def load_reference(store_root, scene_dict: dict, variant: str | None = None) -> dict | None:
    """The stored reference of the scene (or its ``variant``), or None; a damaged file is
    treated as absent (the study rebuilds it). Read once per version of its files (a report
    asks for it per quantity): the result is shared, not to be modified."""
    path = Path(store_root) / "references" / f"{_stem(scene_dict, variant)}.json"
    try:
        stamp = (path.stat().st_mtime_ns, path.with_suffix(".npz").stat().st_mtime_ns)
    except OSError:
        return None
    return _read_reference(str(path), stamp)


@lru_cache(maxsize=64)
def _read_reference(path: str, stamp: tuple) -> dict | None:
    """The reference files at ``path`` (.json and .npz) as written at ``stamp`` (their
    modification times, the cache key)."""
    path = Path(path)
    try:
        info = json.loads(path.read_text())
        with np.load(path.with_suffix(".npz")) as data:
            info["arrays"] = {k: data[k] for k in data.files}
    except (OSError, ValueError, KeyError):
        return None
    info.setdefault("uncertainty", {})
    return info


def reference_value(store_root, scene_dict: dict, metric: str):
    """The stored in-house reference of ``metric`` for the scene as a
    :class:`~cavitybench.analysis.literature.ReferenceValue` (its uncertainty the reference's own
    estimate), or None."""
    ref = load_reference(store_root, scene_dict) if store_root is not None else None
    if ref is None or ref["scalars"].get(metric) is None:
        return None
    meta = ref["meta"]
    loc = {c: ref["scalars"][f"{metric}_{c}"] for c in ("x", "y")
           if ref["scalars"].get(f"{metric}_{c}") is not None}
    how = "converged ladder" if meta.get("kind") == "converged" else "Richardson"
    return ReferenceValue(
        source=f"in-house {meta['solver']} {'/'.join(map(str, meta['resolutions']))}",
        ra=float(scene_dict["ra"]), pr=float(scene_dict.get("pr", 0.71)), quantity=metric,
        value=float(ref["scalars"][metric]), location=loc,
        status="INHOUSE" if meta.get("converged", True) else "INHOUSE-UNCONVERGED",
        seen_in=f"{how} in this store", citation="",
        text=repr(float(ref["scalars"][metric])),
        stated_uncertainty=float(ref["uncertainty"].get(metric, 0.0)))


def reference_for(scene_dict: dict, metric: str, store_root=None, override: str | None = None):
    """The reference a run of the scene is judged against: the primary literature value where
    the literature covers the scene and gives the metric
    (:func:`cavitybench.analysis.literature.primary`), else the scene's stored in-house reference
    (:func:`reference_value`), else None."""
    if literature.literature_scene(scene_dict):
        ref = literature.primary(float(scene_dict["ra"]), metric, override=override)
        if ref is not None:
            return ref
    return reference_value(store_root, scene_dict, metric)


def profile_method(solver: str) -> str:
    """How a solver's stored profiles are resampled: by their polynomial for an exponentially
    converging (spectral) solver, whose profiles are polynomials on its Gauss-Lobatto points (a
    spline through them would add its own error, ~1e-6 at 40 points), else by a cubic spline."""
    try:
        cls = registry.get_solver_class(solver)
    except Exception:  # a plugin no longer installed
        return "spline"
    return "polynomial" if cls.convergence == "exponential" else "spline"


def profile_errors(arrays: dict, ref: dict, method: str = "spline") -> dict:
    """label -> (relative L2 (RMS), relative max, where the max is) of a run's profiles
    against the reference (``method``: how the run's profiles are resampled,
    :func:`profile_method`; the place is the profile's coordinate, :func:`profile_axis`).

    A tie for the max (within 1e-9 of it, or within 1e-12 of the profile's scale, where the
    error itself is near round-off: a centro-symmetric solution errs alike at x and 1 - x)
    goes to the smallest coordinate, so that round-off does not choose the place.
    """
    out = {}
    for label, name, coord in PROFILES:
        if name not in ref["arrays"]:
            continue
        s = ref["arrays"][coord]
        f = resample(arrays, name, coord, s, method)
        if f is None:
            continue
        g = ref["arrays"][name]
        scale = max(np.max(np.abs(g)), 1e-300)
        err = np.abs(f - g)
        top = np.max(err)
        worst = int(np.flatnonzero(err >= top - max(1e-9 * top, 1e-12 * scale))[0])
        out[label] = (float(np.sqrt(np.mean((f - g) ** 2)) / scale),
                      float(err[worst] / scale), float(s[worst]))
    return out


def profile_axis(label: str) -> str:
    """"y" for a profile that runs over the cavity's height (u on x = 1/2, the wall Nu), else
    "x"."""
    return next("y" if coord in _VERTICAL else "x" for lab, _, coord in PROFILES if lab == label)


def scene_rows(records: list[dict], scene_dict: dict, steady_only: bool = True) -> list[dict]:
    """Stored rows of the same physical scene (any solver, resolution, options)."""
    want = _physics_key(scene_dict)
    out = []
    for r in records:
        sc = r["scene"]
        if _physics_key(sc) == want and (not steady_only or sc.get("mode") == "steady"):
            out.append(r)
    return out
