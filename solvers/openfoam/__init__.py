"""OpenFOAM as a cavitybench solver: ``buoyantBoussinesqSimpleFoam`` (steady scenes) and
``buoyantBoussinesqPimpleFoam`` (transient scenes) on a graded ``blockMesh``.

Needs OpenFOAM v1912 as Debian packages it (``apt-get install -y openfoam``; its files under
``/usr/share/openfoam``, which the adapter passes as ``WM_PROJECT_DIR``, overridable by that
environment variable). The case is written from the scene in a temporary folder
(:mod:`.case`: the equations, the mesh and its grading, the schemes), ``blockMesh`` and the
solver run as programs of their own under the run's time limits (:mod:`cavitybench.api.external`:
a timeout ends the program's whole process group; their CPU time and memory count in the
run's), and their logs are kept in the run's row (the end of each). The residuals in the log
say how the run ended: SIMPLE's ``residualControl`` met (converged), the iteration limit
reached first (max_steps, with the last initial residuals), a non-finite residual or a
floating-point trap (diverged).

The result is read at cell centres; the wall temperature (1 and 0, and 1 - x on conducting
walls; the adjacent cell's value on adiabatic ones, as OpenFOAM's zeroGradient has it) and
the no-slip velocity complete the tensor grid to the walls. The wall Nu comes from a
second-order one-sided gradient through the wall value and the first two cell centres
(:func:`cavitybench.api.fields.wall_derivative`; OpenFOAM 1912's ``wallHeatFlux`` needs a
compressible thermophysical model the Boussinesq solvers lack), its mean the sum over the wall
faces. Every metric, profile and report then works on it as on any solver.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from cavitybench.api import (TIME_STEP, Capabilities, CostModel, History, OptionSpec, RunInfo,
                             Solution, Solver, Status, grid_fields, run_program, wall_derivative)

PROJECT_DIR = "/usr/share/openfoam"
INSTALL = "install Debian's OpenFOAM (apt-get install -y openfoam)"
PROGRAMS = ("blockMesh", "buoyantBoussinesqSimpleFoam", "buoyantBoussinesqPimpleFoam")
#: Lines of each program's log kept in the row.
LOG_LINES = 30


def _project_dir() -> str:
    return os.environ.get("WM_PROJECT_DIR") or PROJECT_DIR


class OpenFOAMSolver(Solver):
    """OpenFOAM v1912's Boussinesq solvers on a wall-graded block mesh."""

    name = "openfoam"
    description = ("OpenFOAM v1912 (external): buoyantBoussinesqSimpleFoam / PimpleFoam, "
                   "finite volumes on a wall-graded blockMesh, second-order schemes")
    version = "1"
    capabilities = Capabilities()
    external = True
    resolution_meaning = "cells per side (times the aspect ratio in y)"
    default_resolution = 64
    min_resolution = 4
    refinement_ladder = (16, 32, 64, 128)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(132, 0.0017, 2.0, 0.5, 5e-5, 3.0,
                           fitted_to="openfoam 16, 32, 64 at dvd-1e5 on the project's 2-core machine, 2026-12-18 (SIMPLE iterations ~ n, each ~ n^2)")
    smoke_resolution = 8
    # a linear T solves conduction to the linear solvers' tolerance and SIMPLE's residual
    # control (1e-7 relative): measured |Nu - 1| 2e-7 at 8^2
    conduction_tol = 1e-5
    formal_order = {"default": 2.0}
    options = (
        OptionSpec("grading", 4.0, "cell growth from each wall to the middle of the side "
                   "(largest over smallest cell; 1 uniform)", minimum=1.0, maximum=100.0),
        OptionSpec("convection", "linear", "convection scheme (OpenFOAM's name)",
                   choices=("linear", "linearUpwind", "limitedLinear", "upwind")),
        OptionSpec("residual_tol", 1e-7, "SIMPLE's residualControl on the initial residuals "
                   "of p_rgh, U and T (steady)", minimum=1e-14, maximum=1e-2),
        OptionSpec("max_iterations", 20000, "SIMPLE iterations before the run stops as "
                   "max_steps (steady)", minimum=1),
        OptionSpec("relax_p", 0.7, "under-relaxation of p_rgh (steady)", minimum=0.01,
                   maximum=1.0),
        OptionSpec("relax_u", 0.5, "under-relaxation of the momentum equation (steady)",
                   minimum=0.01, maximum=1.0),
        OptionSpec("relax_t", 0.7, "under-relaxation of the energy equation (steady)",
                   minimum=0.01, maximum=1.0),
        OptionSpec("dt", 1e-4, "time step of the PIMPLE march (transient)", minimum=1e-8,
                   maximum=1.0, role=TIME_STEP, refine_factor=0.5),
    )

    @classmethod
    def unavailable(cls) -> str | None:
        missing = [p for p in PROGRAMS if shutil.which(p) is None]
        if missing:
            return f"OpenFOAM not found ({', '.join(missing)} not on the path): {INSTALL}"
        if not Path(_project_dir(), "etc", "controlDict").exists():
            return (f"OpenFOAM's etc/controlDict not under WM_PROJECT_DIR={_project_dir()}: "
                    f"{INSTALL}, or set WM_PROJECT_DIR")
        return None

    def solve(self, scene, resolution, options, progress):
        from .case import write_case  # the numerics: loaded by a run, not by listing the solvers

        t0 = time.perf_counter()
        transient = scene.mode == "transient"
        env = {**os.environ, "WM_PROJECT_DIR": _project_dir(),
               "FOAM_SIGFPE": "true"}  # a floating-point fault stops the run (diverged)
        extra: dict = {}
        with tempfile.TemporaryDirectory(prefix="cavitybench-openfoam-") as work:
            work = Path(work)
            shape = write_case(work, scene, resolution, options, transient)
            solver = PROGRAMS[2] if transient else PROGRAMS[1]
            setup = None
            for program in ("blockMesh", solver):
                log = work / f"log.{program}"
                ran = run_program([program], log_path=log, cwd=work, env=env,
                                  deadline=progress.deadline)
                extra[f"log_{program}"] = ran.log_tail(LOG_LINES)
                extra.setdefault("program_cpu_s", {})[program] = ran.cpu_s
                if setup is None:
                    setup = time.perf_counter() - t0
                if ran.outcome == "timeout":
                    return Solution.failed(self.name, resolution, Status.TIMEOUT,
                                           f"time budget {progress.time_budget:g} s: "
                                           f"{program} ended", setup_s=setup,
                                           solve_s=time.perf_counter() - t0 - setup,
                                           extra=extra, **_progress(log))
                if ran.returncode != 0:
                    text = log.read_text(errors="replace")
                    # a trapped floating-point fault (FOAM_SIGFPE) or a non-finite residual:
                    # the iteration blew up; anything else is an error of the setup
                    blown = ("sigFpe::sigHandler" in text or "Floating point exception" in text
                             or not all(map(math.isfinite, _last_residuals(text).values())))
                    status = Status.DIVERGED if blown else Status.ERROR
                    return Solution.failed(self.name, resolution, status,
                                           f"{program} exited with code {ran.returncode}: "
                                           f"{_fatal(text)}"[:500], setup_s=setup,
                                           solve_s=time.perf_counter() - t0 - setup,
                                           extra=extra, **_progress(log))
            text = (work / f"log.{solver}").read_text(errors="replace")
            sol = self._read(work, scene, resolution, shape, text, transient, options)
        sol.run.setup_s = setup
        sol.run.solve_s = time.perf_counter() - t0 - setup
        sol.run.extra.update(extra)
        return sol

    def _read(self, work, scene, resolution, shape, text, transient, options) -> Solution:
        # the numerics: loaded by a run, not by listing the solvers
        from .case import read_internal, read_points, time_directories

        nx, ny = shape["nx"], shape["ny"]
        steps = _iterations(text)
        residuals = _last_residuals(text)
        worst = max(residuals.values()) if residuals else math.nan
        times = time_directories(work)
        common = dict(solver=self.name, resolution=resolution, unknowns=nx * ny)
        if not times:
            return Solution.failed(**common, status=Status.ERROR,
                                   reason="the solver wrote no result", steps=steps)
        if transient:
            status, reason = Status.CONVERGED, f"PIMPLE reached t = {times[-1][0]:g}"
        elif "solution converged in" in text:
            status, reason = Status.CONVERGED, (f"SIMPLE residualControl "
                                                f"{options['residual_tol']:g} met")
        elif not np.isfinite(worst):
            return Solution.failed(**common, status=Status.DIVERGED,
                                   reason="non-finite residual", steps=steps)
        else:
            status, reason = Status.MAX_STEPS, (
                f"{options['max_iterations']} SIMPLE iterations without meeting "
                f"residualControl {options['residual_tol']:g} (last initial residuals "
                + ", ".join(f"{k} {v:.2g}" for k, v in residuals.items()) + ")")
        points = read_points(work / "constant/polyMesh/points")
        xf = points[: nx + 1, 0]
        yf = points[: (nx + 1) * (ny + 1): nx + 1, 1]
        grid = _Grid(xf, yf, scene)

        def state(directory):
            # a field OpenFOAM left uniform (the fluid at rest, Ra = 0) is one row
            U = np.broadcast_to(read_internal(directory / "U"), (nx * ny, 3))
            T = np.broadcast_to(read_internal(directory / "T"), (nx * ny,))
            if U.shape[0] != nx * ny or T.shape[0] != nx * ny:
                raise ValueError(f"{directory.name}: fields of {U.shape[0]} cells, mesh has "
                                 f"{nx * ny}")
            # blockMesh numbers the cells of one block with x fastest
            return (U[:, 0].reshape(ny, nx).T, U[:, 1].reshape(ny, nx).T,
                    T.reshape(ny, nx).T)

        u, v, T = state(times[-1][1])
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(T))):
            return Solution.failed(**common, status=Status.DIVERGED,
                                   reason="non-finite values in the result", steps=steps)
        run = RunInfo(status, reason, steps=steps, residual=worst,
                      residual_kind="simple_initial" if not transient else "",
                      t_final=times[-1][0] if transient else None)
        fields, wall, means = grid.solution_parts(u, v, T)
        history = None
        if transient:
            rows = [grid.history_row(*state(d)) for _, d in times]
            t = np.array([0.0] + [t for t, _ in times])
            first = [0.0, 0.0, 0.0, 0.0]
            arr = np.array([first] + rows)
            history = History(t=t, nu_hot=arr[:, 0], nu_cold=arr[:, 1],
                              kinetic_energy=arr[:, 2], max_div=arr[:, 3])
            history.nu_hot[0], history.nu_cold[0] = math.nan, math.nan
        return Solution(**common, run=run, nu_hot_mean=means["hot"],
                        nu_cold_mean=means["cold"], wall_nu=wall, fields=fields,
                        history=history)


class _Grid:
    """Cell centres of the block mesh completed with the walls."""

    def __init__(self, xf, yf, scene):
        self.xf, self.yf, self.scene = xf, yf, scene
        self.xc, self.yc = 0.5 * (xf[1:] + xf[:-1]), 0.5 * (yf[1:] + yf[:-1])
        self.x = np.concatenate([[0.0], self.xc, [1.0]])
        self.y = np.concatenate([[0.0], self.yc, [scene.aspect]])

    def wall_nusselt(self, T):
        """Local Nu at the wall faces' centres (y = yc) and the face-sum means."""
        hot = -wall_derivative(0.0, self.xc[:2], 1.0, T[:2])
        cold = -wall_derivative(1.0, self.xc[::-1][:2], 0.0, T[::-1][:2])
        dy = np.diff(self.yf)
        H = self.scene.aspect
        return {"hot": (self.yc, hot), "cold": (self.yc, cold)}, {
            "hot": float(hot @ dy) / H, "cold": float(cold @ dy) / H}

    def completed(self, u, v, T):
        """u, v, T on the grid with the walls."""
        nx, ny = T.shape
        U = np.zeros((nx + 2, ny + 2))
        V = np.zeros((nx + 2, ny + 2))
        U[1:-1, 1:-1], V[1:-1, 1:-1] = u, v
        TT = np.empty((nx + 2, ny + 2))
        TT[1:-1, 1:-1] = T
        if self.scene.horizontal_walls == "conducting":
            TT[1:-1, 0] = TT[1:-1, -1] = 1.0 - self.xc
        else:  # zeroGradient: the adjacent cell's value
            TT[1:-1, 0], TT[1:-1, -1] = T[:, 0], T[:, -1]
        TT[0, :], TT[-1, :] = 1.0, 0.0
        return U, V, TT

    def solution_parts(self, u, v, T):
        wall, means = self.wall_nusselt(T)
        U, V, TT = self.completed(u, v, T)
        return grid_fields(self.x, self.y, U, V, TT), wall, means

    def history_row(self, u, v, T):
        _, means = self.wall_nusselt(T)
        area = np.outer(np.diff(self.xf), np.diff(self.yf))
        ke = 0.5 * float(np.sum((u**2 + v**2) * area))  # 1/2 int |u|^2, as the marches
        return [means["hot"], means["cold"], ke, math.nan]


_RESIDUAL = re.compile(r"Solving for (\w+), Initial residual = ([^,]+),")


def _last_residuals(text: str) -> dict:
    """The last initial residual of each solved field in a log."""
    out = {}
    for name, value in _RESIDUAL.findall(text[-20000:]):
        try:
            out[name] = float(value)
        except ValueError:
            out[name] = math.nan
    return out


def _iterations(text: str) -> int | None:
    found = re.findall(r"^Time = (\S+)", text, re.M)
    return len(found) or None


def _fatal(text: str) -> str:
    """The message of a FOAM FATAL ERROR, or the log's last line."""
    m = re.search(r"FOAM FATAL (?:IO )?ERROR[^\n]*\n(.*?)(?:\n\n|$)", text, re.S)
    if m:
        return " ".join(m.group(1).split())
    lines = text.strip().splitlines()
    return lines[-1] if lines else ""


def _progress(log: Path) -> dict:
    try:
        return {"steps": _iterations(log.read_text(errors="replace"))}
    except OSError:
        return {}
