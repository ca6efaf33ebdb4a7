"""`cavitybench sweep`: metrics against Ra per solver, with the references overlaid; a sweep
over several fields at once is reported as a campaign (:mod:`cavitybench.studies.campaign`)."""

from __future__ import annotations

import dataclasses
import itertools

from cavitybench.analysis.reference import reference_for
from cavitybench.analysis.uncertainty import ROW_CELL_NOTE, row_cell
from cavitybench.api.scene import Scene
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import fmt, ra_tag
from cavitybench.harness.runner import Case
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.campaign import build_campaign_report, campaign_rows, is_campaign
from cavitybench.studies.reference import ensure_references
from cavitybench.studies.scenes import check_study_fields, scene_label, study_scene

#: Metrics a sweep tabulates and plots.
SWEEP_METRICS = (("Nu hot mean", "nu_hot_mean"), ("u_max at x = 0.5", "u_max"),
                 ("v_max at y = 0.5", "v_max"), ("Nu_max", "nu_max"), ("|psi| mid", "psi_mid"))


#: Scene fields a sweep varies besides Ra, with their labels.
AXES = {"pr": "Pr", "aspect": "aspect ratio", "horizontal_walls": "horizontal walls"}


def sweep_scenes(ras, scene: dict, vary: dict) -> list:
    """The scenes of a sweep: every Ra with every combination of the varied fields (``vary``:
    field -> values) on the base fields ``scene``."""
    axes = [k for k in AXES if vary.get(k)]
    out = []
    for ra in ras:
        for combo in itertools.product(*(vary[k] for k in axes)):
            out.append(study_scene(ra, **{**scene, **dict(zip(axes, combo))}))
    return out


def _metric_table(label, metric, scenes, solvers, by, ref_of) -> Table:
    rows = []
    for sc in scenes:
        ref = ref_of(sc, metric)
        rows.append([scene_label(sc.key_dict()),
                     "—" if ref is None else f"{ref.value:.6g} ({ref.source})"]
                    + [row_cell(by.get((s, sc.key())), metric, ref) for s in solvers])
    return Table(f"{label} over the sweep", ["scene", "reference"] + solvers, rows)


def _swept_axis(scenes) -> str | None:
    """The one numeric field (ra, pr, aspect) the scenes vary, with the others fixed; None
    when they vary several or the walls."""
    varying = [k for k in ("ra", "pr", "aspect", "horizontal_walls")
               if len({getattr(sc, k) for sc in scenes}) > 1]
    return varying[0] if len(varying) == 1 and varying[0] != "horizontal_walls" else None


def _metric_figure(label, metric, scenes, solvers, by, ref_of):
    axis = _swept_axis(scenes)
    if axis is None or not all(getattr(sc, axis) > 0 for sc in scenes):
        return None
    series = {}
    for s in solvers:
        pts = _magnitudes((getattr(sc, axis), by.get((s, sc.key()), {}).get(metric))
                          for sc in scenes)
        if pts[0]:
            series[s] = pts
    if not series:
        return None
    refs = _magnitudes((getattr(sc, axis), getattr(ref_of(sc, metric), "value", None))
                       for sc in scenes)
    lines = {"reference": refs} if refs[0] else {}
    name = {"ra": "Ra", "pr": "Pr", "aspect": "aspect ratio"}[axis]
    return plots.metric_against_ra(series, lines, metric, f"{label} against {name}", name)


def _magnitudes(points) -> tuple[list, list]:
    """(x, |value|) of the points with a nonzero value, as two lists (a log axis)."""
    kept = [(x, abs(v)) for x, v in points if v not in (None, 0)]
    return [p[0] for p in kept], [p[1] for p in kept]


def _runs_table(recs) -> Table:
    return Table("Runs", ["solver", "scene", "resolution", "status", "reason", "wall s",
                          "peak MB", "run key"],
                 [[r["solver"], scene_label(r["scene"]), str(r["resolution"]),
                   r["status"], r.get("reason") or "", fmt(r.get("wall_s"), 3),
                   fmt(r.get("peak_memory_mb"), 4), r["key"]]
                  for r in sorted(recs, key=lambda r: (r["solver"], r["ra"], r.get("pr", 0),
                                                       r.get("aspect", 0)))],
                 notes=["Run key: what `cavitybench export KEY` takes."])


def build_sweep_report(recs: list[dict], solvers: list[str], ras: list[float],
                       scene: dict | None = None, vary: dict | None = None,
                       store_root=None) -> Report:
    """Tables and figures of metrics over the scenes of a sweep (Ra, and the fields varied),
    each judged against its reference (:func:`cavitybench.analysis.reference.reference_for`: the
    literature, else the scene's stored in-house reference)."""
    scenes = sweep_scenes(ras, scene or {}, vary or {})

    def ref_of(sc, metric):
        return reference_for(sc.key_dict(), metric, store_root)

    by = {}
    for r in recs:
        by[(r["solver"], Scene.from_dict(r["scene"]).key())] = r
    tables = [_metric_table(lab, m, scenes, solvers, by, ref_of) for lab, m in SWEEP_METRICS]
    figures = [f for f in (_metric_figure(lab, m, scenes, solvers, by, ref_of)
                           for lab, m in SWEEP_METRICS) if f is not None]
    varied = [AXES[k] for k in AXES if (vary or {}).get(k)]
    title = f"cavitybench sweep: Ra = {', '.join(ra_tag(r) for r in ras)}" + (
        f"; over {', '.join(varied)}" if varied else "")
    return Report(title=title,
                  intro=["Each solver at its stated resolution over the sweep's scenes; errors "
                         "against each scene's reference: the primary literature value "
                         "(reference_data/primary.csv) where the literature covers the scene, "
                         "else its in-house (spectral) reference, built before the runs.",
                         ROW_CELL_NOTE],
                  tables=tables + [_runs_table(recs)], figures=figures)


@dataclasses.dataclass
class SweepStudy(Study):
    """Each solver at one resolution over a list of Ra and, optionally, of Pr, aspect ratios
    and horizontal walls (every combination), on the base fields ``scene``."""

    solvers: list
    ras: list
    resolutions: dict = dataclasses.field(default_factory=dict)
    #: Physical fields beyond Ra (pr, aspect, horizontal_walls); empty: the literature's scene.
    scene: dict = dataclasses.field(default_factory=dict)
    #: Fields varied besides Ra: field -> values.
    vary: dict = dataclasses.field(default_factory=dict)

    kind = "sweep"
    answer_tables = (" over the sweep",)

    def __post_init__(self):
        check_study_fields(self.scene, "sweep")
        check_study_fields(self.vary, "sweep varied")
        for key, values in self.vary.items():
            if not isinstance(values, list) or not values:
                raise InputError(f"sweep {key}", values, "a non-empty list")
        if len(self.scenes()) > 1000:
            raise InputError("sweep", f"{len(self.scenes())} scenes", "at most 1000 scenes")

    def scenes(self) -> list:
        return sweep_scenes(self.ras, self.scene, self.vary)

    def cases(self) -> list:
        return [Case(s, sc, self.resolutions.get(s)) for s in self.solvers
                for sc in self.scenes()]

    def execute(self, runner) -> list:
        ensure_references(self.scenes(), runner)
        return super().execute(runner)

    @classmethod
    def render(cls, record, store) -> Report:
        p = record.params
        scene, vary = p.get("scene") or {}, p.get("vary") or {}
        if is_campaign(sweep_scenes(p["ras"], scene, vary)):
            rows = campaign_rows(store, record.keys, [m for _, m in SWEEP_METRICS])
            return build_campaign_report(rows, p["solvers"], p["ras"], SWEEP_METRICS,
                                         [AXES[k] for k in AXES if vary.get(k)], store.root)
        return build_sweep_report(store.records(record.keys), p["solvers"], p["ras"], scene,
                                  vary, store.root)
