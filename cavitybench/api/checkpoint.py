"""Resumable runs: a long march saves its state now and then, and its rerun resumes there.

A run that takes hours (Lagrangian ISPH at 113^2 and beyond) should not start again from
t = 0 because its process was killed: by the hard time limit, the machine's memory, a reboot,
or a user's Ctrl-C. When a run goes into a result store (:func:`cavitybench.harness.runner.run_case`),
its :class:`~cavitybench.api.solver.Progress` carries a :class:`Checkpoint`; a solver that marches
saves its whole state to it whenever :meth:`Checkpoint.due` (every ``interval_s`` seconds of
wall time) and, on a cooperative timeout, at the step it stops. A rerun of the same case (the
same run key) loads that state and goes on from the saved step. The state is everything the
march depends on, the generators' states included, so a resumed run gives the row an
uninterrupted run gives, value for value (``tests/test_checkpoint.py`` kills a run and compares):
the interval is a performance knob, never an answer.

Layout, in the store::

    checkpoints/<key>.npz   the arrays of the state, and the rest as JSON (entry __state__)

A run's child process (:mod:`cavitybench.harness.execution`) ends on SIGTERM, which the harness
sends at the hard time limit and when the study is interrupted (Ctrl-C), giving it a grace
period before SIGKILL; ``cavitybench run`` ends on SIGINT. When a checkpointing march is
polling its checkpoint, the signal asks it to save at the end of the step it is in and then
stop (:func:`terminate_gracefully`), so the rerun resumes from that step instead of from the
last periodic save. Any other code running at that moment, and a second signal, stops at
once.

A checkpoint is written through the one atomic writer (:mod:`cavitybench.base.atomic`): it is whole
or absent. One that cannot be read, or that was written for another run or format, is set
aside in ``quarantine/`` (one warning line) and the run starts from t = 0. A run that ends
(converged, diverged, not steady, ...) removes its checkpoint once its row is stored; a
timeout keeps it, so the retry that a lifted limit brings resumes.

Solvers opt in: ``lagrangian-isph`` does, and ``grid-isph`` when it marches
(``steady_method=march``). JSON keeps floats exactly (``repr`` round-trips)
and the arrays are stored as they are, so a state survives the file bit for bit.
"""

from __future__ import annotations

import io
import json
import os
import random
import signal
import sys
import time
from pathlib import Path

import numpy as np

from cavitybench.base.atomic import write_bytes

#: Seconds of wall time between checkpoints (``--checkpoint-every``).
DEFAULT_INTERVAL_S = 600.0

#: Version of the checkpoint file; a file of another version is set aside.
FORMAT = 1

_STATE = "__state__"


#: Seconds since a march last polled its checkpoint within which SIGTERM asks it to save
#: and stop rather than exit at once (a step of the finest runs takes well under this).
POLLING_WINDOW_S = 2.0

#: The checkpoint a march polled last (in this process), for the SIGTERM handler.
_polled: Checkpoint | None = None


class Checkpoint:
    """The resumable state of one run.

    Parameters
    ----------
    path : path-like, optional
        The checkpoint file (None: checkpoints off; :meth:`due` is never true and
        :meth:`load` finds nothing).
    interval_s : float, optional
        Seconds of wall time between saves (None: only the save at a cooperative timeout).
    identity : dict, optional
        What the state belongs to (the run key, the solver and its version): a file written
        for anything else is not loaded.
    """

    def __init__(self, path: str | os.PathLike | None = None,
                 interval_s: float | None = DEFAULT_INTERVAL_S, identity: dict | None = None):
        self.path = None if path is None else Path(path)
        self.interval_s = interval_s
        self.identity = dict(identity or {})
        self.saves = 0
        self._last = time.perf_counter()
        self._polled_at = None
        #: the signal that asked to save at the next poll and then stop
        #: (:func:`terminate_gracefully`), or None
        self.stop_requested = None

    @property
    def enabled(self) -> bool:
        return self.path is not None

    def due(self) -> bool:
        """True when a save is due: ``interval_s`` seconds since the start or the last save,
        or a SIGTERM asked for one (the save then ends the process). A march calls it once a
        step, at a point where its state is whole."""
        global _polled
        if not self.enabled:
            return False
        now = time.perf_counter()
        _polled, self._polled_at = self, now
        return self.stop_requested is not None or (self.interval_s is not None
                                                   and now - self._last >= self.interval_s)

    def end_of_march(self) -> None:
        """The march is over (its post-processing follows): a signal from now on stops the
        process at once, as it would any other code."""
        global _polled
        if _polled is self:
            _polled = None

    def save(self, arrays: dict[str, np.ndarray], state: dict) -> None:
        """Write the state: ``arrays`` (names to arrays) and ``state`` (JSON values)."""
        if not self.enabled:
            return
        meta = {"format": FORMAT, "identity": self.identity, "state": state}
        text = json.dumps(meta, allow_nan=True)
        entries = {k: np.asarray(v) for k, v in arrays.items()}
        entries[_STATE] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
        buf = io.BytesIO()
        np.savez(buf, **entries)  # uncompressed: a save is a pause of the march
        write_bytes(self.path, buf.getvalue())
        self.saves += 1
        self._last = time.perf_counter()
        if self.stop_requested is not None:  # saved at the step a signal interrupted
            _stop(self.stop_requested)

    def load(self) -> tuple[dict[str, np.ndarray], dict] | None:
        """The saved (arrays, state), or None when there is none (or it is unusable, which
        is then set aside)."""
        if not self.enabled or not self.path.exists():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
            meta = json.loads(arrays.pop(_STATE).tobytes().decode("utf-8"))
            if meta.get("format") != FORMAT:
                raise ValueError(f"format {meta.get('format')}, expected {FORMAT}")
            if meta.get("identity") != self.identity:
                raise ValueError("written for another run")
            return arrays, meta["state"]
        except Exception as exc:  # truncated, garbage, another format or run
            self._set_aside(f"{type(exc).__name__}: {exc}")
            return None

    def discard(self) -> None:
        """Remove the checkpoint (the run has ended and its row is stored)."""
        if self.enabled:
            try:
                self.path.unlink()
            except FileNotFoundError:
                pass

    def _set_aside(self, why: str) -> None:
        folder = self.path.parent.parent / "quarantine"
        folder.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        try:
            os.replace(self.path, folder / f"checkpoint-{self.path.name}.{stamp}")
        except FileNotFoundError:
            pass
        print(f"warning: checkpoint {self.path} set aside in quarantine/ ({why[:200]}); the "
              "run starts from the beginning", file=sys.stderr)


def terminate_gracefully(signum: int, frame=None) -> None:
    """A handler of SIGTERM (a run's child process) and SIGINT (``cavitybench run``): a march
    polling its checkpoint saves at the end of its step and then stops (``stop_requested``);
    anything else stops at once. Stopping is what the signal means by default: SIGINT raises
    KeyboardInterrupt, any other exits with 128 + the signal's number (143 for SIGTERM).
    Install with ``signal.signal(signal.SIGTERM, terminate_gracefully)``."""
    ck = _polled
    if (ck is not None and ck.stop_requested is None and ck._polled_at is not None
            and time.perf_counter() - ck._polled_at < POLLING_WINDOW_S):
        ck.stop_requested = signum
        return
    _stop(signum)


def _stop(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    sys.exit(128 + int(signum))


def subset(arrays: dict, prefix: str) -> dict:
    """The entries of a checkpoint's ``arrays`` under ``prefix`` (``"model."``, say), the
    prefix taken off: how a solver keeps the arrays of its parts apart in one file."""
    return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}


def rng_state() -> dict:
    """The states of the generators libraries draw from without a seed (NumPy's legacy
    global generator, which pyamg draws from; Python's ``random``), as JSON values."""
    kind, keys, pos, has_gauss, cached = np.random.get_state()
    version, internal, gauss = random.getstate()
    return {"numpy": [kind, keys.tolist(), int(pos), int(has_gauss), float(cached)],
            "python": [version, list(internal), gauss]}


def set_rng_state(state: dict) -> None:
    """Restore what :func:`rng_state` returned."""
    kind, keys, pos, has_gauss, cached = state["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))
    version, internal, gauss = state["python"]
    random.setstate((version, tuple(internal), gauss))
