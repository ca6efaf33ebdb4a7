"""`cavitybench reference`: the in-house reference of a scene and every run's profile errors.

The study runs the reference solver (default: the spectral one) on a ladder refined until its
two finest runs agree (:func:`cavitybench.analysis.reference.build_converged_reference`; an algebraic
solver's finest three are Richardson-extrapolated instead,
:func:`cavitybench.analysis.reference.build_reference`), stores it with a FEM Richardson cross-check
beside it, and reports its scalars against the cross-check and the literature, and the profile
errors of every stored run of the scene.
"""

from __future__ import annotations

import dataclasses

from cavitybench.analysis import literature
from cavitybench.analysis.literature import literature_scene, primary
from cavitybench.analysis.reference import (PROFILES, build_converged_reference, build_reference,
                                            load_reference, profile_errors, profile_method,
                                            save_reference, scene_rows)
from cavitybench.analysis.uncertainty import with_uncertainty
from cavitybench.api.solver import Status
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import ra_tag
from cavitybench.harness.runner import Case
from cavitybench.plugins.registry import available_solvers, get_solver_class, preferred_solver
from cavitybench.report import plots
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study
from cavitybench.studies.scenes import scene_label, scene_tag, study_scene


def _how(meta: dict) -> str:
    ladder = "/".join(map(str, meta["resolutions"]))
    if meta.get("kind") == "converged":
        verdict = ("agree" if meta["converged"] else "do NOT agree")
        return (f"The finest run of {meta['solver']} on the ladder {ladder}: its two finest "
                f"runs {verdict} to the stated tolerance {meta['tolerance']:.0e} (largest "
                f"relative change of Nu, u_max, v_max: {meta['change']:.1e}); each value's "
                "uncertainty is its change between them.")
    if meta["extrapolated"]:
        return (f"Richardson-extrapolated from {meta['solver']} at {ladder} with the observed "
                f"Nu order {meta['order']:.2f}")
    return (f"the finest {meta['solver']} run ({meta['resolutions'][-1]}): the triplet did not "
            "converge monotonically")


def _scalars_table(ref: dict, cross: dict | None, scene_dict: dict) -> Table:
    ra = float(scene_dict["ra"])
    rows = []
    for m, v in ref["scalars"].items():
        lit = primary(ra, m) if literature_scene(scene_dict) else None
        u = ref["uncertainty"].get(m)
        row = [m, f"{v:.10g}" + ("" if u is None else f" ± {u:.2g}")]
        if cross is not None:
            c = cross["scalars"].get(m)
            row += [with_uncertainty(c, cross["uncertainty"].get(m), 7),
                    "—" if c is None or not v else f"{100 * (c / v - 1):+.4f} %"]
        row += ["—" if lit is None else f"{lit.text or lit.value} ({lit.source})",
                "—" if lit is None or not lit.value else f"{100 * (v / lit.value - 1):+.4f} %"]
        rows.append(row)
    columns = ["quantity", f"in-house ({ref['meta']['solver']})"]
    if cross is not None:
        columns += [f"cross-check ({cross['meta']['solver']}, Richardson)",
                    "cross-check - in-house"]
    columns += ["primary literature", "in-house - literature"]
    notes = ["± u: the reference's own uncertainty (a converged ladder: the change between its "
             "two finest runs; Richardson: |f_ext - f_finest|)."]
    if cross is not None:
        notes.append("Cross-check: " + _how(cross["meta"]) + ".")
    return Table("Reference scalars", columns, rows, notes=notes)


def _errors_table(ok: list, ref: dict, store) -> Table:
    rows = []
    for r in sorted(ok, key=lambda r: (r["solver"], r["resolution"])):
        errs = profile_errors(store.arrays(r["key"]), ref, profile_method(r["solver"]))
        rows.append([r["solver"], str(r["resolution"])] +
                    [("—" if lab not in errs else f"{100 * errs[lab][0]:.3g} / "
                      f"{100 * errs[lab][1]:.3g}") for lab, _, _ in PROFILES])
    return Table("Profile errors against the in-house reference (relative L2 / max, %)",
                 ["solver", "resolution"] + [lab for lab, _, _ in PROFILES], rows,
                 notes=["Each profile resampled on 201 points (a spectral run's by its "
                        "polynomial, the others' by a cubic spline); errors "
                        "relative to the reference's max |f|. Every stored converged run "
                        "of this scene is listed, whatever its options."])


def _figure(ok: list, ref: dict, ra: float, store):
    finest = {}
    for r in ok:
        if r["solver"] not in finest or r["resolution"] > finest[r["solver"]]["resolution"]:
            finest[r["solver"]] = r
    return plots.profiles([("in-house reference", ref["arrays"])] +
                          [(f"{s} (finest)", store.arrays(finest[s]["key"]))
                           for s in sorted(finest)],
                          f"Ra = {ra_tag(ra)}: mid-line profiles against the in-house reference")


def build_reference_report(scene_dict: dict, store) -> Report:
    """The reference of one scene and the profile errors of every stored run of it."""
    ref = load_reference(store.root, scene_dict)
    title = f"cavitybench in-house reference: {scene_label(scene_dict)}"
    if ref is None:
        return Report(title=title, intro=["no reference stored"])
    cross = load_reference(store.root, scene_dict, CROSS_CHECK)
    ok = [r for r in scene_rows(store.records(), scene_dict) if r["status"] == Status.CONVERGED]
    fig = _figure(ok, ref, float(scene_dict["ra"]), store)
    return Report(title=title, intro=[_how(ref["meta"])],
                  tables=[_scalars_table(ref, cross, scene_dict), _errors_table(ok, ref, store)],
                  figures=[fig] if fig is not None else [])


#: The stored variant name of the cross-check reference.
CROSS_CHECK = "crosscheck"


def ensure_references(scenes, runner) -> None:
    """The in-house reference of every scene outside the literature that the store lacks,
    built first (a :class:`ReferenceStudy` without cross-check), so that every run of a study
    has errors to report (:func:`cavitybench.analysis.reference.reference_for`)."""
    done = set()
    for scene in scenes:
        sd = scene.key_dict()
        if literature.literature_scene(sd) or scene.key() in done:
            continue
        done.add(scene.key())
        if load_reference(runner.store, sd) is None:
            ReferenceStudy(scene.ra, cross_check=None, pr=scene.pr, aspect=scene.aspect,
                           horizontal_walls=scene.horizontal_walls).run(runner)


@dataclasses.dataclass
class ReferenceStudy(Study):
    """The in-house reference of one scene.

    Parameters
    ----------
    ra, pr, aspect, horizontal_walls :
        The scene (the preset at ``ra`` with these fields).
    solver : str, optional
        The reference solver (None: the available solver preferred for references,
        :func:`~cavitybench.plugins.registry.preferred_solver`: the spectral one).
    resolutions : list, optional
        Its ladder. None: for an exponentially converging solver, its resolution for the
        scene and then 16 more at a time until the two finest agree to ``tolerance`` (at most
        ``max_levels`` runs); for an algebraic one, 16, 24, 32, 48 (Richardson on the finest
        three).
    tolerance : float
        Largest relative change of Nu, u_max and v_max between the two finest runs of a
        converged ladder.
    cross_check : str, optional
        A solver whose Richardson-extrapolated ladder ``cross_check_resolutions`` is built
        beside the reference and shown side by side (None: none).
    """

    ra: float = 1e5
    solver: str | None = None
    resolutions: list | None = None
    pr: float = 0.71
    aspect: float = 1.0
    horizontal_walls: str = "adiabatic"
    tolerance: float = 1e-6
    max_levels: int = 3
    cross_check: str | None = "fem"
    cross_check_resolutions: list = dataclasses.field(default_factory=lambda: [16, 24, 32])

    kind = "reference"
    answer_tables = ("Reference scalars",)

    def __post_init__(self):
        if self.solver is None:
            self.solver = preferred_solver("reference", available_solvers())
        self.scene()  # the physical fields checked now
        exponential = get_solver_class(self.solver).convergence == "exponential"
        needed = 2 if exponential else 3
        if self.resolutions is not None and len(self.resolutions) < needed:
            raise InputError("--resolutions", self.resolutions,
                             f"at least {needed} resolutions for {self.solver}")
        if not (0 < self.tolerance < 1):
            raise InputError("--tolerance", self.tolerance, "a number in (0, 1)")
        if self.cross_check is not None and (self.cross_check == self.solver
                                             or self.cross_check not in available_solvers()):
            self.cross_check = None

    def scene(self):
        return study_scene(self.ra, self.pr, self.aspect, self.horizontal_walls)

    def stem(self) -> str:
        return f"reference-{scene_tag(self.scene().key_dict())}"

    def _ladder(self) -> list:
        if self.resolutions is not None:
            return list(self.resolutions)
        cls = get_solver_class(self.solver)
        if cls.convergence == "exponential":
            n0 = cls.resolution_for(self.scene())
            return [n0, n0 + 16]
        return [16, 24, 32, 48]

    def cases(self) -> list:
        scene = self.scene()
        cases = [Case(self.solver, scene, n) for n in self._ladder()]
        if self.cross_check is not None:
            cases += [Case(self.cross_check, scene, n) for n in self.cross_check_resolutions]
        return cases

    def execute(self, runner) -> list:
        scene = self.scene()
        store = runner.result_store()
        sd = scene.key_dict()
        cases = [Case(self.solver, scene, n) for n in self._ladder()]
        rows = runner(cases, "reference")
        try:
            if get_solver_class(self.solver).convergence == "exponential":
                ref = self._refine_until_converged(runner, cases, rows)
            else:
                ref = build_reference([rows[c.key] for c in cases], store.arrays, sd)
        except ValueError as exc:
            raise InputError("--resolutions", [c.resolution for c in cases], "a ladder of "
                             f"converged runs ({exc})") from None
        save_reference(store.root, sd, ref)
        if self.cross_check is not None:
            cases += self._cross_check(runner)
        return cases

    def _refine_until_converged(self, runner, cases: list, rows: dict) -> dict:
        """The converged reference of an exponentially converging solver: 16 more degrees at
        a time until its two finest runs agree (or the ladder given, or max_levels, ends);
        ``cases`` and ``rows`` grow with the runs added."""
        store, sd = runner.result_store(), self.scene().key_dict()
        while True:
            ref = build_converged_reference([rows[c.key] for c in cases], store.arrays, sd,
                                            self.tolerance)
            if (ref["meta"]["converged"] or self.resolutions is not None
                    or len(cases) >= self.max_levels):
                return ref
            cases.append(Case(self.solver, self.scene(), cases[-1].resolution + 16))
            rows.update(runner(cases[-1:], "reference"))

    def _cross_check(self, runner) -> list:
        """The cross-check's Richardson reference beside the main one; its cases."""
        scene, store = self.scene(), runner.result_store()
        sd = scene.key_dict()
        extra = [Case(self.cross_check, scene, n) for n in self.cross_check_resolutions]
        more = runner(extra, "cross-check")
        try:
            save_reference(store.root, sd, build_reference(
                [more[c.key] for c in extra], store.arrays, sd), CROSS_CHECK)
        except ValueError:
            pass  # no cross-check without three converged runs; the report shows none
        return extra

    def params(self) -> dict:
        return {"scene": self.scene().key_dict()}

    @classmethod
    def render(cls, record, store) -> Report:
        return build_reference_report(record.params["scene"], store)
