"""Studies: one shape for every comparison cavitybench runs, registered by kind.

A study (compare, sweep, refine, tradeoff, stability, transient, reference) is a small class
with three roles, after benchopt's benchmark roles and py-pde's registries:

1. its **parameters** are the fields of a dataclass, checked when it is made (a script gets
   the same :class:`~cavitybench.base.errors.InputError` as the command line);
2. :meth:`Study.cases` builds the cases it runs (:meth:`Study.execute` runs them; a study
   whose later cases depend on earlier results, like the transient snapshots, overrides it);
3. :meth:`Study.render` builds its report from stored rows alone, so ``cavitybench report``
   re-renders every stored study without running anything.

A finished study is kept in the store as a :class:`StudyRecord` (``studies/<stem>.json``:
its kind, its parameters and the run keys it shows). From Python::

    from cavitybench.studies.base import Runner, run_study
    from cavitybench.studies.sweep import SweepStudy

    record, report = run_study(SweepStudy(solvers=["fd"], ras=[1e3, 1e4]), Runner("results"))

New kinds register by subclassing with a ``kind``; :meth:`Study.from_name` finds them, and
loads a kind it has not seen yet from the entry-point group ``cavitybench.studies`` (where the
built-in studies are registered, as a third-party package would register its own).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import sys
import time
from abc import ABC, abstractmethod
from collections import Counter
from pathlib import Path
from typing import ClassVar

from cavitybench import __version__
from cavitybench.api.checkpoint import DEFAULT_INTERVAL_S
from cavitybench.api.cost import check_affordable
from cavitybench.base.atomic import write_text
from cavitybench.base.errors import InputError
from cavitybench.base.paths import checked_key, file_name, writable_directory
from cavitybench.harness.execution import run_cases
from cavitybench.harness.store import ResultStore
from cavitybench.plugins import registry
from cavitybench.plugins.entrypoints import entry_points
from cavitybench.report.model import text_table

#: The entry-point group of study kinds.
ENTRY_POINT_GROUP = "cavitybench.studies"


@dataclasses.dataclass
class StudyRecord:
    """What a study ran, kept in the store so that its report re-renders alone."""

    kind: str
    stem: str  #: the report's file stem
    params: dict = dataclasses.field(default_factory=dict)
    keys: list = dataclasses.field(default_factory=list)

    def save(self, store_root) -> Path:
        path = Path(store_root) / "studies" / f"{self.stem}.json"
        write_text(path, json.dumps(dataclasses.asdict(self), indent=1))
        return path


#: Study kinds stored under an earlier name -> their name now. The stem stays as stored: it
#: names the report files a user already has.
RENAMED_KINDS = {"inhouse": "reference"}


def load_records(store_root) -> list[StudyRecord]:
    """Every study stored in ``store_root``, each under its kind's current name
    (:data:`RENAMED_KINDS`); a comparison stored by the layout before studies is migrated:
    ``compare_selection.json``. A record that is not one (:func:`read_record`: unreadable,
    the wrong shape, a stem or key that is no name) is set aside like a damaged row, with one
    warning, and the rest are returned."""
    folder = Path(store_root) / "studies"
    records = []
    for path in sorted(folder.glob("*.json")) if folder.is_dir() else []:
        try:
            records.append(read_record(path))
        except Exception as exc:  # any damage: set aside, never a crash of the report
            set_aside(Path(store_root), path, f"{type(exc).__name__}: {exc}")
    for record in records:
        record.kind = RENAMED_KINDS.get(record.kind, record.kind)
    legacy = Path(store_root) / "compare_selection.json"
    if legacy.exists() and not any(r.kind == "compare" and r.stem == "compare" for r in records):
        sel = json.loads(legacy.read_text())
        records.insert(0, StudyRecord("compare", "compare", {
            "solvers": sel["solvers"], "ras": sel["ras"], "reference": sel.get("reference")},
            sel["keys"]))
    return records


def read_record(path: Path) -> StudyRecord:
    """The study record in ``path``; ValueError (or an OSError) unless it is a regular file
    holding ``{"kind": str, "stem": name, "params": dict, "keys": [run key, ...]}``."""
    if path.is_symlink() or not path.is_file():
        raise ValueError("not a regular file")
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or set(data) != {"kind", "stem", "params", "keys"}:
        raise ValueError("not a study record (kind, stem, params, keys)")
    if not isinstance(data["kind"], str) or not isinstance(data["params"], dict) \
            or not isinstance(data["keys"], list):
        raise ValueError("a field of the wrong type")
    file_name(data["stem"], "its stem")
    for key in data["keys"]:
        checked_key(key, "a run key of it")
    return StudyRecord(**data)


def set_aside(store_root: Path, path: Path, why: str) -> None:
    """Move a damaged study record to ``quarantine/`` (one warning); never raises."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    try:
        (store_root / "quarantine").mkdir(exist_ok=True)
        os.replace(path, store_root / "quarantine" / f"study-{path.name}.{stamp}")
        where = "set aside in quarantine/"
    except OSError as exc:
        where = f"not used, and could not be set aside ({exc.strerror or exc})"
    print(f"warning: store {store_root}: study record {path.name} {where} ({why}); the "
          "other reports render without it", file=sys.stderr)


@dataclasses.dataclass
class Runner:
    """Where and how a study's cases run (:func:`cavitybench.harness.execution.run_cases`)."""

    store: str = "results"
    jobs: int = 1
    executor: str = "local"
    scheduler: str | None = None
    hard_timeout: float | None = None
    memory_limit: float | None = None
    time_budget: float | None = None
    force: bool = False
    #: run cases whose estimated memory exceeds the machine's (:mod:`cavitybench.api.cost`)
    allow_large: bool = False
    #: seconds between the checkpoints of a marching run (:mod:`cavitybench.api.checkpoint`)
    checkpoint_every: float = DEFAULT_INTERVAL_S
    #: each steady run's discretisation error from a companion run
    #: (:mod:`cavitybench.analysis.estimate`)
    estimate: bool = True

    def __post_init__(self):
        """Every limit and path checked before any work starts."""
        for name, value in (("--hard-timeout", self.hard_timeout),
                            ("--time-budget", self.time_budget),
                            ("--memory-limit", self.memory_limit),
                            ("--checkpoint-every", self.checkpoint_every)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(name, value, "a finite number > 0 (seconds; MB for memory)")
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise InputError("--jobs", self.jobs, "an integer >= 1")
        writable_directory(self.store, "--store")

    def result_store(self) -> ResultStore:
        return ResultStore(self.store)

    def __call__(self, cases: list, desc: str, estimate: bool = True,
                 quiet: bool = False) -> dict:
        """Run every case not yet stored; {key: row} for all of them. ``estimate`` False: a
        study whose cases need no error estimates of their own (an onset search: its
        uncertainty comes from its ladder) asks for none, and the rows stay as they come.
        ``quiet``: the study prints its own line per run (``run_cases``)."""
        return run_cases(cases, self.result_store(), jobs=self.jobs, executor=self.executor,
                         scheduler=self.scheduler, hard_timeout=self.hard_timeout,
                         time_budget=self.time_budget, force=self.force, desc=desc,
                         memory_limit_mb=self.memory_limit, allow_large=self.allow_large,
                         checkpoint_every=self.checkpoint_every,
                         estimate=self.estimate if estimate else None, quiet=quiet)


class Study(ABC):
    """Base class of every study; subclasses are dataclasses with a ``kind``."""

    kind: ClassVar[str]
    _registry: ClassVar[dict[str, type["Study"]]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "kind" in cls.__dict__:
            Study._registry[cls.kind] = cls

    @classmethod
    def from_name(cls, kind: str) -> type["Study"]:
        """The study class registered under ``kind`` (loaded from its entry point if needed)."""
        if kind not in Study._registry:
            ep = entry_points(ENTRY_POINT_GROUP).get(kind)
            if ep is not None:
                ep.load()  # defining the class registers it
        try:
            return Study._registry[kind]
        except KeyError:
            raise InputError("study kind", kind, f"one of {sorted(Study._registry)}") from None

    # ---------------------------------------------------------------- the three roles
    def stem(self) -> str:
        """The report's file stem (default: the kind)."""
        return self.kind

    #: What in the titles of the study's report tables marks those that are its answer,
    #: printed on the terminal when it ends (:meth:`summary`).
    answer_tables: ClassVar[tuple[str, ...]] = ()

    def summary(self, record: StudyRecord, report, store) -> list[str]:
        """The study's answer for the terminal: its :attr:`answer_tables`, aligned."""
        lines = []
        for table in report.tables:
            if any(mark in table.title for mark in self.answer_tables):
                lines += text_table(table) + [""]
        return lines[:-1]

    def params(self) -> dict:
        """What the report needs besides the rows (JSON): by default every field."""
        return json.loads(json.dumps(dataclasses.asdict(self), default=float))

    @abstractmethod
    def cases(self) -> list:
        """The cases (:class:`cavitybench.harness.runner.Case`) the study runs."""

    def execute(self, runner: Runner) -> list:
        """Run the cases; returns every case the report shows."""
        cases = self.cases()
        runner(cases, self.kind)
        return cases

    @classmethod
    @abstractmethod
    def render(cls, record: StudyRecord, store: ResultStore):
        """The :class:`~cavitybench.report.model.Report` of a stored study, from the store alone."""

    # ---------------------------------------------------------------- running
    def run(self, runner: Runner, name: str | None = None) -> StudyRecord:
        """Execute the study and store its record, under ``name`` if given (else
        :meth:`stem`)."""
        stem = self.own_stem(runner, name)
        # what the study will run, checked against the machine before anything runs (a
        # study that runs in stages, such as compare's references first, checks each stage
        # again as it goes)
        check_affordable(self.cases(), getattr(runner, "allow_large", False))
        cases = self.execute(runner)
        record = StudyRecord(self.kind, stem, self.params(),
                             list(dict.fromkeys(c.key for c in cases)))
        record.save(runner.store)
        return record


    def own_stem(self, runner: Runner, name: str | None = None) -> str:
        """The stem this study is stored under: ``name``, else :meth:`stem`. A study's
        identity is its parameters, so a stored study of that stem with other parameters is
        never replaced silently: a default stem gets a digest of the parameters
        (``compare-1a2b3c``, said on stderr), and a ``name`` given is refused unless
        ``runner.force``."""
        stem = self.stem() if name is None else study_name(name)
        chosen = name is not None and not isinstance(name, AutoName)
        path = Path(runner.store) / "studies" / f"{stem}.json"
        try:
            held = read_record(path)
        except Exception:  # nothing there, or damage (set aside when the store is read)
            return stem
        if RENAMED_KINDS.get(held.kind, held.kind) == self.kind and held.params == self.params():
            return stem
        if chosen:
            if getattr(runner, "force", False):
                return stem
            raise InputError("--name", name, f"a name no other study in {runner.store} has "
                             f"(it holds a {held.kind} study with other parameters under it; "
                             "--force replaces it)")
        digest = hashlib.sha256(json.dumps(self.params(), sort_keys=True).encode()).hexdigest()
        own = f"{stem}-{digest[:6]}"
        print(f"note: {runner.store} holds a {held.kind} study with other parameters as "
              f"{stem}; this one is {own} (--name chooses another)", file=sys.stderr)
        return own


def parallel_note(recs) -> str | None:
    """The caveat of timings taken with several runs at once (rows' ``parallel_jobs``), or
    None when every run was timed alone."""
    jobs = sorted({r.get("parallel_jobs") or 1 for r in recs} - {1})
    if not jobs:
        return None
    return (f"Some runs were timed with {' or '.join(map(str, jobs))} runs at once (--jobs): "
            "those timings share the machine and are not comparable to serial ones "
            "(--jobs 1 times runs alone).")


def render(record: StudyRecord, store: ResultStore):
    """The report of a stored study of any kind, closed by the solver versions of its runs
    and opened by a notice when some were made by a solver version other than the installed
    one (:func:`provenance`)."""
    report = Study.from_name(record.kind).render(record, store)
    notice, line = provenance(store.indexed_rows(record.keys, PROVENANCE_FIELDS))
    if notice:
        report.intro.insert(0, notice)
    report.footer.append(line)
    return report


#: The fields of a row that :func:`provenance` reads.
PROVENANCE_FIELDS = ("solver", "solver_version", "timestamp", "cavitybench_version")


def provenance(rows: list[dict]) -> tuple[str | None, str]:
    """(stale notice or None, provenance line) of the rows a report shows.

    The line says when the runs were made, by which cavitybench and by which version of each
    solver, so that a committed report says what made it. The notice names the runs whose
    solver version is not the installed one: a solver's version is bumped whenever its stored
    results change, so those runs are not what the installed code gives, and running the
    study again with the same store runs them anew."""
    counts = Counter((r["solver"], str(r.get("solver_version"))) for r in rows)
    days = sorted({str(r.get("timestamp") or "")[:10] for r in rows} - {""})
    when = "" if not days else days[0] if len(days) == 1 else f"{days[0]} to {days[-1]}"
    made = sorted({str(r["cavitybench_version"]) for r in rows if r.get("cavitybench_version")})
    line = (f"Made from the {_runs(len(rows), 'stored run')} it shows"
            + (f", run {when}," if when else "")
            + f" by cavitybench {', '.join(made) or __version__}: "
            + (", ".join(f"{s} version {v} ({n})" for (s, v), n in sorted(counts.items()))
               or "no solver")
            + ".")
    stale = []
    for (solver, version), n in sorted(counts.items()):
        try:
            cls = registry.entry(solver).cls
        except InputError:
            cls = None
        if cls is None:  # not available here: nothing to compare with
            continue
        if version != str(cls.version):
            stale.append(f"{_runs(n)} of {solver} version {version}, installed {cls.version}")
    notice = None if not stale else (
        f"**Stale**: {'; '.join(stale)}. A solver's version changes with its results, so these "
        "are not what the installed solver gives; the study run again with the same store "
        "runs them anew.")
    return notice, line


def _runs(n: int, what: str = "run") -> str:
    return f"{n} {what}{'' if n == 1 else 's'}"


class AutoName(str):
    """A study name made from the options given on the command line
    (:func:`cavitybench.cli.study_options.name_from_options`): a default, so a stored study of
    that name with other parameters makes it a new name, never a refusal."""


def study_name(name: str) -> str:
    """``name`` as a study's name (the stem of its record and report files): the one name
    check (:func:`cavitybench.base.paths.file_name`), naming --name."""
    return file_name(name, "--name")


def run_study(study: Study, runner: Runner, name: str | None = None):
    """Run ``study`` (under ``name``, see :meth:`Study.run`) and build its report:
    (record, report)."""
    if name is not None:
        study_name(name)  # checked before any run
    record = study.run(runner, name)
    return record, render(record, runner.result_store())


