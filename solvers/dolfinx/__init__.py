"""DOLFINx as a cavitybench solver: the ``fem`` solver's discretisation, solved by DOLFINx.

DOLFINx (Debian's ``python3-dolfinx-real``, ``apt-get install -y python3-dolfinx-real``)
lives under the system interpreter, not in cavitybench's virtual environment, so the work
happens in a separate program, :mod:`.program`, run by an interpreter that imports ``dolfinx``:
the one named by the environment variable ``CAVITYBENCH_DOLFINX_PYTHON``, else the first of
``/usr/bin/python3``, ``python3`` on the path and cavitybench's own interpreter that has it.
The adapter writes the scene, the mesh (the ``fem`` solver's: the same points, grading and
triangle diagonals, :mod:`cavitybench.numerics.meshes`) and the continuation schedule
(:func:`cavitybench.numerics.newton.ra_schedule`) as JSON, runs the program under the run's time
limits (:mod:`cavitybench.api.external`: its CPU time and memory count in the run's), and reads
back the fields on the P2 node grid and the consistent wall fluxes, from which the wall Nu
are formed exactly as ``fem`` forms them (:func:`cavitybench.api.fields.consistent_wall_nusselt`).

With the same mesh and the same equations, ``dolfinx`` and ``fem`` give the same discrete
solution (tested: Nu to 1e-6 relative on 8^2 and 16^2): this solver is the instrument that
times ``fem`` against DOLFINx inside cavitybench's own tradeoff report (cost axis ``cpu``:
whole-process CPU time of both). The program's setup time (mesh, spaces and the form
compilation by FFCx, whose cache lives in ``~/.cache/fenics``) is reported as ``setup_s``
and is not counted in the run's time budget (the program's own deadline starts after it;
:data:`SETUP_ALLOWANCE_S` more before it is ended from outside); the first run on a machine
compiles the forms (seconds), later ones load them.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cavitybench.api import (Capabilities, CostModel, OptionSpec, RunInfo, Solution, Solver,
                             Status, TensorGridFields, consistent_wall_nusselt, grid_fields,
                             run_program)
from cavitybench.numerics.meshes import GRADING, graded_points, tensor_triangles
from cavitybench.numerics.newton import (CONTINUATION_FACTOR, CONTINUATION_START, MAX_NEWTON,
                                         NEWTON_TOL, STAGE_TOL, ra_schedule)

PROGRAM = Path(__file__).with_name("program.py")
PYTHON_ENV = "CAVITYBENCH_DOLFINX_PYTHON"
#: Seconds the program may run past the run's time budget: its imports and the form
#: compilation, which the budget does not count (the program ends itself with status
#: timeout once its solve overruns; past this allowance it is ended from outside).
SETUP_ALLOWANCE_S = 120.0
INSTALL = ("install Debian's DOLFINx (apt-get install -y python3-dolfinx-real) or set "
           f"{PYTHON_ENV} to an interpreter that imports dolfinx")
_found: dict = {}


def _has_dolfinx(python: str) -> bool:
    probe = "import importlib.util as u, sys; sys.exit(u.find_spec('dolfinx') is None)"
    try:
        return subprocess.run([python, "-c", probe], capture_output=True,
                              timeout=30).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def dolfinx_python() -> tuple[str | None, str]:
    """(the interpreter that imports dolfinx, "") or (None, why not); looked up once."""
    if "python" not in _found:
        named = os.environ.get(PYTHON_ENV, "")
        if named:
            ok = _has_dolfinx(named)
            _found["python"] = (named, "") if ok else (
                None, f"{PYTHON_ENV}={named} cannot import dolfinx")
        else:
            candidates = ["/usr/bin/python3", shutil.which("python3"), sys.executable]
            hit = next((c for c in dict.fromkeys(candidates) if c and _has_dolfinx(c)), None)
            _found["python"] = (hit, "") if hit else (None, f"DOLFINx not found: {INSTALL}")
    return _found["python"]


class DolfinxSolver(Solver):
    """DOLFINx 0.5 Taylor-Hood P2/P1 + P2 temperature, Newton with MUMPS, on fem's mesh."""

    name = "dolfinx"
    description = ("DOLFINx (external, system Python): Taylor-Hood P2/P1 + P2 temperature on "
                   "the fem solver's graded mesh; Newton with PETSc LU (MUMPS), continuation")
    version = "1"
    capabilities = Capabilities(modes=("steady",))
    external = True
    resolution_meaning = "elements per side (each square split into two triangles)"
    default_resolution = 24
    min_resolution = 2
    refinement_ladder = (8, 16, 32, 64)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(150, 0.038, 2.1, 1.2, 1.25e-4, 2.8,
                           fitted_to="dolfinx 16, 32, 64 at dvd-1e5 on the project's 2-core machine, 2026-12-18 (MUMPS LU)")
    smoke_resolution = 4
    conduction_tol = 1e-10
    # the fem solver's discretisation, hence its orders
    formal_order = {"default": 3.0, "nu_hot_mean": 4.0, "nu_cold_mean": 4.0, "nu_bar": 4.0,
                    "nu_max": 2.0, "nu_min": 2.0}
    # fem's options, from where fem takes them, so that both mean the same by them
    options = (GRADING, NEWTON_TOL, CONTINUATION_FACTOR, CONTINUATION_START, MAX_NEWTON,
               STAGE_TOL,
               # fem integrates with scikit-fem's degree-4 rule (intorder 4), which the
               # convective terms (degree 5) exceed: with the same degree both codes solve the
               # same discrete problem; DOLFINx's own estimate would integrate them exactly
               OptionSpec("quadrature_degree", 4, "quadrature degree of every form (4: the "
                          "fem solver's rule)", minimum=2, maximum=12))

    @classmethod
    def unavailable(cls) -> str | None:
        return dolfinx_python()[1] or None

    def solve(self, scene, resolution, options, progress):
        python, why = dolfinx_python()
        if python is None:
            return Solution.failed(self.name, resolution, Status.SKIPPED, why)
        t0 = time.perf_counter()
        ny = max(1, int(round(resolution * scene.aspect)))
        x = graded_points(resolution, options["grading"])
        y = graded_points(ny, options["grading"], scene.aspect)
        points, triangles = tensor_triangles(x, y)
        spec = {"points": points.tolist(), "triangles": triangles.tolist(), "ra": scene.ra,
                "pr": scene.pr, "aspect": scene.aspect,
                "horizontal_walls": scene.horizontal_walls,
                "schedule": ra_schedule(scene.ra, options["continuation_factor"],
                                        options["continuation_start"]),
                "newton_tol": options["newton_tol"], "stage_tol": options["stage_tol"],
                "max_newton": options["max_newton"],
                "quadrature_degree": options["quadrature_degree"], "time_budget_s": progress.time_budget}
        unknowns = (2 * resolution + 1) * (2 * ny + 1)
        with tempfile.TemporaryDirectory(prefix="cavitybench-dolfinx-") as work:
            work = Path(work)
            inp, out, log = work / "input.json", work / "result.npz", work / "dolfinx.log"
            inp.write_text(json.dumps(spec))
            env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
            deadline = (None if progress.deadline is None
                        else progress.deadline + SETUP_ALLOWANCE_S)
            ran = run_program([python, str(PROGRAM), str(inp), str(out)], log_path=log,
                              cwd=work, env=env, deadline=deadline)
            extra = {"python": python, "program_cpu_s": ran.cpu_s,
                     "program_peak_rss_mb": ran.peak_rss_mb, "log": ran.log_tail(40)}
            wall = time.perf_counter() - t0
            if ran.outcome == "timeout":
                return Solution.failed(self.name, resolution, Status.TIMEOUT,
                                       f"time budget {progress.time_budget:g} s: DOLFINx "
                                       "ended", unknowns=unknowns, solve_s=wall, extra=extra)
            if ran.returncode != 0 or not out.exists():
                tail = ran.log_tail(3).replace("\n", " | ")
                return Solution.failed(self.name, resolution, Status.ERROR,
                                       f"DOLFINx program exited with code {ran.returncode}: "
                                       f"{tail}"[:500], unknowns=unknowns, solve_s=wall,
                                       extra=extra)
            data = dict(np.load(out, allow_pickle=False))
        return self._solution(scene, resolution, data, extra, wall, unknowns)

    def _solution(self, scene, resolution, data, extra, wall, unknowns) -> Solution:
        status = Status(str(data["status"]))
        setup = float(data["import_s"]) + float(data["setup_s"])
        extra.update(import_s=float(data["import_s"]), form_setup_s=float(data["setup_s"]))
        if status != Status.CONVERGED:
            return Solution.failed(self.name, resolution, status, str(data["reason"]),
                                   unknowns=unknowns, setup_s=setup,
                                   solve_s=max(0.0, wall - setup), extra=extra)
        extra.update(continuation=[float(r) for r in data["stages"]], dofs=int(data["dofs"]))
        run = RunInfo(status, str(data["reason"]), steps=int(data["steps"]),
                      residual=float(data["residual"]), residual_kind="newton",
                      setup_s=setup, solve_s=max(0.0, wall - setup), extra=extra)
        wall_nu, means = {}, {}
        for side, sign in (("hot", 1.0), ("cold", -1.0)):
            r = sign * data[f"wall_r_{side}"]
            means[side] = float(r.sum()) / scene.aspect
            wall_nu[side] = consistent_wall_nusselt(data[f"wall_y_{side}"], r)
        fields = P2GridFields(data["x2"], data["y2"], data, float(data["qx_integral"]))
        return Solution(self.name, resolution, int(data["unknowns_T"]), run,
                        nu_hot_mean=means["hot"], nu_cold_mean=means["cold"],
                        wall_nu=wall_nu, fields=fields)


def P2GridFields(x2, y2, data, qx_integral):
    """Fields of a P2 solution on a triangulated tensor mesh, given on its P2 node grid
    (vertices at even, edge midpoints at odd places): the cavity integral of qx from the
    element quadrature, and u, v along a mesh line (x = 0.5 or y = H/2 through vertices)
    as the P2 field itself there, piecewise quadratic through three nodes per edge."""
    base = grid_fields(x2, y2, data["u"], data["v"], data["T"], psi=data["psi"], p=data["p"])

    class Fields(TensorGridFields):
        def integrate(self, name):
            return qx_integral if name == "qx" else super().integrate(name)

        def line_function(self, name, axis, at):
            if name not in ("u", "v"):
                return None
            across = self.x if axis == "y" else self.y
            along_nodes = self.y if axis == "y" else self.x
            hit = np.flatnonzero(np.isclose(across[0::2], at, rtol=0, atol=1e-12))
            if not hit.size:
                return None  # not a mesh line: the P2 field there is not piecewise 1-D
            k = 2 * hit[0]
            values = self[name][k, :] if axis == "y" else self[name][:, k]
            return lambda s: _piecewise_quadratic(along_nodes, values, s)

    return Fields(base.x, base.y, {k: base[k] for k in base.names})


def _piecewise_quadratic(nodes, values, s):
    """The quadratic through (vertex, midpoint, vertex) of the edge holding each ``s``."""
    s = np.asarray(s, dtype=float)
    vert = nodes[0::2]
    e = np.clip(np.searchsorted(vert, s) - 1, 0, vert.size - 2)
    s0, s1, s2 = nodes[2 * e], nodes[2 * e + 1], nodes[2 * e + 2]
    f0, f1, f2 = values[2 * e], values[2 * e + 1], values[2 * e + 2]
    return (f0 * (s - s1) * (s - s2) / ((s0 - s1) * (s0 - s2))
            + f1 * (s - s0) * (s - s2) / ((s1 - s0) * (s1 - s2))
            + f2 * (s - s0) * (s - s1) / ((s2 - s0) * (s2 - s1)))
