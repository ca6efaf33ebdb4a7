"""`cavitybench compare`: solvers side by side against the literature, Table 1 style.

Three tables, all built from stored rows (so ``cavitybench report`` re-renders them without
running anything):

1. Table 1 style: rows Ra x quantity, cells "value (location)", one column per solver and per
   literature source;
2. relative errors against the primary reference of each (Ra, quantity)
   (:func:`cavitybench.reference.primary`);
3. per run: resolution, h_eff, status, reason, wall time, peak memory.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from . import reference
from .report import Report, Table
from .scene import Scene, load_scene, preset_names

#: Default Ra values of `compare` (sized so that all four solvers finish within 10 minutes).
DEFAULT_RAS = (1e3, 1e4, 1e5, 1e6)

#: Literature columns shown in Table 1.
LITERATURE_COLUMNS = (
    ("de Vahl Davis 1983", "deVahlDavis1983_extrapolated"),
    ("Hortmann 1990", "Hortmann1990_FV_extrapolated"),
    ("Le Quéré 1991", "LeQuere1991_spectral"),
    ("Mayne 2000", "Mayne2000_hFE"),
    ("seed grid ISPH 81²", "Danis2013_grid_ISPH_81x81"),
)

#: (label, metric, location keys) rows of Table 1.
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


def scene_for_ra(ra: float) -> Scene:
    """The named preset for a benchmark Ra, else a default scene at that Ra."""
    for name in preset_names():
        scene = load_scene(name)
        if math.isclose(scene.ra, ra, rel_tol=1e-12):
            return scene
    return Scene(ra=ra, name=f"ra-{ra:g}")


def fmt_int(value) -> str:
    """An integer count from a row (stored as float beside missing values), '' if missing."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return str(int(value))


def ra_tag(ra: float) -> str:
    """Ra for file names: 1e5 for 100000, 2e8, 3.5e4; no '+' signs."""
    mant, exp = f"{ra:.6e}".split("e")
    mant = mant.rstrip("0").rstrip(".")
    return f"{mant}e{int(exp)}" if ra > 0 else "0"


def fmt(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    value = float(value)
    if value == 0:
        return "0"
    mag = math.floor(math.log10(abs(value)))
    decimals = max(0, digits - 1 - mag) if abs(value) < 1e5 else 0
    return f"{value:.{min(decimals, 6)}f}"


def _cell_from_row(row: dict, metric: str, locs: tuple) -> str:
    if row is None:
        return "not run"
    if row.get("status") not in ("converged",):
        if row.get(metric) is None:
            return row.get("status", "—")
    value = row.get(metric)
    if value is None:
        return "—"
    text = fmt(value, 5)
    if locs:
        text += " (" + ", ".join(fmt(row.get(f"{metric}_{c}"), 3) for c in locs) + ")"
    return text


def _cell_from_ref(ref, locs: tuple) -> str:
    if ref is None:
        return "—"
    text = f"{ref.value:.6g}"  # the digits the source printed, no more
    if locs and ref.location:
        loc = [f"{ref.location[c]:.6g}" for c in locs if isinstance(ref.location.get(c), float)]
        if loc:
            text += " (" + ", ".join(loc) + ")"
    if ref.status == "UNVERIFIED":
        text += " [unverified]"
    return text


@dataclass
class CompareSelection:
    """Which rows a comparison shows: stored with the report so it re-renders alike."""

    solvers: list[str]
    ras: list[float]
    keys: list[str]
    reference: str | None = None

    def to_json(self) -> str:
        return json.dumps(vars(self), indent=1)

    @classmethod
    def from_json(cls, text: str) -> "CompareSelection":
        return cls(**json.loads(text))


def build_report(df: pd.DataFrame, sel: CompareSelection, arrays=None,
                 references=None) -> Report:
    """The comparison report; ``arrays(key)`` (the store's) adds the figures and, with
    ``references(scene_dict)`` (in-house references, :mod:`cavitybench.inhouse`), the profile
    errors."""
    rows_by = {}
    if len(df):
        df = df[df["key"].isin(sel.keys)]
        for rec in df.to_dict("records"):
            rec = {k: (None if isinstance(v, float) and math.isnan(v) else v)
                   for k, v in rec.items()}
            rows_by[(rec["solver"], float(rec["ra"]))] = rec

    def solver_label(s):
        rec = next((r for (sv, _), r in rows_by.items() if sv == s), None)
        return f"{s} ({rec['resolution']})" if rec else s

    # 1. Table 1 style
    columns = ["Ra", "quantity"] + [solver_label(s) for s in sel.solvers] + \
        [label for label, _ in LITERATURE_COLUMNS]
    t1 = []
    for ra in sel.ras:
        for label, metric, locs in QUANTITIES:
            line = [f"{ra:.0e}", label]
            line += [_cell_from_row(rows_by.get((s, ra)), metric, locs) for s in sel.solvers]
            line += [_cell_from_ref(reference.get(src, ra, metric), locs)
                     for _, src in LITERATURE_COLUMNS]
            t1.append(line)
    table1 = Table("Table 1: solvers and literature", columns, t1, notes=[
        "Cells: value (location). Extrema refined by a quadratic fit through the nodal "
        "extremum and its neighbours; the nodal values are in the stored rows (suffix _node).",
        "Literature values with their sources and verification status: reference_data/. "
        "'[unverified]' values are shown, never used as a criterion.",
    ])

    # 2. Relative errors against the primary reference
    columns2 = ["Ra", "quantity", "primary reference", "value"] + \
        [f"{s} error %" for s in sel.solvers]
    t2 = []
    for ra in sel.ras:
        for label, metric, _ in QUANTITIES:
            ref = reference.primary(ra, metric, override=sel.reference)
            if ref is None:
                continue
            line = [f"{ra:.0e}", label, ref.source + (" [unverified]" if
                                                     ref.status == "UNVERIFIED" else ""),
                    f"{ref.value:.6g}"]
            for s in sel.solvers:
                rec = rows_by.get((s, ra))
                val = None if rec is None else rec.get(metric)
                if val is None:
                    line.append("—" if rec is None else rec.get("status", "—"))
                else:
                    line.append(f"{100 * (val / ref.value - 1):+.3f}")
            t2.append(line)
    table2 = Table("Relative error against the primary reference", columns2, t2, notes=[
        "Primary references per (Ra, quantity): reference_data/primary.csv (Nu: de Vahl Davis "
        "1e3, Hortmann 1990 1e4-1e6, Le Quéré 1991 1e7-1e8; velocities and local-Nu extrema: "
        "de Vahl Davis 1e3-1e5, Le Quéré 1e6-1e8)."
        + (f" Overridden by --reference {sel.reference} where it gives a value."
           if sel.reference else ""),
    ])

    # 3. Runs
    columns3 = ["solver", "Ra", "resolution", "h_eff", "status", "reason", "steps",
                "setup s", "warm-up s", "solve s", "wall s", "peak MB"]
    t3 = []
    for s in sel.solvers:
        for ra in sel.ras:
            rec = rows_by.get((s, ra))
            if rec is None:
                t3.append([s, f"{ra:.0e}", "—", "—", "not run", "", "", "", "", "", "", ""])
                continue
            t3.append([s, f"{ra:.0e}", str(rec["resolution"]), fmt(rec.get("h_eff"), 3),
                       rec["status"], rec.get("reason") or "", fmt_int(rec.get("steps")),
                       fmt(rec.get("setup_s"), 3), fmt(rec.get("warmup_s"), 3),
                       fmt(rec.get("solve_s"), 3), fmt(rec.get("wall_s"), 3),
                       fmt(rec.get("peak_memory_mb"), 4)])
    table3 = Table("Runs", columns3, t3, notes=[
        "Wall time split into setup (assembly, JIT), warm-up (continuation stages before the "
        "target Ra) and solve. Peak MB is the peak resident memory of the process during the "
        "run (interpreter and libraries included)."])
    extra_tables = []
    if arrays is not None and references is not None:
        from .inhouse import PROFILES, profile_errors

        prow = []
        for ra in sel.ras:
            for s in sel.solvers:
                rec = rows_by.get((s, ra))
                if rec is None or rec["status"] != "converged":
                    continue
                sc = json.loads(rec["scene"]) if isinstance(rec["scene"], str) else rec["scene"]
                ref = references(sc)
                if ref is None:
                    continue
                errs = profile_errors(arrays(rec["key"]), ref)
                prow.append([f"{ra:.0e}", s] + [
                    "—" if lab not in errs else
                    f"{100 * errs[lab][0]:.3g} / {100 * errs[lab][1]:.3g}"
                    for lab, _, _ in PROFILES])
        if prow:
            extra_tables.append(Table(
                "Profile errors against the in-house reference (relative L2 / max, %)",
                ["Ra", "solver"] + [lab for lab, _, _ in PROFILES], prow,
                notes=["In-house references (`cavitybench reference --ra RA`): the finest FEM "
                       "ladder, Richardson-extrapolated; Ra values without one are not listed."]))
    figures = []
    if arrays is not None:
        from . import plots

        for ra in sel.ras:
            entries = []
            for s in sel.solvers:
                rec = rows_by.get((s, ra))
                if rec is not None and rec["status"] == "converged":
                    entries.append((f"{s} ({rec['resolution']})", arrays(rec["key"])))
            for fig in (plots.field_pictures(entries, f"Ra = {ra:g}: streamlines and isotherms"),
                        plots.profiles(entries, f"Ra = {ra:g}: mid-line profiles")):
                if fig is not None:
                    figures.append(fig)
    return Report(
        figures=figures,
        title="cavitybench compare: differentially heated square cavity, Pr = 0.71",
        intro=["Hot wall x = 0 (T = 1), cold wall x = 1 (T = 0), adiabatic top and bottom, "
               "Boussinesq; velocities in units of alpha/L. Re-render from the store with "
               "`cavitybench report`."],
        tables=[table1, table2, *extra_tables, table3])


def write_selection(store_root: Path, sel: CompareSelection) -> Path:
    from .report import write_text_atomic

    path = Path(store_root) / "compare_selection.json"
    write_text_atomic(path, sel.to_json())
    return path


def read_selection(store_root: Path) -> CompareSelection | None:
    path = Path(store_root) / "compare_selection.json"
    if not path.exists():
        return None
    return CompareSelection.from_json(path.read_text())
