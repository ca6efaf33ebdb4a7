"""What a study prints while its runs go on: a progress bar on a terminal, one line per
finished run off one, and the summary line at the end (:func:`summary_line`).

Never silent for long: off a terminal (a pipe, a CI log) and on a terminal that reports zero
width, where no bar can be drawn, every run in progress gets a heartbeat line each
:data:`HEARTBEAT_S` seconds, with its elapsed and expected time and what the run last said
of itself (its simulated time or step, from the run's progress file:
:func:`progress_writer`).
"""

from __future__ import annotations

import json
import shutil
import sys
import threading
import time

from cavitybench.api.cost import expected_seconds
from cavitybench.api.solver import Status
from cavitybench.base.atomic import write_text
from cavitybench.base.formatting import ra_tag


def summary_line(desc: str, rows: dict, reused: dict, retried: set) -> str:
    """'desc: N run, M reused, K failed' with the reused failures named and the way to rerun
    them."""
    failed = [r for r in rows.values() if r["status"] != Status.CONVERGED]
    line = (f"{desc}: {len(rows) - len(reused)} run, {len(reused)} reused, {len(failed)} "
            "failed")
    if retried:
        line += f" ({len(retried)} failures from a lifted harness limit retried)"
    stale = [r for r in failed if r["key"] in reused]
    if stale:
        names = ", ".join(f"{r['solver']} {r['resolution']} ({r['status']})" for r in stale[:5])
        line += (f"; reused failures: {names}{' ...' if len(stale) > 5 else ''} "
                 "(--force reruns them)")
    return line


#: Seconds between two heartbeat lines of a run in progress (off a terminal).
HEARTBEAT_S = 15.0

#: Seconds between two writes of a run's progress file.
PROGRESS_EVERY_S = 2.0


def progress_writer(path: str):
    """A :class:`~cavitybench.api.solver.Progress` callback that keeps the run's last
    report in the file ``path`` (at most every :data:`PROGRESS_EVERY_S`; replaced whole,
    so a reader never sees half of it), for the parent's heartbeat."""
    last = [0.0]

    def write(fraction, message):
        now = time.monotonic()
        if now - last[0] < PROGRESS_EVERY_S:
            return
        last[0] = now
        try:  # the one atomic writer: a fresh name beside it, never a planted one
            write_text(path, json.dumps({"fraction": fraction, "message": message}))
        except OSError:  # progress is a courtesy: never a failure of the run
            pass
    return write


def read_progress(path: str | None) -> dict:
    """The last report in a run's progress file ({} where there is none yet)."""
    if not path:
        return {}
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return {}


def draws_a_bar() -> bool:
    """Whether standard error is a terminal a bar can be drawn on (some report zero width)."""
    return sys.stderr.isatty() and shutil.get_terminal_size((80, 24)).columns > 0


class Feedback:
    """Progress on a terminal (a tqdm bar labelled with the run in progress, its estimate
    weighted by each run's expected cost, :func:`cavitybench.api.cost.expected_seconds`) or, off a
    terminal, one log line per finished run."""

    def __init__(self, desc: str, cases: list, reused: dict, progress_of=None,
                 quiet: bool = False):
        """``quiet``: no line per finished or reused run (a study that prints its own line per
        run, the onset search); the bar and the heartbeat of a long run stay."""
        from tqdm import tqdm  # tqdm: only on a terminal

        self.cost = {c.key: max(expected_seconds(c), 1e-3) for c in cases}
        self.desc, self.total, self.count, self.reused = desc, len(cases), 0, len(reused)
        self.quiet = quiet
        self.running: dict = {}
        self.since: dict = {}
        self.lock = threading.Lock()
        # where a run keeps its last report: key -> path (None: not known)
        self.progress_of = progress_of or (lambda key: None)
        # the bar counts expected seconds, so its rate and remaining time follow the cost
        self.bar = tqdm(total=sum(self.cost.values()), desc=desc, file=sys.stderr,
                        disable=not draws_a_bar(), unit="s", unit_scale=False,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                   "[{elapsed}<{remaining}]{postfix}")
        self._label()
        self._stop = threading.Event()
        if self.bar.disable:  # a log says what it did not run, too, and what it is running
            for row in reused.values() if not quiet else ():
                self._log("reused", row)
            threading.Thread(target=self._heartbeat, daemon=True, name="heartbeat").start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            with self.lock:
                running = [(k, c, self.since.get(k)) for k, c in self.running.items()]
            now = time.monotonic()
            for key, case, t0 in running:
                said = read_progress(self.progress_of(key))
                what = said.get("message") or ""
                if said.get("fraction") is not None:
                    what = f"{100 * said['fraction']:.0f} %" + (f", {what}" if what else "")
                elapsed = now - (t0 or now)
                left = max(self.cost.get(key, 0.0) - elapsed, 0.0)
                print(f"{self.desc} [running] {_label(case)}: {elapsed:.0f} s"
                      + (f", about {left:.0f} s left by its cost model" if left else
                         ", past its expected time")
                      + (f"; {what}" if what else ""), file=sys.stderr, flush=True)

    def _log(self, what: str, row: dict) -> None:
        print(f"{self.desc} [{what}] {row['solver']} {row.get('scene_name', '')} res "
              f"{row['resolution']}: {row['status']} in {(row.get('wall_s') or 0.0):.3g} s",
              file=sys.stderr, flush=True)

    def _label(self) -> None:
        now = ", ".join(_label(c) for c in self.running.values()) or "—"
        self.bar.set_postfix_str(f"{self.count}/{self.total} runs ({self.reused} reused); "
                                 f"running {now}")

    def started(self, case) -> None:
        with self.lock:
            self.running[case.key] = case
            self.since[case.key] = time.monotonic()
            self._label()

    def stopped(self, case) -> None:
        """The case's run ended (called where it ran, before its row is handed on)."""
        with self.lock:
            self.running.pop(case.key, None)

    def done(self, case, row: dict) -> None:
        with self.lock:
            self.running.pop(case.key, None)
            self.count += 1
            self.bar.update(self.cost.get(case.key, 0.0))
            self._label()
            if self.bar.disable and not self.quiet:  # not a terminal: a line a log keeps
                self._log(f"{self.count}/{self.total}", row)

    def close(self) -> None:
        self._stop.set()
        self.bar.close()


def _label(case) -> str:
    """A running case as the progress bar names it: solver, scene, resolution."""
    where = case.scene.name or f"Ra={ra_tag(case.scene.ra)}"
    return f"{case.solver_name} {where} n={case.resolution}"
