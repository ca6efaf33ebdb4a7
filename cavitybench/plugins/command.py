"""Any executable as a solver: the file protocol and the solvers file that registers it.

A user puts their own program (C++, Fortran, Julia, a script) into cavitybench's tables
without writing Python: an entry in a TOML *solvers file*, named explicitly with
``cavitybench --solvers-file PATH ...`` or the environment variable
``CAVITYBENCH_SOLVERS_FILE`` (never picked up from the current directory, so that a cloned
folder cannot make cavitybench run a program nobody asked for)::

    [solvers.my-fd]
    command = ["{python}", "{here}/my_fd.py", "{input}", "{output}"]
    description = "my finite differences"
    resolution_meaning = "nodes per side"
    default_resolution = 33
    min_resolution = 5
    refinement_ladder = [17, 33, 65]
    version = "1"                      # bump when the program's answers change
    modes = ["steady"]                 # default: steady only
    horizontal_walls = ["adiabatic", "conducting"]
    any_aspect = false
    formal_order = 2.0                 # of every metric in h_eff
    [solvers.my-fd.options.tol]
    default = 1e-8
    description = "residual tolerance"
    minimum = 0.0

In ``command``, ``{input}`` and ``{output}`` are the paths of the two protocol files,
``{here}`` the folder of the solvers file, ``{python}`` the interpreter running cavitybench,
``{resolution}`` the resolution. The program runs in a fresh temporary folder (its working
directory), in a process group of its own under the run's time limits
(:mod:`cavitybench.api.external`).

Protocol, version 1
-------------------
Input (``{input}``, JSON): ``protocol`` (1), ``scene`` (every field of the resolved scene,
:meth:`cavitybench.api.scene.Scene.to_dict`: ra, pr, aspect, horizontal_walls, mode, t_end,
history_interval, outputs, steady_tol, name), ``resolution``, ``options`` (every declared
option, resolved), ``time_budget_s`` (seconds, or null), ``seed`` (for any random draw), and
``sample_grid`` (``x``, ``y``: a tensor grid on which a program whose own points are not a
tensor grid may give its fields).

Output (``{output}``, a NumPy ``.npz`` archive; arrays, strings as 0-d arrays):

- ``status``: one of :class:`cavitybench.api.solver.Status`'s values; ``reason``: text;
- fields on a tensor grid that includes the walls: ``x`` (nx), ``y`` (ny), ``u``, ``v``, ``T``
  (nx, ny), indexed [i, j] at (x[i], y[j]); optional ``psi`` and ``p`` (psi is otherwise
  integrated from u, :func:`cavitybench.api.fields.grid_fields`);
- wall heat flux, optional: ``nu_hot`` and ``nu_cold`` (ny; local Nu = -dT/dx at x = 0 and
  at x = 1, at the points y) or ``dTdx_hot`` / ``dTdx_cold`` (the wall temperature gradient;
  Nu = -dT/dx); ``nu_hot_mean``, ``nu_cold_mean`` (scalars; by default the trapezoidal mean of
  the local values); without either, the local Nu comes from T by a second-order one-sided
  difference (:func:`cavitybench.api.fields.wall_derivative`);
- optional run figures: ``steps``, ``residual``, ``residual_kind``, ``t_final``, ``setup_s``,
  ``unknowns`` (per scalar field; default nx ny);
- optional history (transient): ``history_t``, ``history_nu_hot``, ``history_nu_cold``,
  ``history_kinetic_energy``, ``history_max_div`` (missing series are NaN).

A program that crashes (exit code not 0), overruns, writes nothing or writes what this module
cannot read is a failure row with the reason (and the end of its log), never a crash of the
study.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cavitybench.api.external import run_program
from cavitybench.api.fields import grid_fields, trapezoid_weights, wall_derivative
from cavitybench.api.scene import HORIZONTAL_WALLS, MODES
from cavitybench.api.solver import (Capabilities, History, OptionSpec, RunInfo, Solution, Solver,
                                    Status)
from cavitybench.base.errors import InputError
from cavitybench.base.paths import file_name
from cavitybench.base.tomlfile import load_toml

#: The environment variable naming the solvers file (``--solvers-file`` sets it, so the
#: runs' child processes see the same solvers).
SOLVERS_FILE_ENV = "CAVITYBENCH_SOLVERS_FILE"
PROTOCOL = 1
#: Lines of a program's log kept in the run's row.
LOG_LINES = 60

_REQUIRED = {"command": list, "description": str, "resolution_meaning": str,
             "default_resolution": int, "min_resolution": int, "refinement_ladder": list}
_OPTIONAL = {"version": str, "modes": list, "horizontal_walls": list, "any_aspect": bool,
             "formal_order": float, "options": dict, "smoke_resolution": int,
             "conduction_tol": float}
_OPTION_KEYS = {"default", "description", "choices", "minimum", "maximum"}

_cache: dict[str, dict[str, type[Solver]]] = {}


def solvers_file() -> Path | None:
    """The solvers file named by :data:`SOLVERS_FILE_ENV`, or None."""
    value = os.environ.get(SOLVERS_FILE_ENV, "")
    return Path(value) if value else None


def command_solvers() -> dict[str, type[Solver]]:
    """The solvers of the named solvers file (none without one); InputError for a bad file."""
    path = solvers_file()
    if path is None:
        return {}
    key = str(path.resolve())
    if key not in _cache:
        _cache[key] = load_solvers_file(path)
    return _cache[key]


def load_solvers_file(path) -> dict[str, type[Solver]]:
    """Parse and check a solvers file; every error names the entry, the field and what is
    allowed."""
    path = Path(path)
    where = f"solvers file {path}"
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(where, str(path), f"a readable file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(where, str(path), "a UTF-8 text (TOML) file") from None
    data = load_toml(text, "solvers file", str(path))
    extra = set(data) - {"solvers"}
    if extra or not isinstance(data.get("solvers"), dict) or not data["solvers"]:
        raise InputError(where, sorted(data), "one table [solvers.NAME] per solver")
    out = {}
    for name, entry in data["solvers"].items():
        file_name(name, f"{where}: solver name")  # a solver's name becomes part of file names
        out[name] = _solver_class(name, entry, path.resolve().parent, f"{where}: solvers.{name}")
    return out


def _check(entry: dict, where: str) -> None:
    """InputError naming ``where.field`` unless ``entry`` is a valid solvers-file entry: its
    fields and their types, then its resolutions, then its choices."""
    _check_fields(entry, where)
    _check_resolutions(entry, where)
    _check_choices(entry, where)


def _type_ok(value, kind: type) -> bool:
    """Whether ``value`` is a ``kind`` as TOML gives it: a bool is no int, an int is a float."""
    if isinstance(value, bool):
        return kind is bool
    return isinstance(value, kind) or (kind is float and isinstance(value, int))


def _check_fields(entry, where: str) -> None:
    if not isinstance(entry, dict):
        raise InputError(where, entry, "a table")
    unknown = set(entry) - set(_REQUIRED) - set(_OPTIONAL)
    if unknown:
        raise InputError(f"{where}", sorted(unknown)[0],
                         f"one of {sorted(set(_REQUIRED) | set(_OPTIONAL))}")
    for key, kind in _REQUIRED.items():
        if key not in entry:
            raise InputError(f"{where}.{key}", None, f"required ({kind.__name__})")
    for key, kind in {**_REQUIRED, **_OPTIONAL}.items():
        if key in entry and not _type_ok(entry[key], kind):
            raise InputError(f"{where}.{key}", entry[key], f"a {kind.__name__}")
    cmd = entry["command"]
    if not cmd or not all(isinstance(a, str) and a for a in cmd):
        raise InputError(f"{where}.command", cmd, "a non-empty list of non-empty strings")


def _check_resolutions(entry: dict, where: str) -> None:
    ladder, lowest = entry["refinement_ladder"], entry["min_resolution"]
    integers = all(isinstance(r, int) and not isinstance(r, bool) for r in ladder)
    if len(ladder) < 3 or not integers or ladder != sorted(ladder) or ladder[0] < lowest:
        raise InputError(f"{where}.refinement_ladder", ladder, "at least three increasing "
                         f"integers >= min_resolution ({lowest})")
    if lowest < 1 or entry["default_resolution"] < lowest:
        raise InputError(f"{where}.default_resolution", entry["default_resolution"],
                         f"an integer >= min_resolution ({lowest}) >= 1")


def _check_choices(entry: dict, where: str) -> None:
    for key, allowed in (("modes", MODES), ("horizontal_walls", HORIZONTAL_WALLS)):
        for item in entry.get(key, []):
            if item not in allowed:
                raise InputError(f"{where}.{key}", item, f"one of {list(allowed)}")
        if key in entry and not entry[key]:
            raise InputError(f"{where}.{key}", entry[key], f"a non-empty list of {list(allowed)}")


def _option(name: str, spec, where: str) -> OptionSpec:
    if not isinstance(spec, dict) or "default" not in spec or "description" not in spec:
        raise InputError(where, spec, "a table with default and description (and optionally "
                         "choices, minimum, maximum)")
    unknown = set(spec) - _OPTION_KEYS
    if unknown:
        raise InputError(where, sorted(unknown)[0], f"one of {sorted(_OPTION_KEYS)}")
    if not isinstance(spec["default"], (bool, int, float, str)):
        raise InputError(f"{where}.default", spec["default"], "a boolean, number or string")
    choices = spec.get("choices")
    if choices is not None and not isinstance(choices, list):
        raise InputError(f"{where}.choices", choices, "a list")
    option = OptionSpec(name, spec["default"], str(spec["description"]),
                        choices=tuple(choices) if choices is not None else None,
                        minimum=spec.get("minimum"), maximum=spec.get("maximum"))
    try:
        option.parse(option.default)
    except InputError as exc:
        raise InputError(f"{where}.default", spec["default"], str(exc)) from None
    return option


def _solver_class(name: str, entry, here: Path, where: str) -> type[Solver]:
    """A :class:`CommandSolver` subclass for one entry of a solvers file."""
    _check(entry, where)
    options = tuple(_option(k, v, f"{where}.options.{k}")
                    for k, v in entry.get("options", {}).items())
    # the command line is part of the version: a run of another program is another run
    digest = hashlib.sha256(json.dumps(entry["command"]).encode()).hexdigest()[:8]
    attrs = {
        "name": name,
        "description": entry["description"],
        "version": f"{entry.get('version', '1')}+{digest}",
        "capabilities": Capabilities(
            modes=tuple(entry.get("modes", ["steady"])),
            horizontal_walls=tuple(entry.get("horizontal_walls", ["adiabatic"])),
            any_aspect=bool(entry.get("any_aspect", False))),
        "resolution_meaning": entry["resolution_meaning"],
        "default_resolution": entry["default_resolution"],
        "min_resolution": entry["min_resolution"],
        "refinement_ladder": tuple(entry["refinement_ladder"]),
        "options": options,
        "formal_order": {"default": float(entry.get("formal_order", 2.0))},
        "smoke_resolution": entry.get("smoke_resolution"),
        "conduction_tol": float(entry.get("conduction_tol", 1e-8)),
        "command": tuple(entry["command"]),
        "here": here,
    }
    return type(f"CommandSolver_{name}", (CommandSolver,), attrs)


class CommandSolver(Solver):
    """A solver that is an external program speaking the file protocol (module docstring).

    Subclasses (one per solvers-file entry, :func:`load_solvers_file`) set :attr:`command`
    and :attr:`here`.
    """

    name = "command"
    description = "an external program"
    external = True
    resolution_meaning = "as the program defines it"
    default_resolution = 8
    min_resolution = 1
    refinement_ladder = (8, 16, 32)
    command: tuple[str, ...] = ()
    here: Path = Path(".")

    def argv(self, input_path: Path, output_path: Path, resolution: int) -> list[str]:
        values = {"input": str(input_path), "output": str(output_path), "here": str(self.here),
                  "python": sys.executable, "resolution": str(resolution)}
        try:
            return [part.format(**values) for part in self.command]
        except (KeyError, IndexError, ValueError) as exc:
            raise InputError(f"command of solver {self.name}", list(self.command),
                             "placeholders among {input} {output} {here} {python} "
                             f"{{resolution}} ({exc})") from None

    def solve(self, scene, resolution, options, progress):
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix=f"cavitybench-{self.name}-") as work:
            work = Path(work)
            inp, out, log = work / "input.json", work / "result.npz", work / "program.log"
            inp.write_text(json.dumps(protocol_input(scene, resolution, options,
                                                     progress.time_budget)))
            argv = self.argv(inp, out, resolution)
            try:
                ran = run_program(argv, log_path=log, cwd=work, deadline=progress.deadline)
            except OSError as exc:
                return Solution.failed(self.name, resolution, Status.ERROR,
                                       f"cannot start {argv[0]!r}: {exc.strerror or exc}")
            tail = ran.log_tail(LOG_LINES)
            run_extra = {"log": tail, "program_cpu_s": ran.cpu_s,
                         "program_peak_rss_mb": ran.peak_rss_mb}
            wall = time.perf_counter() - t0
            if ran.outcome == "timeout":
                return Solution.failed(self.name, resolution, Status.TIMEOUT,
                                       f"time budget {progress.time_budget:g} s: program "
                                       "ended", solve_s=wall, extra=run_extra)
            if ran.returncode != 0:
                last = tail.splitlines()[-1] if tail else ""
                why = (f"killed by signal {-ran.returncode}" if ran.returncode < 0 else
                       f"exited with code {ran.returncode}")
                return Solution.failed(self.name, resolution, Status.ERROR,
                                       f"program {why}: {last}"[:500], solve_s=wall,
                                       extra=run_extra)
            if not out.exists():
                return Solution.failed(self.name, resolution, Status.ERROR,
                                       "program exited with code 0 but wrote no result file",
                                       solve_s=wall, extra=run_extra)
            try:
                sol = read_result(out, self.name, resolution, scene)
            except ResultError as exc:
                return Solution.failed(self.name, resolution, Status.ERROR,
                                       f"unreadable result: {exc}"[:500], solve_s=wall,
                                       extra=run_extra)
        sol.run.extra.update(run_extra)
        sol.run.solve_s = max(0.0, wall - sol.run.setup_s)
        return sol


def protocol_input(scene, resolution: int, options: dict, time_budget) -> dict:
    """The input document of protocol version 1 (module docstring). Its ``seed`` is drawn
    from NumPy's global generator, which the harness seeds from the run key
    (:func:`cavitybench.harness.runner.seed_global_generators`): a function of the key."""
    n = max(resolution, 2)
    ny = max(2, int(round(n * scene.aspect)))
    return {"protocol": PROTOCOL, "scene": scene.to_dict(), "resolution": resolution,
            "options": options, "time_budget_s": time_budget,
            "seed": int(np.random.randint(0, 2**31 - 1)),
            "sample_grid": {"x": np.linspace(0, 1, n + 1).tolist(),
                            "y": np.linspace(0, scene.aspect, ny + 1).tolist()}}


class ResultError(ValueError):
    """A result file that does not follow the protocol."""


def _scalar(data, name, kind=float, default=None):
    if name not in data:
        return default
    arr = data[name]
    if arr.ndim != 0:
        raise ResultError(f"{name} must be a scalar, has shape {arr.shape}")
    try:
        return kind(arr.item())
    except (TypeError, ValueError):
        raise ResultError(f"{name} must be a {kind.__name__}, is {arr.item()!r}") from None


def _array(data, name, shape=None):
    arr = np.asarray(data[name])
    if arr.dtype.kind not in "fiu":
        raise ResultError(f"{name} must be numeric, has dtype {arr.dtype}")
    arr = arr.astype(float)
    if shape is not None and arr.shape != shape:
        raise ResultError(f"{name} has shape {arr.shape}, expected {shape}")
    return arr


def read_result(path, solver: str, resolution: int, scene) -> Solution:
    """The Solution in a protocol result file; ResultError when it does not follow the
    protocol (module docstring)."""
    try:
        data = dict(np.load(path, allow_pickle=False))
    except Exception as exc:  # not an npz archive, truncated, pickled objects
        raise ResultError(f"not a NumPy .npz archive ({type(exc).__name__}: {exc})") from None
    run = _run_info(data)
    if run.status != Status.CONVERGED and "T" not in data:
        return Solution(solver, resolution, None, run)
    x, y = _grid(data, scene)
    shape = (x.size, y.size)
    u, v, T = (_array(data, k, shape) for k in ("u", "v", "T"))
    if not all(np.all(np.isfinite(a)) for a in (u, v, T)):
        if run.status == Status.CONVERGED:
            raise ResultError("non-finite values in u, v or T of a converged run")
        return Solution(solver, resolution, None, run)
    psi = _array(data, "psi", shape) if "psi" in data else None
    p = _array(data, "p", shape) if "p" in data else None
    fields = grid_fields(x, y, u, v, T, psi=psi, p=p)
    wall = {side: _wall_nu(data, side, x, y, T) for side in ("hot", "cold")}
    wy = trapezoid_weights(y)
    means = {side: _scalar(data, f"nu_{side}_mean", float,
                           float(wy @ wall[side]) / scene.aspect) for side in ("hot", "cold")}
    history = _history(data)
    unknowns = _scalar(data, "unknowns", int, x.size * y.size)
    return Solution(solver, resolution, unknowns, run, nu_hot_mean=means["hot"],
                    nu_cold_mean=means["cold"],
                    wall_nu={"hot": (y, wall["hot"]), "cold": (y, wall["cold"])},
                    fields=fields, history=history)


def _run_info(data: dict) -> RunInfo:
    status = _scalar(data, "status", str)
    if status is None:
        raise ResultError("no status")
    try:
        status = Status(status)
    except ValueError:
        raise ResultError(f"status {status!r} is not one of "
                          f"{[s.value for s in Status]}") from None
    return RunInfo(status, _scalar(data, "reason", str, ""), steps=_scalar(data, "steps", int),
                   residual=_scalar(data, "residual"),
                   residual_kind=_scalar(data, "residual_kind", str, ""),
                   t_final=_scalar(data, "t_final"),
                   setup_s=_scalar(data, "setup_s", float, 0.0))


def _grid(data: dict, scene) -> tuple[np.ndarray, np.ndarray]:
    """The tensor grid x, y of a result, checked: increasing, walls included."""
    for name in ("x", "y", "u", "v", "T"):
        if name not in data:
            raise ResultError(f"no {name}")
    x, y = _array(data, "x"), _array(data, "y")
    if x.ndim != 1 or y.ndim != 1 or x.size < 3 or y.size < 3:
        raise ResultError("x and y must be 1-D with at least 3 points each")
    if np.any(np.diff(x) <= 0) or np.any(np.diff(y) <= 0):
        raise ResultError("x and y must increase")
    if not (np.isclose(x[0], 0, atol=1e-12) and np.isclose(x[-1], 1, atol=1e-12)
            and np.isclose(y[0], 0, atol=1e-12) and np.isclose(y[-1], scene.aspect, atol=1e-12)):
        raise ResultError(f"the grid must include the walls: x from 0 to 1, y from 0 to "
                          f"{scene.aspect:g}")
    return x, y


def _wall_nu(data: dict, side: str, x, y, T) -> np.ndarray:
    """Local Nu along the hot or cold wall: as given, from a given dT/dx, or else by the
    second-order one-sided difference through the wall and its two neighbours."""
    if f"nu_{side}" in data:
        return _array(data, f"nu_{side}", (y.size,))
    if f"dTdx_{side}" in data:
        return -_array(data, f"dTdx_{side}", (y.size,))
    i0, i1 = (0, slice(1, 3)) if side == "hot" else (-1, slice(-2, -4, -1))
    return -wall_derivative(x[i0], x[i1], T[i0], T[i1])


def _history(data: dict) -> History | None:
    if "history_t" not in data:
        return None
    t = _array(data, "history_t")
    series = {k: (_array(data, f"history_{k}", t.shape) if f"history_{k}" in data
                  else np.full(t.shape, np.nan))
              for k in ("nu_hot", "nu_cold", "kinetic_energy", "max_div")}
    return History(t=t, **series)
