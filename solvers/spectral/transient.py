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

from cavitybench.api import RunFailure, Solution, Status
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
    from .steady import solution_of  # the Solution read through the polynomials

    ny = solver.degree_y(resolution, scene.aspect)
    common = dict(solver=solver.name, resolution=resolution,
                  unknowns=int((resolution + 1) * (ny + 1)))
    t0 = time.perf_counter()
    model = StreamfunctionTemperature(resolution, ny, scene.pr, scene.aspect,
                                      scene.horizontal_walls, reduced=False)
    dt = time_step(scene, resolution, ny, options["cfl"])
    march = SpectralMarch(model, scene.ra, dt, options["march_order"],
                          implicit=options["implicit_solver"])
    start_info = {"start": options["start"]}
    if options["start"] == "rest":
        march.start(model.conduction_state())
    else:
        try:
            z0, start_info = perturbed_steady_state(solver, scene, resolution, options,
                                                    progress, model)
        except RunFailure as exc:
            return Solution.failed(**common, status=exc.status,
                                   reason=f"the steady state to start from: {exc}",
                                   solve_s=time.perf_counter() - t0)
        march.start(z0)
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
                              "degree_y": int(ny), **start_info})
    history = ctl.history_object()
    if run.status == Status.DIVERGED:
        sol = Solution.failed(**common, status=run.status, reason=run.reason)
        sol.run, sol.history = run, history
        return sol
    sol = solution_of(model, march.z, scene.aspect, common, run)
    sol.history = history
    return sol



def perturbed_steady_state(solver, scene, resolution: int, options: dict, progress, model):
    """(z0, what it is) where the march starts with ``start`` = perturbed: the steady state
    (Newton, :func:`.steady.steady_state`) plus its leading eigenvector, Re(e^{i phi} v),
    scaled so that its largest psi is ``perturbation`` times the steady state's; the phase phi
    is drawn from the run's seed. Near a Hopf bifurcation the march then follows the growing
    mode from the start, without the transient from rest (issue 33)."""
    from .stability import CLASSES, leading_eigenvalues
    from .steady import steady_state

    fine, z, _ = steady_state(solver, scene, resolution, {**options, "symmetry_reduction": True},
                              progress)
    found = leading_eigenvalues(fine, z, scene.ra, classes=options["eigen_classes"])
    lam, name = complex(*found["leading"]), found["leading_class"]
    parity = CLASSES[name]
    vector = _eigenvector(fine, z, scene.ra, parity, lam)
    psi_s, theta_s = fine.split(z)
    ne = fine.sym.n_even if parity > 0 else fine.sym.n_odd
    phase = np.random.default_rng(0 if progress.seed is None else progress.seed).uniform(
        0.0, 2.0 * np.pi)
    v = (np.exp(1j * phase) * vector).real  # a real perturbation: Re(e^{i phi} v)
    dpsi = fine.sym.expand(v[:ne], parity).reshape(fine.mx, fine.my)
    dtheta = fine.sym.expand(v[ne:], -parity).reshape(fine.mx, fine.my)
    scale = options["perturbation"] * np.max(np.abs(psi_s)) / max(np.max(np.abs(dpsi)), 1e-300)
    z0 = model.join(psi_s + scale * dpsi, theta_s + scale * dtheta)
    return z0, {"start": "perturbed", "eigenvalue": [lam.real, lam.imag], "class": name,
                "phase": float(phase), "perturbation": options["perturbation"]}


def _eigenvector(model, z, ra: float, parity: int, lam: complex) -> np.ndarray:
    """The eigenvector of J v = lam B v on a symmetry class, by inverse iteration from the
    eigenvalue the search found (one complex LU of J - lam B), unit length, with its largest
    entry real and positive."""
    import scipy.linalg as sl  # SciPy loads on first use (start-up: tests/test_startup.py)

    J, B = model.jacobian(z, ra, parity), model.mass(parity).toarray()
    lu = sl.lu_factor(J - lam * B, check_finite=False)
    v = np.random.default_rng(0).standard_normal(J.shape[0]) + 0j
    for _ in range(4):
        v = sl.lu_solve(lu, B @ v, check_finite=False)
        v /= np.linalg.norm(v)
    # its phase fixed (largest entry real and positive): inverse iteration leaves it set by
    # the last digits of lam, so the seeded phase of the start would not be the run's own
    big = v[np.argmax(np.abs(v))]
    return v * (abs(big) / big)
