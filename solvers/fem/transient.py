"""Transient mode of the FEM solver: BDF2 (first step backward Euler) from the seed's initial
state (rest, T = 1 - x), with the same spatial discretisation as the steady mode.

Each step solves  M (3 z^{n+1} - 4 z^n + z^{n-1}) / (2 dt) + R(z^{n+1}) = 0  (M the velocity and
temperature mass matrices; the pressure is algebraic) by a chord Newton iteration: the matrix
a M + J (its free block in the steady solver's nested-dissection order) is factorised at a step's start and reused while the iteration contracts fast, and
refactorised when it does not. Stops at t_end, or earlier for a steady scene once the common
steady-state criterion holds (run control: :class:`cavitybench.numerics.march.MarchControl`).
"""

from __future__ import annotations

import numpy as np

from cavitybench.numerics.sparse_lu import SymmetricOrderLU
from cavitybench.numerics.steady import SteadyStateMonitor


def march(model, scene, dt: float, ctl, newton_tol: float = 1e-10, max_iter: int = 12):
    """March from the conduction state; ``ctl`` (a MarchControl) keeps the run control and
    the history. Returns the final state, the step count, the factorisations and the final
    steady-state measure."""
    M = model.mass_matrix()
    M_free = model.assembly.pattern_data(M)  # on the pattern of the Newton matrix
    free = model.free_order  # the unknowns in the factorised matrix's order
    z = model.conduction_state()
    z_old = None
    t, step = 0.0, 0
    monitor = SteadyStateMonitor(scene.steady_tol)
    hist_every = max(1, int(round(scene.history_interval / dt)))
    lu, factorisations = None, 0

    def record(z, R):
        hot, cold = model.nusselt(z, R)
        ctl.record(t=t, nu_hot=hot, nu_cold=cold,
                   kinetic_energy=0.5 * float(z[model.iu] @ (M[model.iu][:, model.iu]
                                                             @ z[model.iu])),
                   max_div=float(np.max(np.abs(R[model.ip]))))

    record(z, model.residual(z))
    while ctl.steps_left(step):
        bdf2 = z_old is not None
        a = 1.5 / dt if bdf2 else 1.0 / dt
        rhs_hist = (2.0 * z - 0.5 * z_old) / dt if bdf2 else z / dt
        z_new = z.copy() if not bdf2 else 2 * z - z_old  # extrapolated predictor
        converged = False
        for attempt in range(2):
            if lu is None or attempt == 1:
                lu = None  # the old factors go before the new ones come (peak memory)
                lu = SymmetricOrderLU(model.jacobian_free(z_new, a, M_free))
                factorisations += 1
            prev = np.inf
            for it in range(max_iter):
                G = M @ (a * z_new - rhs_hist) + model.residual(z_new)
                g = float(np.max(np.abs(G[free])))
                if not np.isfinite(g):
                    break
                dz = np.zeros_like(z_new)
                dz[free] = lu.solve(G[free])
                z_new -= dz
                step_norm = float(np.max(np.abs(dz)))
                if step_norm <= newton_tol * max(float(np.max(np.abs(z_new))), 1.0):
                    converged = True
                    break
                if step_norm > 0.5 * prev:  # contracting too slowly: refactorise
                    break
                prev = step_norm
            if converged:
                break
        if not converged:
            ctl.diverged(f"Newton failed at step {step + 1}, t = {t + dt:.6g}")
            break
        z_old, z = z, z_new
        step += 1
        t = step * dt
        R = model.residual(z)
        hot, _ = model.nusselt(z, R)
        steady = monitor.update(t, z[model.iu], z[model.iT], hot)
        if step % hist_every == 0:
            record(z, R)
        ctl.report(t)
        if ctl.steady(steady, t, step) or ctl.at_end(t) or ctl.out_of_time(step, t):
            break
    return {"z": z, "steps": step, "t_final": t, "factorisations": factorisations,
            "steady_rate": monitor.rate}
