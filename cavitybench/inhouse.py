"""In-house reference profiles: the finest FEM ladder of a scene, Richardson-extrapolated.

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

from .convergence import three_grid
from .scene import physical_part

#: (name, stored array, its coordinate array): the compared profiles.
PROFILES = (("u(y) at x = 0.5", "profile_x0.5_u", "profile_x0.5_u_s"),
            ("v(x) at y = 0.5", "profile_y0.5_v", "profile_y0.5_v_s"),
            ("T(x) at y = 0.5", "profile_y0.5_T", "profile_y0.5_T_s"),
            ("Nu(y) hot wall", "wall_nu_hot", "wall_nu_hot_y"))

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
        length = aspect if coord in ("profile_x0.5_u_s", "wall_nu_hot_y") else 1.0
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
    from .report import write_bytes_atomic, write_text_atomic

    folder = Path(store_root) / "references"
    key = _physics_key(scene_dict)
    import io

    buf = io.BytesIO()
    np.savez(buf, **ref["arrays"])
    write_bytes_atomic(folder / f"{key}.npz", buf.getvalue())
    write_text_atomic(folder / f"{key}.json", json.dumps({"meta": ref["meta"],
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


def scene_rows(df, scene_dict: dict, steady_only: bool = True) -> list[dict]:
    """Stored rows of the same physical scene (any solver, resolution, options)."""
    want = _physics_key(scene_dict)
    out = []
    for r in df.to_dict("records"):
        sc = json.loads(r["scene"]) if isinstance(r["scene"], str) else r["scene"]
        if _physics_key(sc) == want and (not steady_only or sc.get("mode") == "steady"):
            out.append({k: (None if isinstance(v, float) and math.isnan(v) else v)
                        for k, v in r.items()})
    return out


def build_inhouse_report(df, record, arrays, store_root):
    from . import plots
    from .compare import fmt
    from .reference import primary
    from .report import Report, Table

    scene_dict = record.params["scene"]
    ref = load_reference(store_root, scene_dict)
    ra = float(scene_dict["ra"])
    if ref is None:
        return Report(title=f"in-house reference, Ra = {ra:g}", intro=["no reference stored"])
    meta = ref["meta"]
    how = (f"Richardson-extrapolated from {meta['solver']} at "
           f"{'/'.join(map(str, meta['resolutions']))} with the observed Nu order "
           f"{meta['order']:.2f}" if meta["extrapolated"] else
           f"the finest {meta['solver']} run ({meta['resolutions'][-1]}): the triplet did not "
           "converge monotonically")
    scal = []
    for m, v in ref["scalars"].items():
        lit = primary(ra, m)
        scal.append([m, fmt(v, 7), "—" if lit is None else f"{lit.value:.6g} ({lit.source})",
                     "—" if lit is None else f"{100 * (v / lit.value - 1):+.4f} %"])
    tables = [Table("Reference scalars", ["quantity", "in-house", "primary literature",
                                          "difference"], scal)]
    rows = []
    for r in sorted(scene_rows(df, scene_dict), key=lambda r: (r["solver"], r["resolution"])):
        if r["status"] != "converged":
            continue
        errs = profile_errors(arrays(r["key"]), ref)
        rows.append([r["solver"], str(r["resolution"])] +
                    [("—" if lab not in errs else f"{100 * errs[lab][0]:.3g} / "
                      f"{100 * errs[lab][1]:.3g}") for lab, _, _ in PROFILES])
    tables.append(Table("Profile errors against the in-house reference (relative L2 / max, %)",
                        ["solver", "resolution"] + [lab for lab, _, _ in PROFILES], rows,
                        notes=["Each profile resampled (cubic spline) on 201 points; errors "
                               "relative to the reference's max |f|. Every stored converged run "
                               "of this scene is listed, whatever its options."]))
    fig = plots.profiles([("in-house reference", ref["arrays"])] +
                         [(f"{s} (finest)", arrays(max((r for r in scene_rows(df, scene_dict)
                                                        if r["solver"] == s and
                                                        r["status"] == "converged"),
                                                       key=lambda r: r["resolution"])["key"]))
                          for s in sorted({r["solver"] for r in scene_rows(df, scene_dict)
                                           if r["status"] == "converged"})],
                         f"Ra = {ra:g}: mid-line profiles against the in-house reference")
    return Report(title=f"cavitybench in-house reference: Ra = {ra:g}", intro=[how],
                  tables=tables, figures=[fig] if fig is not None else [])
