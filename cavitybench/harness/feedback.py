"""What a study prints while its runs go on: a progress bar on a terminal, one line per
finished run off one, and the summary line at the end (:func:`summary_line`)."""

from __future__ import annotations

import sys
import threading

from cavitybench.api.cost import expected_seconds
from cavitybench.api.solver import Status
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


class Feedback:
    """Progress on a terminal (a tqdm bar labelled with the run in progress, its estimate
    weighted by each run's expected cost, :func:`cavitybench.api.cost.expected_seconds`) or, off a
    terminal, one log line per finished run."""

    def __init__(self, desc: str, cases: list, reused: dict):
        from tqdm import tqdm  # tqdm: only on a terminal

        self.cost = {c.key: max(expected_seconds(c), 1e-3) for c in cases}
        self.desc, self.total, self.count, self.reused = desc, len(cases), 0, len(reused)
        self.running: dict = {}
        self.lock = threading.Lock()
        # the bar counts expected seconds, so its rate and remaining time follow the cost
        self.bar = tqdm(total=sum(self.cost.values()), desc=desc, file=sys.stderr,
                        disable=None, unit="s", unit_scale=False,
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| "
                                   "[{elapsed}<{remaining}]{postfix}")
        self._label()
        if self.bar.disable:  # a log says what it did not run, too
            for row in reused.values():
                self._log("reused", row)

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
            if self.bar.disable:  # not a terminal: a line a log keeps
                self._log(f"{self.count}/{self.total}", row)

    def close(self) -> None:
        self.bar.close()


def _label(case) -> str:
    """A running case as the progress bar names it: solver, scene, resolution."""
    where = case.scene.name or f"Ra={ra_tag(case.scene.ra)}"
    return f"{case.solver_name} {where} n={case.resolution}"
