"""Claims: one process computes a case, every other one that needs it waits and reuses it.

Two studies on one store, the threads of ``--jobs``, Dask workers on a shared filesystem: each
claims a case before it computes it, in ``claims/<key>.json`` inside the store.

- **Atomic.** A claim is made by creating its file with ``O_CREAT | O_EXCL``, which exactly
  one of several processes wins, on a local disk and on NFS alike.
- **A heartbeat.** The holder touches its claim every :data:`HEARTBEAT_S` seconds while the
  case runs, from a thread of its own. A claim whose last touch is older than
  :data:`STALE_S` belongs to a holder that died, and so does one whose holder, on this
  host, is no longer running. Either is taken over: renamed aside (only one taker
  succeeds), then claimed anew.
- **Waiting.** A process that finds a live claim waits for it to go, then takes the stored row
  if the holder finished the case, and computes the case itself (claiming it) if not.

A claim is released when its holder has written the row, or given up. Nothing else depends on
a claim: a store whose ``claims/`` is lost is still whole.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import time
from contextlib import contextmanager
from pathlib import Path

from cavitybench.base.paths import checked_key

#: Seconds between two touches of a held claim.
HEARTBEAT_S = 5.0

#: Seconds without a touch after which a claim's holder is taken for dead.
STALE_S = 30.0

#: Seconds between two looks at a claim held by another process.
POLL_S = 0.2


class Claim:
    """A claim on one case, held by this process (:func:`claimed`)."""

    def __init__(self, path: Path):
        self.path = path
        self._stop = threading.Event()
        self._beat = threading.Thread(target=self._heartbeat, daemon=True,
                                      name=f"claim-{path.stem}")
        self._beat.start()

    def _heartbeat(self) -> None:
        while not self._stop.wait(HEARTBEAT_S):
            try:
                os.utime(self.path)
            except OSError:  # taken over (we were thought dead) or the store went away
                return

    def release(self) -> None:
        self._stop.set()
        try:
            os.unlink(self.path)
        except OSError:
            pass


def _holder() -> dict:
    return {"host": socket.gethostname(), "pid": os.getpid(), "thread": threading.get_ident(),
            "since": time.time()}


def try_claim(folder: Path, key: str) -> Claim | None:
    """The claim on ``key``, or None where another holder has a live one."""
    path = Path(folder) / f"{checked_key(key)}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(2):  # a second try after taking over a dead holder's claim
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            if not _dead(path):
                return None
            _take_over(path)
            continue
        with os.fdopen(fd, "w") as fh:
            json.dump(_holder(), fh)
        return Claim(path)
    return None


def _dead(path: Path) -> bool:
    """Whether the claim at ``path`` belongs to a holder that died: no touch for
    :data:`STALE_S`, or a holder on this host that is no longer running. A claim that
    vanished meanwhile counts as dead (there is nothing to wait for)."""
    try:
        age = time.time() - path.stat().st_mtime
    except FileNotFoundError:
        return True
    if age > STALE_S:
        return True
    holder = _read_holder(path)  # {} while its holder is still writing it
    if holder.get("host") == socket.gethostname() and isinstance(holder.get("pid"), int):
        return process_ended(holder["pid"])
    return False


def process_ended(pid: int) -> bool:
    """Whether the process ``pid`` of this machine has ended: gone, or ended and not yet
    reaped by its parent. Another user's live process has not."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return _zombie(pid)


def _zombie(pid: int) -> bool:
    """Whether ``pid`` has ended and waits for its parent to reap it (Linux /proc)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except (OSError, IndexError):
        return False


def _take_over(path: Path) -> None:
    """Set a dead holder's claim aside; of several takers only one rename succeeds, and
    the others then race for the new claim with ``O_EXCL``."""
    try:
        os.rename(path, path.with_name(f".dead-{path.name}.{os.getpid()}"))
    except FileNotFoundError:
        return
    for old in path.parent.glob(f".dead-{path.name}.*"):
        try:
            old.unlink()
        except OSError:
            pass


@contextmanager
def claimed(folder: Path, key: str, finished, on_wait=None):
    """Hold the claim on ``key`` for the ``with`` block, or wait for its holder.

    Yields ``(claim, row)``: ``row`` the finished row another holder made while this process
    waited (``finished(key)`` gives it; the block then has nothing to compute, and holds no
    claim), else None with the claim held until the block ends. ``on_wait`` is called once,
    with the holder, when this process starts to wait."""
    waited = False
    while True:
        claim = try_claim(folder, key)
        if claim is not None:
            try:
                # a holder may have finished between our first look and our claim
                row = finished(key) if waited else None
                yield claim, row
            finally:
                claim.release()
            return
        if not waited and on_wait is not None:
            on_wait(_read_holder(Path(folder) / f"{key}.json"))
        waited = True
        while (Path(folder) / f"{key}.json").exists() and \
                not _dead(Path(folder) / f"{key}.json"):
            time.sleep(POLL_S)
        row = finished(key)
        if row is not None:
            yield None, row
            return


def _read_holder(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
