"""Warm run children: a fork server per solver, which has imported NumPy, SciPy and the
solver's module, forks one child per run.

A cold run child (``python -m cavitybench.harness.execution``) spends about half a second
of CPU starting an interpreter and importing NumPy, SciPy and its solver before a tiny
solve of a few milliseconds (issue 34). Here a server process pays that once for each solver
a study runs: ``python -P -m cavitybench.harness.warm SOCKET SOLVER``. For each run the study
connects to its Unix socket and sends one request (the run's arguments, environment, working
folder and stderr file); the server forks, and answers with the child's pid, then with its
exit code once it has reaped it. Most solvers import their libraries on first use (scikit-fem,
numba): each child names the modules it imported, and the server imports them before its
next fork.

The isolation is the cold child's, step for step (:func:`cavitybench.harness.execution.
child_process` is the body of both): each child leads a session of its own, has its own
memory limit and parent-death signal, writes its own row, and the study ends it at its
hard time limit. What differs is only what the child finds imported, so rows are bitwise
equal to a cold child's but for their timings (``tests/test_warm.py`` checks it). The
timings keep their meaning: one server per solver holds what a cold child of that solver
would load and nothing more, so a child's resident memory is a cold child's, and its
``process_cpu_s`` adds what its server spent on start-up and imports
(:data:`cavitybench.harness.runner.INHERITED_CPU_S`).

A server serves the environment it was started with: modules read variables such as
``OMP_NUM_THREADS`` at import, so a study whose environment has changed since starts a new
one. A server ends when its study process ends (it reads end of file on its stdin); its
children then get their parent-death signal, SIGTERM, as cold children do when their study
dies. The server removes its folder as it ends; a server killed with its study (a signal to
the study's process group) cannot, and the next server started on the machine removes it.
``CAVITYBENCH_WARM=0`` runs cold children instead; so does a study whose server cannot start,
with one warning.

A server forks from one thread and takes requests one at a time: a fork copies only the
calling thread, so a second thread could leave a lock held in the child.
"""

from __future__ import annotations

import atexit
import gc
import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from cavitybench.harness.claims import process_ended

#: Set to 0 to start every run child cold, as ``python -m cavitybench.harness.execution``.
WARM_ENV = "CAVITYBENCH_WARM"

#: Seconds a study waits for its server to be ready before it runs cold children.
START_TIMEOUT_S = 60.0

#: Modules every run child imports, loaded by each server before its first fork.
PRELOAD = ("numpy", "scipy.sparse.linalg", "scipy.interpolate", "cavitybench.harness.execution")

#: The files in which ended children named the modules they imported (:func:`_learn`).
_to_learn: list[str] = []

#: The CPU seconds this server has spent starting and importing (its children add them to
#: their ``process_cpu_s``).
_import_cpu_s = 0.0


def enabled() -> bool:
    return os.environ.get(WARM_ENV, "1") not in ("0", "")


# ------------------------------------------------------------------ the study's side
class WarmChild:
    """A run child forked by the server, seen from the study: the parts of
    :class:`subprocess.Popen` that :mod:`cavitybench.harness.execution` uses."""

    def __init__(self, conn: socket.socket, pid: int, stderr_path: str):
        self.pid, self._stderr_path = pid, stderr_path
        self.returncode: int | None = None
        self._ended = threading.Event()
        # one reader: the study waits on the child from its run thread and, when stopped,
        # from its main thread as well
        threading.Thread(target=self._read_exit, args=(conn,), daemon=True).start()

    def _read_exit(self, conn: socket.socket) -> None:
        data = b""
        try:
            conn.settimeout(None)
            while not data.endswith(b"\n"):
                chunk = conn.recv(256)
                if not chunk:
                    break
                data += chunk
        except OSError:
            pass
        finally:
            conn.close()
        try:
            self.returncode = int(data.split()[1])
        except (IndexError, ValueError):  # the server ended: its children end with it
            self.returncode = -signal.SIGTERM
        self._ended.set()

    def poll(self) -> int | None:
        return self.returncode if self._ended.is_set() else None

    def wait(self, timeout: float | None = None) -> int:
        """The exit code (negative: the signal), as the server reports it."""
        if not self._ended.wait(timeout):
            raise subprocess.TimeoutExpired("warm run child", timeout)
        return self.returncode

    def communicate(self, timeout: float | None = None) -> tuple[None, str]:
        """(None, stderr) once the child has ended."""
        self.wait(timeout)
        try:
            err = Path(self._stderr_path).read_text(errors="replace")
            os.unlink(self._stderr_path)
        except FileNotFoundError:
            err = ""
        return None, err

    def terminate(self) -> None:
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        self._signal(signal.SIGKILL)

    def _signal(self, sig: int) -> None:
        if not self._ended.is_set():
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass


class Server:
    """The study's handle on its fork server."""

    def __init__(self, solver: str):
        self.env, self.solver = _served_env(), solver
        _remove_stale()
        self._dir = tempfile.mkdtemp(prefix=FOLDER_PREFIX)
        self.socket_path = os.path.join(self._dir, "socket")
        # the same session as the study: never taken for a daemon a run left
        # (:func:`cavitybench.harness.execution._end_orphans`)
        self.proc = subprocess.Popen([sys.executable, "-P", "-m", "cavitybench.harness.warm",
                                      self.socket_path, solver], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     env=self.env, cwd=self._dir)
        Path(self._dir, PID_FILE).write_text(str(self.proc.pid))
        ready, _, _ = select.select([self.proc.stdout], [], [], START_TIMEOUT_S)
        if not ready or self.proc.stdout.readline().strip() != b"ready":
            self.close()
            raise OSError("the warm run server did not start")

    def alive(self) -> bool:
        return self.proc.poll() is None

    def start(self, argv: list[str], env: dict) -> WarmChild:
        """Fork a run child for ``argv`` (the cold child's arguments)."""
        fd, stderr_path = tempfile.mkstemp(prefix="run-", suffix=".stderr", dir=self._dir)
        os.close(fd)
        request = {"argv": argv, "env": env, "cwd": os.getcwd(), "stderr": stderr_path}
        conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            conn.settimeout(START_TIMEOUT_S)
            conn.connect(self.socket_path)
            conn.sendall(json.dumps(request).encode() + b"\n")
            reply = b""
            while not reply.endswith(b"\n"):
                chunk = conn.recv(64)
                if not chunk:
                    raise OSError("the warm run server ended")
                reply += chunk
        except OSError:
            conn.close()
            raise
        return WarmChild(conn, int(reply), stderr_path)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()  # its end of file: it ends
            try:
                self.proc.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        _remove(self._dir)  # the server removes it as it ends; not when it was killed


#: The prefix of a server's folder (in the temporary directory), and the file in it that
#: names the server's process.
FOLDER_PREFIX = "cavitybench-warm-"
PID_FILE = "server.pid"


def _remove_stale() -> None:
    """Remove the folders of servers that ended without removing theirs (killed): the
    process they name has ended, or, for those that name none, no server answers."""
    try:
        folders = [p for p in Path(tempfile.gettempdir()).glob(FOLDER_PREFIX + "*")
                   if p.is_dir() and p.stat().st_uid == os.getuid()]
    except OSError:
        return
    for folder in folders:
        try:
            pid = int((folder / PID_FILE).read_text())
        except (OSError, ValueError):  # a server of an older cavitybench, or one starting
            if _unanswered(folder):
                _remove(str(folder))
            continue
        if process_ended(pid):
            _remove(str(folder))


def _unanswered(folder: Path) -> bool:
    """Whether no server answers on the socket of ``folder``, which is older than a start
    may take."""
    try:
        if time.time() - folder.stat().st_mtime < 2 * START_TIMEOUT_S:
            return False
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as probe:
            probe.settimeout(1.0)
            probe.connect(str(folder / "socket"))
    except (ConnectionRefusedError, FileNotFoundError):
        return True
    except OSError:
        return False
    return False


def _remove(folder: str) -> None:
    """Remove a server's folder and the files in it, if they are still there."""
    try:
        for path in Path(folder).iterdir():
            path.unlink(missing_ok=True)
        os.rmdir(folder)
    except OSError:  # gone, or removed by another process meanwhile
        pass


def _served_env() -> dict:
    """The environment a server serves: this process's, but for the switch itself."""
    return {k: v for k, v in os.environ.items() if k != WARM_ENV}


_servers: dict[str, Server] = {}
_servers_lock = threading.Lock()
_warned = False


def server(solver: str) -> Server | None:
    """This process's server for ``solver``, started on first use and again when the
    environment has changed or the server has ended; None when warm children are off or
    cannot start."""
    global _warned
    if not enabled():
        return None
    with _servers_lock:
        old = _servers.get(solver)
        if old is not None and (old.env != _served_env() or not old.alive()):
            old.close()
            del _servers[solver]
        if solver not in _servers:
            try:
                _servers[solver] = Server(solver)
            except OSError as exc:
                if not _warned:
                    print(f"cavitybench: {exc}; each run starts its own interpreter",
                          file=sys.stderr)
                    _warned = True
                return None
        return _servers[solver]


def shutdown() -> None:
    """End this process's servers (at exit, or to start afresh)."""
    with _servers_lock:
        while _servers:
            _servers.popitem()[1].close()


atexit.register(shutdown)


# ------------------------------------------------------------------ the server
def serve(socket_path: str, solver: str) -> None:
    """Accept requests on ``socket_path`` until stdin ends; fork one run child of ``solver``
    for each."""
    global _import_cpu_s
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the study's to handle
    from cavitybench.harness.startup import defer_unused_numpy_submodules

    defer_unused_numpy_submodules()
    import importlib

    for name in PRELOAD:
        importlib.import_module(name)
    _preload_solver(solver)
    from cavitybench.harness.runner import _cpu_s, machine_info

    machine_info()  # its fixed part, read once for every child
    _import_cpu_s = _cpu_s()[0]
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(socket_path)
    listener.listen(64)
    wake_r, wake_w = os.pipe()
    os.set_blocking(wake_r, False)
    os.set_blocking(wake_w, False)
    signal.set_wakeup_fd(wake_w)
    signal.signal(signal.SIGCHLD, lambda *_: None)  # wakes select through the pipe
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    waiting: dict[int, socket.socket] = {}  # child pid -> its study's connection
    stdin = sys.stdin.fileno()
    while True:
        try:
            ready, _, _ = select.select([listener, wake_r, stdin], [], [])
        except InterruptedError:
            continue
        if stdin in ready and not os.read(stdin, 1024):
            return  # the study has ended
        if wake_r in ready:
            while True:
                try:
                    if not os.read(wake_r, 1024):
                        break
                except BlockingIOError:
                    break
        _reap(waiting)
        if listener in ready:
            conn, _ = listener.accept()
            forked = _fork_one(conn, [listener.fileno(), wake_r, wake_w, stdin, *(
                c.fileno() for c, _ in waiting.values())])
            if forked is not None:
                waiting[forked[0]] = (conn, forked[1])
            _reap(waiting)


def _reap(waiting: dict) -> None:
    """Tell each study whose child has ended its exit code."""
    while waiting:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        conn, learn = waiting.pop(pid, (None, None))
        if learn is not None:  # imported before the next fork, if one comes
            _to_learn.append(learn)
        if conn is not None:
            try:
                conn.sendall(f"exit {os.waitstatus_to_exitcode(status)}\n".encode())
            except OSError:
                pass
            conn.close()


def _fork_one(conn: socket.socket, close: list[int]) -> tuple[int, str] | None:
    """Read one request from ``conn`` and fork its run child: (its pid, the file it names
    the modules it imported in), None when there was no request."""
    conn.settimeout(10.0)
    data = b""
    try:
        while not data.endswith(b"\n"):
            chunk = conn.recv(65536)
            if not chunk:
                break
            data += chunk
        request = json.loads(data)
    except (OSError, ValueError):
        conn.close()
        return None
    while _to_learn:
        _learn(_to_learn.pop(0))
    learn = request["stderr"] + ".modules"
    # the collector of a child then never walks, and so never copies, the server's objects
    gc.freeze()
    pid = os.fork()
    if pid == 0:  # the run child: it never returns into the server's loop
        code = 1
        try:
            conn.close()
            for fd in close:
                os.close(fd)
            code = _child(request, learn)
        finally:
            os._exit(code)
    conn.sendall(f"{pid}\n".encode())
    return pid, learn


def _learn(path: str) -> None:
    """Import the modules a child imported (named in ``path``), so that the next child finds
    them loaded: most solvers import their libraries (scikit-fem, numba) on first use."""
    global _import_cpu_s
    try:
        with open(path) as fh:
            names = fh.read().split()
        os.unlink(path)
    except OSError:
        return
    import importlib

    from cavitybench.harness.runner import _cpu_s

    before = _cpu_s()[0]
    for name in names:
        if name not in sys.modules:
            try:
                importlib.import_module(name)
            except BaseException:  # a module that fails here stays the child's to import
                pass
    _import_cpu_s += _cpu_s()[0] - before


def _preload_solver(name: str) -> None:
    """Import the module of the entry point ``name`` once (the child reports any failure)."""
    from cavitybench.plugins import entrypoints
    from cavitybench.plugins.registry import GROUP

    point = entrypoints.entry_points(GROUP).get(name)
    if point is not None:
        try:
            point.load()
        except Exception:  # the child's own import fails the same way, and says why
            pass


def _child(request: dict, learn: str) -> int:
    """The forked run child: the cold child's setting, then its body; at the end it names
    the modules it imported in the file ``learn``."""
    loaded = set(sys.modules)
    os.setsid()
    signal.set_wakeup_fd(-1)
    signal.signal(signal.SIGCHLD, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    null = os.open(os.devnull, os.O_RDWR)
    err = os.open(request["stderr"], os.O_WRONLY | os.O_TRUNC)
    os.dup2(null, 0)
    os.dup2(null, 1)
    os.dup2(err, 2)
    os.close(null)
    os.close(err)
    os.environ.clear()
    os.environ.update(request["env"])
    os.chdir(request["cwd"])
    from cavitybench.harness import runner
    from cavitybench.harness.execution import child_process

    runner.INHERITED_CPU_S = _import_cpu_s

    try:
        code = child_process(*request["argv"], parent=os.getppid())
    except SystemExit as stop:
        code = stop.code if isinstance(stop.code, int) else (0 if stop.code is None else 1)
    except BaseException:
        import traceback

        traceback.print_exc()
        code = 1
    try:
        with open(learn, "w") as fh:  # parents before their submodules
            fh.write("\n".join(sorted(set(sys.modules) - loaded, key=lambda m: m.count("."))))
    except OSError:
        pass
    try:  # what the interpreter does at exit: the run's exit handlers, then the flush
        atexit._run_exitfuncs()
        sys.stdout.flush()
        sys.stderr.flush()
    except BaseException:
        pass
    return code


if __name__ == "__main__":
    try:
        serve(sys.argv[1], sys.argv[2])
    finally:  # its study may have been killed, and cannot remove it
        _remove(os.path.dirname(sys.argv[1]))
