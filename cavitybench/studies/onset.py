"""`cavitybench onset`: the Rayleigh number where the steady flow loses its stability.

The onset of unsteadiness is a Hopf bifurcation: the rightmost complex pair of eigenvalues of
the steady state's linearisation crosses the imaginary axis. For each resolution the study runs
steady cases that ask for ``eigenvalues`` (a solver that computes them: the spectral one) and
locates the zero of the pair's growth rate g(Ra) in log Ra:

1. bracketing: from ``ra_start`` (one for every resolution, or one each) up by ``factor``
   until g > 0 (at most ``max_bracket`` runs);
2. the Illinois variant of regula falsi (Dowell & Jarratt 1971, BIT 11, 168-174) on
   g(log Ra) until the bracket is narrower than ``rtol`` (relative).

Every run after the first adds a shift at the frequency of the pair the previous run found
(the solver option ``eigen_track``; one given with ``--option`` is the first run's), so the
pair is followed from one Ra to the next. With ``--option eigen_search=tracked`` that shift is
the only one after the first run, in the pair's symmetry class where the solver has classes
(one factorisation a case instead of one per shift and class: what makes
the adiabatic onset near Ra = 1.8e8 affordable at the degrees it needs), which follows that pair
and no other: the first run's spread says it is the leading one there, and a last spread run at
the final bracket's stable end checks that no other eigenvalue crossed before it.

Ra_c is the zero of the straight line through the final bracket's two runs, and the angular
frequency omega_c (units alpha / L^2) is interpolated the same way; both are recomputed from
the stored rows when the report re-renders. Their uncertainty is the difference between the two
finest resolutions (with the bracket width, in quadrature).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time

from cavitybench.analysis import literature
from cavitybench.api.cost import expected_seconds
from cavitybench.api.solver import Status
from cavitybench.base.formatting import duration
from cavitybench.base.errors import InputError
from cavitybench.harness.runner import Case
from cavitybench.numerics.eigen import (EIGEN_CLASSES, EIGEN_SEARCH, EIGEN_TRACK,
                                        computes_eigenvalues)
from cavitybench.plugins.registry import available_solvers, get_solver_class
from cavitybench.report.model import Report, Table
from cavitybench.studies.base import Study, load_records
from cavitybench.studies.scenes import scene_tag, study_scene

#: Literature anchors: walls -> (source, quantity) in reference_data (Pr = 0.71 only).
ANCHORS = literature.ONSET_ANCHORS


def _pair(row: dict):
    """(growth rate, angular frequency) of the row's rightmost complex pair, or None."""
    ev = (row.get("run_extra") or {}).get("eigenvalues") or {}
    pair = ev.get("leading_pair")
    if row.get("status") != Status.CONVERGED or pair is None:
        return None
    return float(pair[0]), abs(float(pair[1]))


def crossing(rows: list[dict]) -> dict | None:
    """Ra_c and omega_c from the rows of one resolution: the tightest bracket (g < 0 below,
    g > 0 above), linear in log Ra between its ends; None without a bracket."""
    pairs = [(float(r["ra"]), _pair(r)) for r in rows]
    pts = sorted((ra,) + pair for ra, pair in pairs if pair is not None)
    below = [p for p in pts if p[1] < 0]
    above = [p for p in pts if p[1] >= 0]
    if not below or not above:
        return None
    lo = max(below, key=lambda p: p[0])
    hi = min((p for p in above if p[0] > lo[0]), key=lambda p: p[0], default=None)
    if hi is None:
        return None
    w = lo[1] / (lo[1] - hi[1])
    log_c = math.log(lo[0]) + w * (math.log(hi[0]) - math.log(lo[0]))
    return {"ra_c": math.exp(log_c), "omega_c": lo[2] + w * (hi[2] - lo[2]),
            "bracket": [lo[0], hi[0]], "growth": [lo[1], hi[1]],
            "width": hi[0] / lo[0] - 1.0}


@dataclasses.dataclass
class OnsetStudy(Study):
    """The onset of unsteadiness of one solver on a ladder of resolutions.

    Parameters
    ----------
    solver : str
    resolutions : list of int
        At least one; the two finest give the uncertainty.
    pr, aspect, horizontal_walls :
        The scene's physical fields besides Ra.
    ra_start : float or dict
        First Ra of the bracketing (below the onset): one for every resolution, or
        ``{str(resolution): Ra}`` naming each (a finer grid's onset can be far from a coarser
        one's: FEM's adiabatic onset moves by 1.4 % from 80^2 to 96^2).
    factor : float
        Ra ratio between bracketing runs (> 1).
    rtol : float
        Relative width of the final bracket.
    """

    solver: str = "spectral"
    resolutions: list = dataclasses.field(default_factory=lambda: [40, 48])
    pr: float = 0.71
    aspect: float = 1.0
    horizontal_walls: str = "adiabatic"
    ra_start: float | dict = 1e5
    factor: float = 2.0
    rtol: float = 1e-3
    max_bracket: int = 16
    max_refine: int = 12
    #: Solver options of every run (``--option KEY=VALUE``).
    options: dict = dataclasses.field(default_factory=dict)

    kind = "onset"

    def __post_init__(self):
        cls = get_solver_class(self.solver)
        cls.resolve_options(self.options)  # checked now
        if not computes_eigenvalues(cls):
            able = [n for n in available_solvers() if computes_eigenvalues(get_solver_class(n))]
            raise InputError("--solver", self.solver, f"a solver that computes eigenvalues "
                             f"(one of {able})")
        if not self.resolutions:
            raise InputError("--resolutions", self.resolutions, "at least one resolution")
        starts = self._starts()
        for name, value, ok, allowed in (
                *(("--ra-start", v, isinstance(v, (int, float)) and v > 0, "a number > 0")
                  for v in starts),
                ("--factor", self.factor, self.factor > 1, "a number > 1"),
                ("--rtol", self.rtol, 0 < self.rtol < 1, "a number in (0, 1)")):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise InputError(name, value, allowed)
        self._scene(starts[0])  # the physical fields checked now

    def _starts(self) -> list:
        """The first Ra of each resolution's search (``ra_start``: one, or one for each)."""
        if not isinstance(self.ra_start, dict):
            return [self.ra_start]
        self.ra_start = {str(k): v for k, v in self.ra_start.items()}
        if set(self.ra_start) != {str(n) for n in self.resolutions}:
            raise InputError("--ra-start", self.ra_start, "one value for every resolution "
                             f"or one for each of {list(self.resolutions)}")
        return list(self.ra_start.values())

    def start(self, n: int) -> float:
        """The first Ra of resolution ``n``'s bracketing."""
        if isinstance(self.ra_start, dict):
            return float(self.ra_start[str(n)])
        return float(self.ra_start)

    def _scene(self, ra: float):
        scene = study_scene(ra, self.pr, self.aspect, self.horizontal_walls)
        return scene.with_(outputs=("metrics", "eigenvalues"), name=f"onset-ra{ra:.6g}")

    def stem(self) -> str:
        # the walls always named; Pr and aspect where they leave the literature's scene
        rest = scene_tag({"ra": 1.0, "pr": self.pr, "aspect": self.aspect}).partition("-")[2]
        return f"onset-{self.solver}-{self.horizontal_walls}" + (f"-{rest}" if rest else "")

    def summary(self, record, report, store) -> list[str]:
        return list(report.intro)

    def cases(self) -> list:
        return [Case(self.solver, self._scene(self.start(n)), n, self.options)
                for n in self.resolutions]

    def expected_runs(self, store=None) -> tuple[dict, str | None]:
        """({resolution: runs} the search expects, what it expects the onset from): the
        bracketing from ``ra_start`` by ``factor`` to past an onset known beforehand (a stored
        one or the literature's, :func:`physical_onset`; without one, ``max_bracket``
        runs at most), then the regula falsi from a bracket of ``factor`` to ``rtol``. That
        converges superlinearly (order about 1.4): 1 + log2 log2 of the ratio of the two
        log-widths, 5 runs from a factor 2 to 1e-3, as the committed conducting searches took.
        With ``eigen_search=tracked``, one spread run more at the end."""
        guess = physical_onset({"pr": self.pr, "aspect": self.aspect,
                                "horizontal_walls": self.horizontal_walls}, store)
        ratio = math.log(self.factor) / math.log1p(self.rtol)
        refine = 0 if ratio <= 1 else 1 + math.ceil(math.log2(max(math.log2(ratio), 1.0)))
        refine = min(refine, self.max_refine)
        extra = int(self.options.get(EIGEN_SEARCH.name) == "tracked")
        out = {}
        for n in self.resolutions:
            start = self.start(n)
            if guess is None:
                bracket = 1 + self.max_bracket
            else:
                steps = math.log(guess[0] / start) / math.log(self.factor)
                bracket = 1 + min(max(math.ceil(steps), 1), self.max_bracket)
            out[n] = bracket + refine + extra
        return out, None if guess is None else guess[1]

    def announce(self, store) -> dict:
        """The line said before the search: its runs and seconds expected per resolution,
        from the solver's cost model (its eigenvalue search included where declared).
        Returns {n: runs}."""
        runs, source = self.expected_runs(store)
        cls = get_solver_class(self.solver)
        per = {n: expected_seconds(Case(self.solver, self._scene(self.start(n)), n,
                                        self.options)) for n in self.resolutions}
        total = sum(runs[n] * per[n] for n in self.resolutions)
        model = getattr(cls, "cost_model", None)
        how = ("its cost model" + ("" if model is None or model.eigen_s_coeff else
                                   ", which leaves out the eigenvalue search"))
        told = ", ".join(f"{runs[n]} at {n} ({per[n]:.3g} s each)" for n in self.resolutions)
        print(f"onset: expects about {sum(runs.values())} runs: {told}; about "
              f"{duration(total)} by {how}"
              + (f" (the bracketing aims past the onset known from {source})" if source else
                 f" (no onset known for this scene: the bracketing may take up to "
                 f"{self.max_bracket + 1} runs a resolution)")
              + ". Finished runs are reused: a stopped search resumes where it stopped.",
              file=sys.stderr, flush=True)
        return runs

    def execute(self, runner) -> list:
        specs = get_solver_class(self.solver).option_specs()
        tracks, by_class = EIGEN_TRACK.name in specs, EIGEN_CLASSES.name in specs
        expected = self.announce(runner.result_store())
        cases = []
        tally = {"runs": 0, "reused": 0, "computed": 0, "wall": 0.0, "t0": time.monotonic()}
        for n in self.resolutions:
            rows = []
            last = {}

            def run(ra, n=n, rows=rows, last=last, spread=False):
                options = dict(self.options)
                if options.get(EIGEN_SEARCH.name) == "tracked" and ("omega" not in last or spread):
                    options[EIGEN_SEARCH.name] = "spread"  # the first run looks everywhere
                if tracks and "omega" in last:
                    options[EIGEN_TRACK.name] = round(last["omega"], 6)  # follow the pair
                    if options.get(EIGEN_SEARCH.name) == "tracked" and by_class:
                        options[EIGEN_CLASSES.name] = last["class"]  # in its symmetry class
                case = Case(self.solver, self._scene(ra), n, options)
                cases.append(case)
                stored = runner.result_store().has(case.key)
                row = runner([case], f"onset {n}", estimate=False, quiet=True)[case.key]
                rows.append(row)
                pair = _pair(row)
                tally["runs"] += 1
                tally["reused"] += stored
                if not stored:
                    tally["computed"] += 1
                    tally["wall"] += row.get("wall_s") or 0.0
                left = sum(expected[m] for m in self.resolutions) - tally["runs"]
                each = tally["wall"] / tally["computed"] if tally["computed"] else None
                self._progress(n, rows, expected[n], ra, row, pair, stored, spread,
                               None if each is None else max(left, 0) * each)
                if pair is None:
                    raise InputError("onset", f"{self.solver} {n} at Ra = {ra:.6g}",
                                     "a converged steady state with eigenvalues (status "
                                     f"{row.get('status')}: {row.get('reason')})")
                if spread:
                    return row
                last["omega"] = pair[1]
                last["class"] = row["run_extra"]["eigenvalues"].get("leading_pair_class")
                return pair[0]

            ra = self.start(n)
            g = run(ra)
            if g >= 0:
                raise InputError("--ra-start", ra, f"a Rayleigh number below resolution {n}'s "
                                 f"onset (the growth rate there is {g:.4g} >= 0)")
            lo, g_lo, hi, g_hi = ra, g, None, None
            for _ in range(self.max_bracket):
                ra *= self.factor
                g = run(ra)
                if g >= 0:
                    hi, g_hi = ra, g
                    break
                lo, g_lo = ra, g
            if hi is None:
                raise InputError("onset", f"{self.solver} {n}", f"a crossing below Ra = {ra:.4g}"
                                 f" (growth rate still {g:.4g})")
            side = 0
            for _ in range(self.max_refine):
                if hi / lo - 1 <= self.rtol:
                    break
                a, b = math.log(lo), math.log(hi)
                mid = math.exp(a + g_lo / (g_lo - g_hi) * (b - a))
                mid = min(max(mid, lo * (1 + 0.1 * self.rtol)), hi / (1 + 0.1 * self.rtol))
                g = run(mid)
                if g < 0:
                    lo, g_lo = mid, g
                    if side == -1:
                        g_hi /= 2  # Illinois: halve the stale end's value
                    side = -1
                else:
                    hi, g_hi = mid, g
                    if side == 1:
                        g_lo /= 2
                    side = 1
            if self.options.get(EIGEN_SEARCH.name) == "tracked":
                self._check_nothing_else_crossed(run, lo, n)
        print(f"onset: {tally['runs']} runs, {tally['reused']} reused, in "
              f"{duration(time.monotonic() - tally['t0'])}", file=sys.stderr, flush=True)
        return cases

    @staticmethod
    def _progress(n, rows, expected, ra, row, pair, stored, spread, left) -> None:
        """One line per run of the search: its place in the expected count, what it found,
        the bracket so far and its width, and ``left``: the seconds the runs still expected
        take at the mean wall time of those run so far."""
        found = ("no eigenvalues: " + str(row.get("status")) if pair is None else
                 f"growth {pair[0]:+.4g}, omega {pair[1]:.6g}")
        bracket = crossing(rows)  # the tightest bracket of the runs so far
        where = "bracketing" if bracket is None else (
            f"bracket {bracket['bracket'][0]:.6g} .. {bracket['bracket'][1]:.6g}, width "
            f"{100 * bracket['width']:.3g} %")
        how = "reused" if stored else f"{(row.get('wall_s') or 0.0):.3g} s"
        done = len(rows)
        print(f"onset {n} [run {done} of about {max(expected, done)}] Ra = {ra:.6g}: "
              f"{found}{' (spread check)' if spread else ''} ({how}); {where}"
              + ("" if not left else f"; about {duration(left)} left"),
              file=sys.stderr, flush=True)

    def _check_nothing_else_crossed(self, run, lo: float, n: int) -> None:
        """A tracked search follows one pair; another may cross first (at low resolution or
        far from the onset the leading pair changes mode and symmetry class as Ra grows). The
        bracket's stable end is run again with the spread search in every class: any
        eigenvalue there with a positive real part makes the tracked crossing a later one."""
        row = run(lo, spread=True)
        lead = row["run_extra"]["eigenvalues"]["leading"]
        if lead[0] >= 0:
            raise InputError("onset", f"{self.solver} {n}: eigen_search=tracked", "a search "
                             f"whose stable end is stable (at Ra = {lo:.6g} the spread search "
                             f"finds {lead[0]:.4g} {lead[1]:+.4g}i growing in the "
                             f"{row['run_extra']['eigenvalues']['leading_class']} class: "
                             "another pair crossed first; start nearer the onset or search "
                             "with eigen_search=spread)")

    @classmethod
    def result(cls, record, store) -> dict:
        """{resolution: crossing} and the estimate with its uncertainty, from stored rows."""
        p = record.params
        rows = store.records(record.keys)
        per = {}
        for n in p["resolutions"]:
            c = crossing([r for r in rows if int(r["resolution"]) == int(n)])
            if c is not None:
                per[int(n)] = c
        out = {"per_resolution": per, "ra_c": None, "omega_c": None,
               "ra_c_uncertainty": None, "omega_c_uncertainty": None}
        if per:
            finest = per[max(per)]
            out["ra_c"], out["omega_c"] = finest["ra_c"], finest["omega_c"]
            if len(per) >= 2:
                ladder = sorted(per)
                prev = per[ladder[-2]]
                bracket = finest["width"] * finest["ra_c"] / 2
                out["ra_c_uncertainty"] = math.hypot(finest["ra_c"] - prev["ra_c"], bracket)
                out["omega_c_uncertainty"] = abs(finest["omega_c"] - prev["omega_c"])
        return out

    @classmethod
    def render(cls, record, store) -> Report:
        p = record.params
        res = cls.result(record, store)
        rows = []
        for n, c in sorted(res["per_resolution"].items()):
            rows.append([str(n), f"{c['ra_c']:.6g}", f"{c['omega_c']:.6g}",
                         f"{c['bracket'][0]:.6g} .. {c['bracket'][1]:.6g}",
                         f"{c['growth'][0]:.3g} / {c['growth'][1]:.3g}"])
        intro = [f"{p['solver']}: Pr = {p['pr']:g}, aspect {p['aspect']:g}, "
                 f"{p['horizontal_walls']} horizontal walls. The onset is where the rightmost "
                 "complex pair of the steady state's eigenvalues crosses the imaginary axis "
                 "(growth rate 0); omega_c is its angular frequency in units alpha / L^2."]
        if res["ra_c"] is not None:
            u = res["ra_c_uncertainty"]
            intro.append(f"Ra_c = {res['ra_c']:.6g}" + ("" if u is None else f" ± {u:.2g}")
                         + f", omega_c = {res['omega_c']:.6g}"
                         + ("" if res["omega_c_uncertainty"] is None else
                            f" ± {res['omega_c_uncertainty']:.2g}")
                         + " (uncertainty: the change between the two finest resolutions, with "
                         "half the final bracket, in quadrature).")
            source, quantity = ANCHORS.get(p["horizontal_walls"], (None, None))
            anchor = literature.get(source, None, quantity, p["pr"]) if source and \
                p["aspect"] == 1.0 else None
            if anchor is not None:
                intro.append(f"Literature: {anchor.source} Ra_c = {anchor.value:.3g} "
                             f"({anchor.status}); ours differs by "
                             f"{100 * (res['ra_c'] / anchor.value - 1):+.2f} %.")
            judge = cls._in_house_reference(record, store, res)
            if judge is not None:
                intro.append(judge)
        return Report(title=f"cavitybench onset of unsteadiness: {p['solver']}, "
                            f"{p['horizontal_walls']} walls, Pr = {p['pr']:g}",
                      intro=intro, tables=[Table("Onset per resolution", [
                          "resolution", "Ra_c", "omega_c", "final bracket",
                          "growth rates at its ends"], rows), cls._runs_table(record, store)])

    @staticmethod
    def _in_house_reference(record, store, res) -> str | None:
        """The sentence that sets this onset against a more accurate one stored for the same
        scene (another solver's, or this solver's finer search; :func:`stored_onsets`), with
        the difference and whether the two uncertainties (in quadrature) cover it; None when
        no stored onset is more accurate than this one."""
        p = record.params
        others = [(o, r) for o, r in stored_onsets(store, p["pr"], p["aspect"],
                                                   p["horizontal_walls"]) if o.stem != record.stem]
        if not others:
            return None
        other, ref = others[0]  # the most accurate of the others
        u, u_ref = res["ra_c_uncertainty"], ref["ra_c_uncertainty"]
        if u_ref is None or (u is not None and u_ref / ref["ra_c"] >= u / res["ra_c"]):
            return None
        d = res["ra_c"] - ref["ra_c"]
        text = (f"In-house reference: {other.params['solver']} onset ({other.stem}) "
                f"Ra_c = {ref['ra_c']:.6g} ± {u_ref:.2g}, omega_c = {ref['omega_c']:.6g}; "
                f"ours differs by {100 * d / ref['ra_c']:+.2f} % in Ra_c and "
                f"{100 * (res['omega_c'] / ref['omega_c'] - 1):+.2f} % in omega_c")
        if u is None:
            return text + " (ours has no uncertainty: one resolution)."
        both = math.hypot(u, u_ref)
        return text + (f"; the two uncertainties together (± {both:.2g}) "
                       + ("cover the difference." if abs(d) <= both
                          else "do not cover the difference."))

    @staticmethod
    def _runs_table(record, store) -> Table:
        """Every run of the search, in its order: where it looked (the spread of shifts over
        both classes, or the one tracked shift in one class) and what it found."""
        rows = []
        for r in store.records(record.keys):
            ev = (r.get("run_extra") or {}).get("eigenvalues") or {}
            o = r.get("options") or {}
            track = float(o.get(EIGEN_TRACK.name, 0))
            tracked = o.get(EIGEN_SEARCH.name) == "tracked" and track > 0
            if tracked:
                where = f"tracked: {track:.6g}i"
            else:
                where = "spread" + (f" + {track:.6g}i" if track > 0 else "")
            if o.get(EIGEN_CLASSES.name, "both") != "both":
                where += f", {o[EIGEN_CLASSES.name]}"
            pair, lead = ev.get("leading_pair"), ev.get("leading")
            rows.append([str(r["resolution"]), f"{float(r['ra']):.6g}", where,
                         "—" if pair is None else f"{pair[0]:.4g} ± {pair[1]:.6g}i "
                         f"({ev.get('leading_pair_class')})",
                         "—" if lead is None or tracked else f"{lead[0]:.4g} "
                         f"({ev.get('leading_class')})",
                         f"{(r.get('run_extra') or {}).get('eigenvalues_s', float('nan')):.3g}",
                         r["key"]])
        return Table("Runs of the search", ["resolution", "Ra", "shifts", "leading pair",
                                            "rightmost overall", "eigen s", "run key"], rows,
                     notes=["A tracked run looks only near the frequency the previous run "
                            "found, in that pair's symmetry class; the first run of each "
                            "resolution and, with eigen_search=tracked, a last one at the "
                            "final bracket's stable end look everywhere (rightmost overall: "
                            "nothing there may grow)."])


def result_json(record, store) -> dict:
    """The ``onset --json`` object."""
    res = OnsetStudy.result(record, store)
    return {"solver": record.params["solver"], "ra_c": res["ra_c"], "omega_c": res["omega_c"],
            "ra_c_uncertainty": res["ra_c_uncertainty"],
            "omega_c_uncertainty": res["omega_c_uncertainty"],
            "per_resolution": {str(n): {k: c[k] for k in ("ra_c", "omega_c", "bracket")}
                               for n, c in res["per_resolution"].items()}}


def stored_onsets(store, pr: float, aspect: float, walls: str) -> list:
    """[(record, result)] of every onset study in ``store`` for the scene (Pr, aspect, walls)
    that found a crossing, the most accurate first: by the relative uncertainty of Ra_c, a
    study without one (a single resolution) after every study with one. A store may hold
    several (the spectral reference and a FEM search of the same scene); what judges the others
    must be the one that knows the onset best, not the first file name."""
    found = []
    for record in load_records(store.root):
        p = record.params
        if record.kind == "onset" and (p["pr"], p["aspect"], p["horizontal_walls"]) == \
                (pr, aspect, walls):
            res = OnsetStudy.result(record, store)
            if res["ra_c"] is not None:
                found.append((record, res))

    def accuracy(item):
        u = item[1]["ra_c_uncertainty"]
        return (u is None, math.inf if u is None else u / item[1]["ra_c"], item[0].stem)

    return sorted(found, key=accuracy)


def physical_onset(scene_dict: dict, store=None, with_frequency: bool = False):
    """(Ra_c, where it comes from) for the scene's Pr, aspect and walls: the most accurate
    stored onset study of this store for them (:func:`stored_onsets`), else the literature
    anchor (Pr = 0.71, the square), else None. ``with_frequency``: (Ra_c, source, omega_c),
    omega_c None for an anchor."""
    pr = float(scene_dict.get("pr", 0.71))
    aspect = float(scene_dict.get("aspect", 1.0))
    walls = scene_dict.get("horizontal_walls", "adiabatic")
    if store is not None:
        onsets = stored_onsets(store, pr, aspect, walls)
        if onsets:
            record, res = onsets[0]
            found = (res["ra_c"], f"cavitybench onset ({record.stem})", res["omega_c"])
            return found if with_frequency else found[:2]
    anchor = literature.onset_anchor({"pr": pr, "aspect": aspect, "horizontal_walls": walls})
    if anchor is None:
        return None
    return (anchor.value, anchor.source, None) if with_frequency else (anchor.value,
                                                                       anchor.source)
