"""In-house reference profiles: the finest FEM ladder of a scene, Richardson-extrapolated.

(The reference data and the profile errors; the study that builds them and its report are
:mod:`cavitybench.inhouse`.)

The literature gives a handful of scalars per Ra; the full mid-line profiles and the local wall
Nusselt number are compared against an in-house reference instead. For a scene, the three finest
converged runs of the reference solver (default: FEM) are resampled on common points and
extrapolated pointwise,

    f_ext(s) = f_1(s) + (f_1(s) - f_2(s)) / (r21^p - 1),

with the refinement ratio r21 = h_2 / h_1 of the two finest grids and the order p observed for the
hot-wall Nu on the triplet (Celik et al. 2008); where that triplet does not converge monotonically
the finest run is the reference and the report says so. Scalars are extrapolated the same way.
The reference is stored in the store (``references/<scene key>.npz`` and ``.json``), and every run
of the scene gets relative L2 (RMS) and max-norm errors of its profiles against it
(:func:`profile_errors`), normalised by the reference's max |f|.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from . import arrays as names
from .atomic import write_bytes, write_text
from .convergence import three_grid
from .scene import physical_part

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


def resample(arrays: dict, name: str, coord: str, s: np.ndarray) -> np.ndarray | None:
    if name not in arrays or coord not in arrays:
        return None
    x, f = np.asarray(arrays[coord], float), np.asarray(arrays[name], float)
    order = np.argsort(x)
    x, f = x[order], f[order]
    from scipy.interpolate import CubicSpline

    return CubicSpline(x, f)(s)


def build_reference(rows: list[dict], arrays, scene_dict: dict) -> dict:
    """The extrapolated reference from converged rows of one solver (any order given)."""
    rows = sorted([r for r in rows if r["status"] == "converged"], key=lambda r: -r["h_eff"])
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
                    "order": trip.order, "extrapolated": bool(extrapolate),
                    "scene": physical_part(scene_dict)},
           "arrays": {}, "scalars": {}}
    for label, name, coord in PROFILES:
        length = aspect if coord in _VERTICAL else 1.0
        s = np.linspace(0.0, length, POINTS)
        f1 = resample(arrays(fine3[2]["key"]), name, coord, s)
        f2 = resample(arrays(fine3[1]["key"]), name, coord, s)
        if f1 is None or f2 is None:
            continue
        ref["arrays"][name] = f1 + factor * (f1 - f2)
        ref["arrays"][coord] = s
    for m in ("nu_hot_mean", "u_max", "v_max", "nu_max", "nu_min", "psi_mid"):
        vals = [r.get(m) for r in fine3]
        if all(v is not None and math.isfinite(v) for v in vals):
            res = three_grid(h, vals)
            ref["scalars"][m] = res.extrapolated if res.behaviour == "monotone" else vals[-1]
    return ref


def save_reference(store_root, scene_dict: dict, ref: dict) -> Path:
    folder = Path(store_root) / "references"
    key = _physics_key(scene_dict)
    import io

    buf = io.BytesIO()
    np.savez(buf, **ref["arrays"])
    write_bytes(folder / f"{key}.npz", buf.getvalue())
    write_text(folder / f"{key}.json", json.dumps({"meta": ref["meta"],
                                                          "scalars": ref["scalars"]}, indent=1))
    return folder / f"{key}.json"


def load_reference(store_root, scene_dict: dict) -> dict | None:
    folder = Path(store_root) / "references"
    key = _physics_key(scene_dict)
    if not (folder / f"{key}.json").exists():
        return None
    info = json.loads((folder / f"{key}.json").read_text())
    with np.load(folder / f"{key}.npz") as data:
        info["arrays"] = {k: data[k] for k in data.files}
    return info


def profile_errors(arrays: dict, ref: dict) -> dict:
    """name -> (relative L2 (RMS), relative max) of a run's profiles against the reference."""
    out = {}
    for label, name, coord in PROFILES:
        if name not in ref["arrays"]:
            continue
        s = ref["arrays"][coord]
        f = resample(arrays, name, coord, s)
        if f is None:
            continue
        g = ref["arrays"][name]
        scale = max(np.max(np.abs(g)), 1e-300)
        out[label] = (float(np.sqrt(np.mean((f - g) ** 2)) / scale),
                      float(np.max(np.abs(f - g)) / scale))
    return out


def scene_rows(records: list[dict], scene_dict: dict, steady_only: bool = True) -> list[dict]:
    """Stored rows of the same physical scene (any solver, resolution, options)."""
    want = _physics_key(scene_dict)
    out = []
    for r in records:
        sc = r["scene"]
        if _physics_key(sc) == want and (not steady_only or sc.get("mode") == "steady"):
            out.append(r)
    return out
