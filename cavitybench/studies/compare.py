"""`cavitybench compare`: solvers side by side against the literature, Table 1 style.

Tables, all built from stored rows (so ``cavitybench report`` re-renders them without running
anything):

1. Table 1 style: rows Ra x quantity, cells "value (location)", one column per solver and per
   literature source;
2. relative errors against the primary reference of each (Ra, quantity)
   (:func:`cavitybench.analysis.literature.primary`);
3. profile errors against the in-house reference, where one is stored
   (:mod:`cavitybench.analysis.reference`);
4. per run: resolution, h_eff, status, reason, wall time, peak memory.
"""

from __future__ import annotations

import dataclasses

from cavitybench.analysis import literature
from cavitybench.analysis.estimate import resolution_verdict
from cavitybench.analysis.reference import (PROFILES, load_reference, profile_errors,
                                            profile_method, reference_for, reference_value)
from cavitybench.analysis.stability import physical_verdict
from cavitybench.analysis.uncertainty import (COVERAGE, combined, ladder_uncertainties, verdict,
                                              with_uncertainty)
from cavitybench.api.metrics import QUANTITIES
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, fmt_error, fmt_int, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.plugins import registry
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study, parallel_note
from cavitybench.studies.onset import physical_onset
from cavitybench.studies.reference import ensure_references
from cavitybench.studies.scenes import check_study_fields, scene_label, scene_tag, study_scene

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


def _cell_from_row(row: dict | None, metric: str, locs: tuple, ladder: dict) -> str:
    if row is None:
        return "not run"
    value = row.get(metric)
    if value is None:
        return row.get("status", "—") if row.get("status") != Status.CONVERGED else "—"
    text = with_uncertainty(value, combined(row, metric, ladder)[0])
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


def _table1(solvers, ras, by, ladder, scene_of, store) -> Table:
    def label(s):
        rec = next((r for (sv, _), r in by.items() if sv == s), None)
        return f"{s} ({rec['resolution']})" if rec else s

    printed = [] if ras and not literature.literature_scene(scene_of(ras[0]).key_dict()) \
        else LITERATURE_COLUMNS

    def inhouse_cell(ra, metric, locs):
        ref = reference_value(store.root, scene_of(ra).key_dict(), metric)
        if ref is None:
            return "—"
        text = with_uncertainty(ref.value, ref.uncertainty, 8)
        if locs and ref.location:
            text += " (" + ", ".join(fmt(ref.location.get(c), 4) for c in locs) + ")"
        return text

    columns = ["Ra", "quantity"] + [label(s) for s in solvers] + ["in-house reference"] + \
        [lab for lab, _ in printed]
    rows = [[ra_tag(ra), lab]
            + [_cell_from_row(by.get((s, ra)), metric, locs, ladder) for s in solvers]
            + [inhouse_cell(ra, metric, locs)]
            + [_cell_from_ref(literature.get(src, ra, metric), locs)
               for _, src in printed]
            for ra in ras for lab, metric, locs in QUANTITIES]
    return Table("Table 1: solvers and literature", columns, rows, notes=[
        "Cells: value ± u (location). Extrema refined by a quadratic fit through the nodal "
        "extremum and its neighbours, or on the solver's own field between its points where "
        "it has one (FEM, spectral); the nodal values are in the stored rows (suffix _node).",
        "In-house reference: the scene's stored reference (`cavitybench reference`: a "
        "converged spectral ladder), ± its own uncertainty (its change between the ladder's "
        "two finest runs); — where none is stored.",
        f"u: expanded uncertainty, {COVERAGE}: a time average's batch-means error (noisy "
        "marches) and the discretisation error, in quadrature. The discretisation part is "
        "the two-grid GCI against the run's companion at h x 2, or at h x 4/3 where that one "
        "did not converge (Fs 3, the solver's formal order assumed, or the lower order the "
        "companion's own companion shows; where the solver says so, the companion starts "
        "from the run's fields), the "
        "spectral solver's Chebyshev tail, or, for a run without an estimate of its own "
        "where the store holds a ladder of three or more grids of the same solver and scene, "
        "the ladder's GCI (Fs |f - f_ext|, Celik et al. 2008); each row's uncertainty_kind "
        "says which. No u where none exists.",
        "Literature values with their sources and verification status: reference_data/. "
        "'[unverified]' values are shown, never used as a criterion.",
    ])


def _error_cell(rec: dict | None, metric: str, ref, ladder: dict) -> str:
    if rec is None:
        return "—"
    if rec.get(metric) is None:
        return rec.get("status", "—")
    return verdict(rec[metric], combined(rec, metric, ladder)[0], ref).text()


def _error_table(solvers, ras, by, override, ladder, scene_of, store) -> Table:
    rows = []
    in_literature = literature.literature_scene(scene_of(ras[0]).key_dict()) if ras else True
    for ra in ras:
        sd = scene_of(ra).key_dict()
        for lab, metric, _ in QUANTITIES:
            ref = reference_for(sd, metric, store.root, override)
            if ref is None:
                continue
            source = ref.source + (" [unverified]" if ref.status == "UNVERIFIED" else "")
            inhouse = reference_value(store.root, sd, metric)
            beside = "—"
            if inhouse is not None and inhouse.source != ref.source:
                beside = (f"{inhouse.value:.8g} ({100 * (inhouse.value / ref.value - 1):+.4f} "
                          "%)")
            elif inhouse is not None:
                beside = f"± {inhouse.uncertainty:.2g}"
            # a computed reference has more digits than a printed one
            digits = 8 if ref.status.startswith("INHOUSE") else 6
            rows.append([ra_tag(ra), lab, source, f"{ref.value:.{digits}g}", beside]
                        + [_error_cell(by.get((s, ra)), metric, ref, ladder)
                           for s in solvers])
    first = ("Primary references per (Ra, quantity): reference_data/primary.csv (Nu: de Vahl "
             "Davis 1e3, Hortmann 1990 1e4-1e6, Le Quéré 1991 1e7-1e8; velocities and "
             "local-Nu extrema: de Vahl Davis 1e3-1e5, Le Quéré 1e6-1e8); where the literature "
             "gives none, the in-house reference of the scene."
             if in_literature else
             "This scene is outside the literature: every error is against its in-house "
             "reference (`cavitybench reference`; a converged spectral ladder), whose own "
             "uncertainty is its change between the ladder's two finest runs.")
    return Table("Relative error against the primary reference",
                 ["Ra", "quantity", "primary reference", "value", "in-house reference"]
                 + [f"{s} error %" for s in solvers], rows, notes=[
        first + (f" Overridden by --reference {override} where it gives a value." if override
                 else ""),
        "In-house reference column: beside a literature value, the in-house value and its "
        "difference from the literature; beside the in-house value itself, its uncertainty.",
        "Flags: [> 1 %] and [> 10 %] mark errors beyond 1 % and 10 %; [u < |e|] marks a value "
        "whose uncertainty does not cover its error, |e| > sqrt(u_run^2 + u_ref^2), u_ref "
        "the accuracy the reference's source states where it states one (de Vahl Davis "
        "1983: 0.1 % at Ra = 1e3 to 1 % at 1e6; reference_data/stated_accuracy.csv), else "
        "half a unit of its last printed digit (runs without u get no such mark).",
    ])


def _runs_table(solvers, ras, by, store) -> Table:
    rows = []
    for s in solvers:
        for ra in ras:
            rec = by.get((s, ra))
            if rec is None:
                rows.append([s, ra_tag(ra), "—", "", "—", "not run", "", "", "", "", "", "",
                             "", "", "", ""])
                continue
            resolved, stability = verdict_cells(rec, store)
            rows.append([s, ra_tag(ra), str(rec["resolution"]), _knobs(rec),
                         fmt(rec.get("h_eff"), 3),
                         rec["status"], rec.get("reason") or "", resolved, stability,
                         fmt_int(rec.get("steps")),
                         fmt(rec.get("setup_s"), 3), fmt(rec.get("warmup_s"), 3),
                         fmt(rec.get("solve_s"), 3), fmt(rec.get("wall_s"), 3),
                         fmt(rec.get("peak_memory_mb"), 4), rec["key"]])
    return Table("Runs", ["solver", "Ra", "resolution", "knobs that move the answer", "h_eff",
                          "status", "reason", "resolution verdict", "physical stability",
                          "steps", "setup s", "warm-up s", "solve s",
                          "wall s", "peak MB", "run key"], rows, notes=[
        "Run key: what `cavitybench export KEY` and `ResultStore.get(KEY)` take.",
        "Knobs that move the answer: options the converged values depend on beyond the "
        "resolution (grid ISPH's steady state depends on dt_safety through its approximate "
        "projection), at the values these runs used.",
        "Resolution verdict: under-resolved where the expanded uncertainty of Nu, u_max or "
        "v_max exceeds 1 % of it (the worst one named), resolved where all three are within "
        "it, unknown without their bars.",
        "Physical stability: physically unstable past a known onset of unsteadiness (a "
        "stored onset study, else the literature's) or where the run's own leading "
        "eigenvalue grows; stable where its eigenvalues all decay or it lies below a known "
        "onset; unknown without either. `cavitybench plan` on the scene answers an unknown "
        "one.",
        "Wall time split into setup (assembly, JIT), warm-up (continuation stages before the "
        "target Ra) and solve. Peak MB is the peak resident memory of the process during the "
        "run (interpreter and libraries included).",
        *filter(None, [parallel_note(by.values())])])


def verdict_cells(rec: dict, store) -> tuple[str, str]:
    """(resolution verdict, physical stability with its evidence) of a run, for a table;
    empty for a run that did not converge."""
    found = physical_verdict(rec, physical_onset(rec["scene"], store))
    if found is None:
        return "", ""
    resolved, metric, u = resolution_verdict(rec)
    if metric is not None and u is not None:
        resolved += f" ({metric} ± {100 * u:.2g} %)"
    return resolved, f"{found[0]}: {found[1]}"


def _knobs(rec: dict) -> str:
    try:
        return registry.get_solver_class(rec["solver"]).answer_knobs(rec["options"])
    except Exception:  # a plugin no longer installed
        return ""


def _profile_table(solvers, ras, by, store) -> list[Table]:
    rows = []
    for ra in ras:
        for s in solvers:
            rec = by.get((s, ra))
            ref = None if rec is None or rec["status"] != Status.CONVERGED else \
                load_reference(store.root, rec["scene"])
            if ref is None:
                continue
            errs = profile_errors(store.arrays(rec["key"]), ref, profile_method(s))
            rows.append([ra_tag(ra), s] + [
                "—" if lab not in errs else f"{100 * errs[lab][0]:.3g} / {100 * errs[lab][1]:.3g}"
                for lab, _, _ in PROFILES])
    if not rows:
        return []
    return [Table("Profile errors against the in-house reference (relative L2 / max, %)",
                  ["Ra", "solver"] + [lab for lab, _, _ in PROFILES], rows,
                  notes=["In-house references (`cavitybench reference --ra RA`): the finest "
                         "run of a converged spectral ladder (or of an algebraic solver's "
                         "ladder, Richardson-extrapolated); Ra values without one are not "
                         "listed. Profiles resampled on 201 points: a spectral run's by its "
                         "polynomial, the others' by a cubic spline."])]


def _profile_reference(solvers, ra, by, store):
    """The profiles the comparison's are drawn against: the scene's stored in-house
    reference, else the comparison's own converged run of an exponentially converging solver
    (spectral), else None. Returns (arrays, how they are resampled, label, key of the run that
    is the reference)."""
    rec0 = next((by[(s, ra)] for s in solvers if (s, ra) in by), None)
    if rec0 is None:
        return None
    ref = load_reference(store.root, rec0["scene"])
    if ref is not None:
        # a stored reference's profiles are on uniform points (profiles.POINTS): a spline
        # between them, whatever solver made it (a polynomial through uniform points would
        # oscillate: Runge)
        meta = ref["meta"]
        return ref["arrays"], "spline", f"in-house {meta['solver']} {meta['resolutions'][-1]}", \
            None
    for s in solvers:
        rec = by.get((s, ra))
        if rec is not None and rec["status"] == Status.CONVERGED and \
                profile_method(s) == "polynomial":
            return store.arrays(rec["key"]), "polynomial", \
                f"{s} {rec['resolution']} of this comparison", rec["key"]
    return None


def _literature_points(ra: float, scene_dict: dict) -> dict:
    """Panel label -> [(source, position, value)]: the literature's extrema on the profiles
    (u_max at its y on x = 1/2, v_max at its x on y = 1/2, Nu_max and Nu_min at their y)."""
    if not literature.literature_scene(scene_dict):
        return {}
    u_lab, v_lab, _, nu_lab = (lab for lab, _, _ in PROFILES)
    out: dict = {}
    for label, src in LITERATURE_COLUMNS:
        for panel, metric, coord in ((u_lab, "u_max", "y"), (v_lab, "v_max", "x"),
                                     (nu_lab, "nu_max", "y"), (nu_lab, "nu_min", "y")):
            ref = literature.get(src, ra, metric)
            if ref is not None and ref.usable_as_criterion and \
                    isinstance(ref.location.get(coord), float):
                out.setdefault(panel, []).append((label, ref.location[coord], ref.value))
    return out


def _figures(solvers, ras, by, store, override=None) -> list:
    figures = [fig for ra in ras for fig in _ra_figures(solvers, ra, by, store)]
    fig = _speed_figure(solvers, ras, by, store, override)
    return figures + ([fig] if fig is not None else [])


def _ra_figures(solvers, ra, by, store) -> list:
    """The fields of every converged run at one Ra, and their mid-line profiles (as
    differences from the reference where there is one)."""
    runs = [(s, by[(s, ra)]) for s in solvers
            if (s, ra) in by and by[(s, ra)]["status"] == Status.CONVERGED]
    entries = [(f"{s} ({rec['resolution']})", store.arrays(rec["key"])) for s, rec in runs]
    label = f"Ra = {ra_tag(ra)}"
    figures = [plots.field_pictures(entries, f"{label}: streamlines and isotherms")]
    found = _profile_reference(solvers, ra, by, store)
    if found is None:
        figures.append(plots.profiles(entries, f"{label}: mid-line profiles"))
    else:
        arrays, ref_method, ref_label, ref_key = found
        figures.append(plots.profile_differences(
            [(lab, a, profile_method(s)) for (lab, a), (s, rec) in zip(entries, runs)
             if rec["key"] != ref_key], arrays, ref_method, ref_label,
            _literature_points(ra, runs[0][1]["scene"] if runs else {}),
            f"{label}: profiles minus the reference"))
    return [f for f in figures if f is not None]


def _speed_figure(solvers, ras, by, store, override):
    """|error of the hot-wall Nu| against wall time, every converged run of the comparison."""
    points, floors = {}, []
    for s in solvers:
        for ra in ras:
            rec = by.get((s, ra))
            if rec is None or rec["status"] != Status.CONVERGED or rec.get("nu_hot_mean") is None:
                continue
            ref = reference_for(rec["scene"], "nu_hot_mean", store.root, override)
            if ref is not None:
                points.setdefault(s, []).append(
                    (f"Ra = {ra_tag(ra)}", rec.get("wall_s"),
                     abs(rec["nu_hot_mean"] / ref.value - 1)))
                floors.append(ref.uncertainty / abs(ref.value))
    fig = plots.speed_accuracy(points, "Speed against accuracy: |error of the hot-wall Nu| "
                                       "against wall time, each run of the comparison")
    if fig is not None:
        fig.caption = (f"Errors against the reference of each Ra (the relative-error table "
                       f"above); the references are known to {min(floors):.1g} to "
                       f"{max(floors):.1g} relative, so an error below that is not "
                       "resolved. Wall time: the run's own, one process, this machine.")
    return fig


@dataclasses.dataclass
class CompareStudy(Study):
    """Every solver at one resolution each over a list of Ra, against the literature.

    Parameters
    ----------
    solvers : list of str
    ras : list of float
    resolutions : dict, optional
        Solver -> resolution (absent or None: the solver's default).
    reference : str, optional
        A reference source that overrides the primary table where it gives a value.
    """

    solvers: list
    ras: list = dataclasses.field(default_factory=lambda: list(DEFAULT_RAS))
    resolutions: dict = dataclasses.field(default_factory=dict)
    reference: str | None = None
    #: Physical fields beyond Ra (pr, aspect, horizontal_walls); empty: the literature's scene.
    scene: dict = dataclasses.field(default_factory=dict)

    kind = "compare"

    def __post_init__(self):
        if self.reference is not None and self.reference not in literature.sources():
            raise InputError("--reference", self.reference, f"one of {literature.sources()}")
        check_study_fields(self.scene, "compare")
        self.scenes()  # the fields checked now

    def scenes(self) -> list:
        return [study_scene(ra, **self.scene) for ra in self.ras]

    def summary(self, record, report, store) -> list[str]:
        return summary_lines(record, store)

    def outside_literature(self) -> bool:
        return not literature.literature_scene(self.scenes()[0].key_dict())

    def stem(self) -> str:
        if not self.outside_literature():
            return "compare"
        return "compare-" + scene_tag(self.scenes()[0].key_dict()).partition("-")[2]

    def cases(self) -> list:
        return [Case(s, scene, self.resolutions.get(s)) for s in self.solvers
                for scene in self.scenes()]

    def execute(self, runner) -> list:
        """Outside the literature, the in-house (spectral) reference of each scene first, so
        that every run has errors to report (:func:`cavitybench.analysis.reference.reference_for`)."""
        ensure_references(self.scenes(), runner)
        return super().execute(runner)

    @classmethod
    def render(cls, record, store) -> Report:
        p = record.params
        by = {(r["solver"], float(r["ra"])): r for r in store.records(record.keys)}
        ladder = ladder_uncertainties(store.records(), [m for _, m, _ in QUANTITIES])
        solvers, ras = p["solvers"], p["ras"]
        fields = p.get("scene") or {}

        def scene_of(ra):
            return study_scene(ra, **fields)
        sd = scene_of(ras[0]).key_dict() if ras else {}
        label = scene_label(sd).partition(", ")[2] if ras else ""
        walls = sd.get("horizontal_walls", "adiabatic")
        return Report(
            title="cavitybench compare: differentially heated cavity, "
                  + (label or "Pr = 0.71"),
            intro=[f"Hot wall x = 0 (T = 1), cold wall x = 1 (T = 0), {walls} top and bottom, "
                   f"Pr = {sd.get('pr', 0.71):g}, aspect ratio {sd.get('aspect', 1.0):g}, "
                   "Boussinesq; velocities in units of alpha/L. Re-render from the store with "
                   "`cavitybench report`."],
            tables=[_table1(solvers, ras, by, ladder, scene_of, store),
                    _error_table(solvers, ras, by, p.get("reference"), ladder, scene_of,
                                 store),
                    *_profile_table(solvers, ras, by, store),
                    _runs_table(solvers, ras, by, store)],
            figures=_figures(solvers, ras, by, store, p.get("reference")))


def summary_lines(record, store) -> list[str]:
    """The console summary of a comparison: one line per run with its Nu error."""
    recs = sorted(store.records(record.keys), key=lambda r: (r["solver"], r["ra"]))
    w = max([len(r["solver"]) for r in recs] + [len("solver")])  # every name in line
    lines = [f"{'solver':<{w}} {'Ra':>6} {'res':>5} {'status':<10} {'Nu hot':>9} "
             f"{'err %':>7} {'wall s':>8}  verdicts"]
    for rec in recs:
        ref = reference_for(rec["scene"], "nu_hot_mean", store.root,
                            record.params.get("reference"))
        nu = rec.get("nu_hot_mean")
        err = fmt_error(nu, ref.value) if ref is not None else "—"
        resolved, stability = verdict_cells(rec, store)
        verdicts = ", ".join(v.partition(":")[0] for v in (resolved, stability) if v)
        lines.append(f"{rec['solver']:<{w}} {ra_tag(rec['ra']):>6} {rec['resolution']:>5} "
                     f"{rec['status']:<10} {fmt(nu, 6):>9} {err:>7} {fmt(rec['wall_s'], 3):>8}"
                     f"  {verdicts}")
    counts: dict = {}
    for rec in recs:
        counts[rec["status"]] = counts.get(rec["status"], 0) + 1
    lines.append(f"runs: {', '.join(f'{v} {k}' for k, v in sorted(counts.items()))}")
    note = parallel_note(recs)
    return lines if note is None else [*lines, note]
