"""Issue 31: work shared between processes. A case is claimed before it is computed; a second
process that needs it waits for the result and reuses it; a dead holder's claim is taken over."""

import json
import os
import re
import subprocess
import sys
import threading
import time

from cavitybench.harness import claims
from cavitybench.harness.store import ResultStore

KEY = "0123456789abcdef0123"


def test_a_claim_is_exclusive_until_released(tmp_path):
    first = claims.try_claim(tmp_path, KEY)
    assert first is not None and claims.try_claim(tmp_path, KEY) is None
    holder = json.loads((tmp_path / f"{KEY}.json").read_text())
    assert holder["pid"] == os.getpid()
    first.release()
    again = claims.try_claim(tmp_path, KEY)
    assert again is not None
    again.release()


def test_a_held_claim_has_a_heartbeat(tmp_path, monkeypatch):
    monkeypatch.setattr(claims, "HEARTBEAT_S", 0.05)
    claim = claims.try_claim(tmp_path, KEY)
    path = tmp_path / f"{KEY}.json"
    os.utime(path, (time.time() - 100, time.time() - 100))
    time.sleep(0.3)
    assert time.time() - path.stat().st_mtime < 1.0
    claim.release()


def test_a_dead_holders_claim_is_taken_over(tmp_path):
    """By its silence (no heartbeat for STALE_S) or, on this host, by its missing process."""
    path = tmp_path / f"{KEY}.json"
    path.write_text(json.dumps({"host": "elsewhere", "pid": 1}))
    assert claims.try_claim(tmp_path, KEY) is None  # alive by its heartbeat
    old = time.time() - 2 * claims.STALE_S
    os.utime(path, (old, old))
    taken = claims.try_claim(tmp_path, KEY)
    assert taken is not None
    taken.release()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    import socket

    path.write_text(json.dumps({"host": socket.gethostname(), "pid": int(dead)}))
    taken = claims.try_claim(tmp_path, KEY)
    assert taken is not None
    taken.release()


def test_a_holder_that_ended_unreaped_is_dead(tmp_path):
    """A holder that was killed and not yet reaped by its parent (a zombie: a Dask worker
    whose parent has not waited for it) no longer holds its claim. Before, its claim was
    waited on for STALE_S."""
    import socket

    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not claims._zombie(proc.pid):
        time.sleep(0.05)
    try:
        path = tmp_path / f"{KEY}.json"
        path.write_text(json.dumps({"host": socket.gethostname(), "pid": proc.pid}))
        taken = claims.try_claim(tmp_path, KEY)
        assert taken is not None
        taken.release()
    finally:
        proc.wait()


def test_a_waiter_reuses_the_holders_row(tmp_path):
    rows = {}

    def finished(key):
        return rows.get(key)
    holder = claims.try_claim(tmp_path, KEY)
    got = {}

    def wait():
        with claims.claimed(tmp_path, KEY, finished) as (claim, row):
            got["claim"], got["row"] = claim, row
    waiter = threading.Thread(target=wait)
    waiter.start()
    time.sleep(0.5)
    assert waiter.is_alive()  # waiting for the holder
    rows[KEY] = {"key": KEY, "nu": 1.0}
    holder.release()
    waiter.join(10)
    assert got == {"claim": None, "row": {"key": KEY, "nu": 1.0}}


def test_two_sweeps_on_one_store_compute_every_case_once(tmp_path):
    """Before: two studies on one store each computed every shared case. Now the two print
    6 runs between them, the rest reused, and each row was written once."""
    store = tmp_path / "store"
    cmd = [sys.executable, "-c", "from cavitybench.cli import main; main()", "sweep",
           "--ra", "1e3,3e3,1e4,3e4,1e5,3e5", "--solvers", "fd", "--resolution", "61",
           "--store", str(store), "--no-estimate"]
    procs = [subprocess.Popen(cmd + ["--out", str(tmp_path / f"out{k}")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for k in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    assert all(p.returncode == 0 for p in procs), outs
    counts = [re.search(r"sweep: (\d+) run, (\d+) reused", err) for _, err in outs]
    ran = [int(c.group(1)) for c in counts]
    assert sum(ran) == 6 and all(int(c.group(2)) + r == 6 for c, r in zip(counts, ran)), outs
    st = ResultStore(store)
    assert len(st.keys()) == 6 and not list((store / "claims").glob("*.json"))
