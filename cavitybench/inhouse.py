"""`cavitybench reference`: the in-house reference of a scene and every run's profile errors.

The study runs the reference solver (default: FEM) on a ladder, builds the reference from the
finest three runs (:func:`cavitybench.profiles.build_reference`), stores it, and reports its
scalars against the literature and the profile errors of every stored run of the scene.
"""

from __future__ import annotations

import dataclasses

from .errors import InputError
from .formatting import fmt, ra_tag
from .profiles import PROFILES, build_reference, load_reference, profile_errors, save_reference
from .profiles import scene_rows
from .reference import primary
from .report import Report, Table
from .scene import scene_for_ra
from .study import Study


def _how(meta: dict) -> str:
    if meta["extrapolated"]:
        return (f"Richardson-extrapolated from {meta['solver']} at "
                f"{'/'.join(map(str, meta['resolutions']))} with the observed Nu order "
                f"{meta['order']:.2f}")
    return (f"the finest {meta['solver']} run ({meta['resolutions'][-1]}): the triplet did not "
            "converge monotonically")


def _scalars_table(ref: dict, ra: float) -> Table:
    rows = []
    for m, v in ref["scalars"].items():
        lit = primary(ra, m)
        rows.append([m, fmt(v, 7), "—" if lit is None else f"{lit.value:.6g} ({lit.source})",
                     "—" if lit is None else f"{100 * (v / lit.value - 1):+.4f} %"])
    return Table("Reference scalars", ["quantity", "in-house", "primary literature",
                                       "difference"], rows)


def _errors_table(ok: list, ref: dict, store) -> Table:
    rows = []
    for r in sorted(ok, key=lambda r: (r["solver"], r["resolution"])):
        errs = profile_errors(store.arrays(r["key"]), ref)
        rows.append([r["solver"], str(r["resolution"])] +
                    [("—" if lab not in errs else f"{100 * errs[lab][0]:.3g} / "
                      f"{100 * errs[lab][1]:.3g}") for lab, _, _ in PROFILES])
    return Table("Profile errors against the in-house reference (relative L2 / max, %)",
                 ["solver", "resolution"] + [lab for lab, _, _ in PROFILES], rows,
                 notes=["Each profile resampled (cubic spline) on 201 points; errors "
                        "relative to the reference's max |f|. Every stored converged run "
                        "of this scene is listed, whatever its options."])


def _figure(ok: list, ref: dict, ra: float, store):
    from . import plots

    finest = {}
    for r in ok:
        if r["solver"] not in finest or r["resolution"] > finest[r["solver"]]["resolution"]:
            finest[r["solver"]] = r
    return plots.profiles([("in-house reference", ref["arrays"])] +
                          [(f"{s} (finest)", store.arrays(finest[s]["key"]))
                           for s in sorted(finest)],
                          f"Ra = {ra:g}: mid-line profiles against the in-house reference")


def build_inhouse_report(scene_dict: dict, store) -> Report:
    """The reference of one scene and the profile errors of every stored run of it."""
    ref = load_reference(store.root, scene_dict)
    ra = float(scene_dict["ra"])
    if ref is None:
        return Report(title=f"in-house reference, Ra = {ra:g}", intro=["no reference stored"])
    ok = [r for r in scene_rows(store.records(), scene_dict) if r["status"] == "converged"]
    fig = _figure(ok, ref, ra, store)
    return Report(title=f"cavitybench in-house reference: Ra = {ra:g}", intro=[_how(ref["meta"])],
                  tables=[_scalars_table(ref, ra), _errors_table(ok, ref, store)],
                  figures=[fig] if fig is not None else [])


@dataclasses.dataclass
class ReferenceStudy(Study):
    """The in-house reference of the scene at ``ra``: ``solver`` on ``resolutions`` (None:
    the available solver preferred for references,
    :func:`~cavitybench.registry.preferred_solver`)."""

    ra: float = 1e5
    solver: str | None = None
    resolutions: list = dataclasses.field(default_factory=lambda: [16, 24, 32, 48])

    kind = "inhouse"

    def __post_init__(self):
        if self.solver is None:
            from .registry import available_solvers, preferred_solver

            self.solver = preferred_solver("reference", available_solvers())
        if len(self.resolutions) < 3:
            raise InputError("--resolutions", self.resolutions, "at least three resolutions")

    def stem(self) -> str:
        return f"inhouse-ra{ra_tag(self.ra)}"

    def cases(self) -> list:
        from .runner import Case

        return [Case(self.solver, scene_for_ra(self.ra), n) for n in self.resolutions]

    def execute(self, runner) -> list:
        cases = self.cases()
        rows = runner(cases, "reference")
        store = runner.result_store()
        scene = cases[0].scene.key_dict()
        try:
            ref = build_reference([rows[c.key] for c in cases], store.arrays, scene)
        except ValueError as exc:
            raise InputError("--resolutions", self.resolutions, "a ladder with three "
                             f"converged runs ({exc})") from None
        save_reference(store.root, scene, ref)
        return cases

    def params(self) -> dict:
        return {"scene": scene_for_ra(self.ra).key_dict()}

    @classmethod
    def render(cls, record, store) -> Report:
        return build_inhouse_report(record.params["scene"], store)
