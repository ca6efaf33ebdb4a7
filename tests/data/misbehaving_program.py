"""An external program that misbehaves on purpose (tests/test_command.py):
``misbehaving_program.py MODE INPUT OUTPUT``."""

import subprocess
import sys
import time

import numpy as np

mode, inp, out = sys.argv[1:4]
if mode == "crash":
    print("about to fail", flush=True)
    raise SystemExit("segfault-like failure: giving up")
if mode == "hang":
    print("working forever", flush=True)
    time.sleep(3600)
if mode == "spawn-and-hang":  # a grandchild in the program's group, then a hang
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3600)"])
    with open(out + ".pid", "w") as fh:
        fh.write(str(child.pid))
    time.sleep(3600)
if mode == "daemon":  # a daemon in a session of its own, left behind; then no result
    import os

    daemon = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3600)"],
                              start_new_session=True)
    with open(os.environ["MISBEHAVING_PIDFILE"], "w") as fh:
        fh.write(str(daemon.pid))
    raise SystemExit(0)
if mode == "nothing":
    raise SystemExit(0)
if mode == "garbage":
    with open(out, "wb") as fh:
        fh.write(b"\x00not an npz archive at all")
if mode == "bad-status":
    np.savez(out, status="fine")
if mode == "bad-shape":
    x = np.linspace(0, 1, 5)
    np.savez(out, status="converged", x=x, y=x, u=np.zeros((5, 4)), v=np.zeros((5, 5)),
             T=np.zeros((5, 5)))
if mode == "nan":
    x = np.linspace(0, 1, 5)
    np.savez(out, status="converged", x=x, y=x, u=np.full((5, 5), np.nan),
             v=np.zeros((5, 5)), T=np.zeros((5, 5)))
if mode == "diverged":
    np.savez(out, status="diverged", reason="residual grew past 1e10 at step 17", steps=17)
