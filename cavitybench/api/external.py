"""Running an external program for a solver: its own process group, a deadline, a log, and
what it cost.

Adapters for external codes (:mod:`cavitybench_solvers.openfoam`,
:mod:`cavitybench_solvers.dolfinx`, :mod:`cavitybench_solvers.command`) start their programs
through :func:`run_program`. The program runs in a process group of its own (inside the run's
session, see :func:`kill_session`), so a deadline ends it with everything it started, not only
its first process; its standard output and error go to a log file that is kept with the run;
its CPU time comes from the kernel's accounting of the reaped process (``wait4``), its peak
memory from its own high-water mark (``VmHWM`` in ``/proc``, read while it runs) and the
summed resident sets of its process group (sampled), and both are added to the run's own
(:func:`accounted`), so a run's peak memory and CPU time count its programs.

(The kernel's ``ru_maxrss`` of a child is not its peak: at ``exec`` it inherits the resident
set of the process that forked it, so a small program started from a 60 MB Python process
reports 60 MB; measured with ``ldconfig`` under scikit-fem.)
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

#: Seconds between SIGTERM and SIGKILL when a program overruns.
GRACE_S = 3.0
#: Seconds between two looks at a running program (its exit, its deadline, its memory).
POLL_S = 0.02
#: Seconds between two samples of the resident memory of the program's whole group.
GROUP_SAMPLE_S = 0.5

_accounts = {"cpu_s": 0.0, "peak_rss_mb": 0.0, "programs": 0}


@dataclass
class ProgramRun:
    """How one external program ended.

    ``outcome`` is "exited" (``returncode`` holds its code, negative for a signal) or
    "timeout" (the deadline passed and the group was ended). ``cpu_s`` is user + system time
    of the program and the children it waited for; ``peak_rss_mb`` the larger of the
    program's own high-water mark (up to the last look, :data:`POLL_S` before its end) and
    the largest sampled total of its group.
    """

    outcome: str
    returncode: int | None
    wall_s: float
    cpu_s: float
    peak_rss_mb: float
    log_path: Path

    def log_tail(self, lines: int = 20) -> str:
        """The last lines of the program's log (for a failure's reason)."""
        try:
            text = self.log_path.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.strip().splitlines()[-lines:])


def reset_accounts() -> None:
    """Start counting the programs of a new run (:func:`cavitybench.harness.runner.solve_case`)."""
    _accounts.update(cpu_s=0.0, peak_rss_mb=0.0, programs=0)


def accounted() -> dict:
    """CPU seconds (summed) and peak resident memory (the largest, MB) of the programs run
    through :func:`run_program` since :func:`reset_accounts`, and how many there were."""
    return dict(_accounts)


def run_program(argv: list[str], *, log_path: str | os.PathLike, cwd=None, env=None,
                deadline: float | None = None, stdin_path=None) -> ProgramRun:
    """Run ``argv`` to its end or to ``deadline`` (a ``time.perf_counter()`` value).

    The program gets its own process group; on the deadline the whole group receives SIGTERM,
    then SIGKILL after :data:`GRACE_S`. Output (stdout and stderr, interleaved) is appended to
    ``log_path``. Raises FileNotFoundError / PermissionError when the program cannot start.
    """
    log_path = Path(log_path)
    t0 = time.perf_counter()
    with open(log_path, "ab") as log, \
            (open(stdin_path, "rb") if stdin_path else open(os.devnull, "rb")) as stdin:
        proc = subprocess.Popen(argv, cwd=cwd, env=env, stdin=stdin, stdout=log,
                                stderr=subprocess.STDOUT, process_group=0)
    outcome, status, usage = "exited", None, None
    peak, next_sample = 0.0, 0.0
    try:
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            peak = max(peak, _status_mb(proc.pid, "VmHWM"))
            if time.perf_counter() >= next_sample:
                peak = max(peak, group_rss_mb(proc.pid))
                next_sample = time.perf_counter() + GROUP_SAMPLE_S
            if deadline is not None and time.perf_counter() > deadline:
                outcome = "timeout"
                status, usage = _end_group(proc.pid)
                break
            time.sleep(POLL_S)
    except BaseException:  # interrupted (SIGTERM of the run): take the group down with us
        _end_group(proc.pid)
        raise
    proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here, not by Popen
    _signal_group(proc.pid, signal.SIGKILL)  # whatever it left running in its group
    cpu = usage.ru_utime + usage.ru_stime
    _accounts["cpu_s"] += cpu
    _accounts["peak_rss_mb"] = max(_accounts["peak_rss_mb"], peak)
    _accounts["programs"] += 1
    return ProgramRun(outcome, proc.returncode, time.perf_counter() - t0, cpu, peak, log_path)


def _status_mb(pid: int, field: str) -> float:
    """A memory line of ``/proc/PID/status`` in MB (0 when it cannot be read)."""
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    return 0.0


def group_rss_mb(pgid: int) -> float:
    """The summed resident memory of process group ``pgid`` now (MB)."""
    total = 0.0
    for pid in _members(lambda fields: int(fields[2]) == pgid):
        total += _status_mb(pid, "VmRSS")
    return total


def _signal_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _end_group(pid: int):
    """SIGTERM the group, SIGKILL it after the grace period; reap the leader."""
    _signal_group(pid, signal.SIGTERM)
    end = time.perf_counter() + GRACE_S
    while time.perf_counter() < end:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            _signal_group(pid, signal.SIGKILL)
            return status, usage
        time.sleep(POLL_S)
    _signal_group(pid, signal.SIGKILL)
    _, status, usage = os.wait4(pid, 0)
    return status, usage


def children_of(pid: int) -> list[int]:
    """The children of process ``pid``, of every thread of it (Linux ``/proc``)."""
    return _members(lambda fields: int(fields[1]) == pid)


def session_members(sid: int) -> list[int]:
    """Processes of session ``sid`` (Linux ``/proc``; empty where it is not readable)."""
    return _members(lambda fields: int(fields[3]) == sid)


def _members(keep) -> list[int]:
    """Processes whose ``/proc/PID/stat`` fields after the command (state, ppid, pgrp,
    session, ...) pass ``keep``."""
    members = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return members
    for name in entries:
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as fh:
                stat = fh.read()
        except OSError:
            continue
        # fields after the command (which may hold spaces) in parentheses: state ppid pgrp sid
        fields = stat.rsplit(")", 1)[-1].split()
        if len(fields) > 3 and keep(fields):
            members.append(int(name))
    return members


def kill_session(sid: int) -> None:
    """SIGKILL every process of session ``sid``: a run's child is a session leader
    (:func:`cavitybench.harness.execution.run_in_child`), and the programs it started, in process
    groups of their own, stay in its session, so this ends the run with everything it
    started when it overruns or dies."""
    for pid in session_members(sid):
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    try:  # where /proc is not readable, at least the leader's group
        os.killpg(sid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


# ------------------------------------------------------------------ descendants that end
#: prctl(2) options (linux/prctl.h).
PR_SET_PDEATHSIG, PR_SET_CHILD_SUBREAPER = 1, 36


def _prctl(option: int, value: int) -> bool:
    """prctl(2) through the C library; False where there is none (not Linux)."""
    try:
        import ctypes  # only where a process asks for its lifetime rules

        return ctypes.CDLL(None, use_errno=True).prctl(option, value, 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def adopt_orphans() -> bool:
    """Make this process a child subreaper (Linux 3.4): a descendant whose parent ends, a
    daemon that forks twice and calls setsid included, becomes this process's child instead
    of init's, so :func:`end_descendants` still finds it. False where unsupported."""
    return _prctl(PR_SET_CHILD_SUBREAPER, 1)


def die_with_parent(parent: int, sig: int = signal.SIGTERM) -> bool:
    """Have the kernel send ``sig`` to this process when the thread that started it ends
    (PR_SET_PDEATHSIG), and send it now if ``parent`` has already gone. False where
    unsupported."""
    ok = _prctl(PR_SET_PDEATHSIG, int(sig))
    if os.getppid() != parent:
        os.kill(os.getpid(), sig)
    return ok


def descendants(pid: int | None = None) -> list[int]:
    """Every descendant of ``pid`` (this process by default), children first, from
    ``/proc/PID/task/TID/children`` of each of its threads (empty where not readable)."""
    out, todo = [], [os.getpid() if pid is None else pid]
    while todo:
        p = todo.pop()
        try:
            tasks = os.listdir(f"/proc/{p}/task")
        except OSError:
            continue
        for tid in tasks:
            try:
                with open(f"/proc/{p}/task/{tid}/children") as fh:
                    kids = [int(k) for k in fh.read().split()]
            except (OSError, ValueError):
                continue
            out += kids
            todo += kids
    return out


def end_descendants(keep=(), foreign_only: bool = False) -> int:
    """SIGKILL every descendant of this process but ``keep`` (pids there before, which are
    not ours to end) and reap those that are its children; returns how many were ended.
    ``foreign_only``: only those in a session other than this process's, the daemons a run
    left (a run child leads a session of its own, and a daemon calls setsid); a helper this
    process started itself (multiprocessing's resource tracker, say) shares its session
    and is left alone."""
    mine = os.getsid(0)
    victims = [p for p in descendants() if p not in set(keep)
               and not (foreign_only and _session(p) in (mine, None))]
    for pid in victims:
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
    for pid in victims:
        try:
            os.waitpid(pid, 0)
        except (ChildProcessError, OSError):  # not our child: its own parent reaps it
            pass
    return len(victims)


def _session(pid: int) -> int | None:
    try:
        return os.getsid(pid)
    except OSError:
        return None
