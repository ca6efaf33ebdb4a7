"""Transient mode of the spectral solver: the SBDF march of :mod:`.march` from the seed's
initial state (rest, T = 1 - x: the conduction state, z = 0), under the shared run control
(:class:`cavitybench.numerics.march.MarchControl`: blow-up, time budget, t_end, and the limit
cycle where the scene asks for it).

The time step is ``cfl`` times an advective estimate, 1 / (U N) with U = 0.25 sqrt(Ra) + 1
the scale of the boundary-layer velocity (de Vahl Davis 1983: v_max = 0.22 sqrt(Ra) at
Ra = 1e6) and N the larger degree: the advection is explicit, the diffusion implicit.
"""

from __future__ import annotations

import math
import time

import numpy as np

from cavitybench.api import Solution, Status
from cavitybench.numerics.march import MarchControl

from . import chebyshev as cheb
from .discretisation import StreamfunctionTemperature
from .march import SpectralMarch, wall_means


def velocity_scale(ra: float) -> float:
    """The boundary-layer velocity scale U (alpha / L) of the time-step estimate."""
    return 0.25 * math.sqrt(max(ra, 0.0)) + 1.0


def time_step(scene, nx: int, ny: int, cfl: float) -> float:
    """The march's time step: the history interval over the whole number of steps that
    brings it to ``cfl`` / (U N) or below (module docstring), so that the history samples,
    and t_end where it is a multiple of the interval, fall on steps."""
    estimate = cfl / (velocity_scale(scene.ra) * max(nx, ny))
    return scene.history_interval / math.ceil(scene.history_interval / estimate - 1e-9)


def solve_transient(solver, scene, resolution: int, options: dict, progress) -> Solution:
    """The march from rest to t_end, or to the limit cycle where the scene asks for it."""
    from .steady import _solution  # the Solution read through the polynomials

    ny = solver.degree_y(resolution, scene.aspect)
    common = dict(solver=solver.name, resolution=resolution,
                  unknowns=int((resolution + 1) * (ny + 1)))
    t0 = time.perf_counter()
    model = StreamfunctionTemperature(resolution, ny, scene.pr, scene.aspect,
                                      scene.horizontal_walls, reduced=False)
    dt = time_step(scene, resolution, ny, options["cfl"])
    march = SpectralMarch(model, scene.ra, dt, options["march_order"])
    march.start(model.conduction_state())
    means = wall_means(model)
    ctl = MarchControl(scene, progress, velocity_limit=100.0 * velocity_scale(scene.ra))
    # Clenshaw-Curtis on [0, 1] and [0, A]: the kinetic energy's integral
    wx = cheb.clenshaw_curtis_weights(model.nx) / 2.0
    wy = cheb.clenshaw_curtis_weights(model.ny) * scene.aspect / 2.0
    setup = time.perf_counter() - t0

    def record(z, t):
        nodal = model.nodal_fields(z)
        hot, cold = means(z)
        ke = 0.5 * float(wx @ (nodal["u"] ** 2 + nodal["v"] ** 2) @ wy)
        ctl.record(t=t, nu_hot=hot, nu_cold=cold, kinetic_energy=ke, max_div=0.0)
        return nodal

    t1 = time.perf_counter()
    record(march.z, 0.0)
    every = max(1, int(round(scene.history_interval / dt)))
    step = 0
    while ctl.steps_left(step):
        z = march.step()
        step += 1
        t = march.t
        if not np.all(np.isfinite(z)):
            ctl.diverged(f"non-finite values at step {step}, t = {t:.6g}")
            break
        if step % every == 0:
            nodal = record(z, t)
            ctl.report(t)
            if ctl.blown_up(nodal["u"], nodal["v"], nodal["T"], step, t):
                break
        if ctl.at_end(t) or ctl.out_of_time(step, t):
            break
    run = ctl.run_info(step, march.t, setup, time.perf_counter() - t1,
                       extra={"dt": dt, "march_order": options["march_order"],
                              "degree_y": int(ny)})
    history = ctl.history_object()
    if run.status == Status.DIVERGED:
        sol = Solution.failed(**common, status=run.status, reason=run.reason)
        sol.run, sol.history = run, history
        return sol
    sol = _solution(model, march.z, scene.aspect, common, run)
    sol.history = history
    return sol

