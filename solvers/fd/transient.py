"""Transient march of the finite-difference equations, on py-pde.

The state (omega, T) lives in a py-pde ``FieldCollection`` on a ``CartesianGrid`` whose cell
centres are exactly the finite-difference nodes (the grid spans [-h/2, 1 + h/2], so its N cells
are centred on x_i = i h, walls included). py-pde supplies the adaptive Runge-Kutta integrator
(``RungeKuttaSolver``, numpy backend: no JIT), the controller and the trackers; the right-hand
side uses the same sparse operators as the steady Newton solver, so both modes discretise the
same equations and agree on the steady state. The Poisson operator for psi is factorised once
(py-pde's ``solve_poisson_equation`` would rebuild its matrix on every call).

Each evaluation: psi from lap psi = -omega (psi = 0 on the walls); wall vorticity from psi
(Thom or Jensen); then d omega/dt and dT/dt on the interior (and on adiabatic wall nodes for T).
The wall entries of omega in the state are overwritten by the wall formula before use.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from cavitybench.api import Status
from cavitybench.numerics.steady import SteadyStateMonitor

from .discretisation import VorticityStreamfunctionFD


class VorticityPDE:
    """Right-hand side and diagnostics of the marched equations (independent of py-pde)."""

    def __init__(self, op: VorticityStreamfunctionFD):
        self.op = op
        n = op.n
        A = op.A.tocsr()
        self.A_pp = A[:n, :n].tocsc()  # Mi Lap + Mb
        self.poisson = spla.splu(self.A_pp)
        self.interior = op.interior
        self.wall = ~op.interior
        self.T_evolves = ~op.dirichlet_T
        self.A_TT = A[2 * n:, 2 * n:].tocsr()

    def streamfunction(self, omega):
        rhs = np.where(self.interior, -omega, 0.0)
        return self.poisson.solve(rhs)

    def rates(self, omega, T):
        op = self.op
        psi = self.streamfunction(omega)
        om = np.where(self.interior, omega, op.W @ psi)  # wall vorticity from psi
        d_om = op.pr * (op.Lap @ om) + op.ra * op.pr * (op.Dx @ T) - op.advection(psi, om)
        d_om = np.where(self.interior, d_om, 0.0)
        d_T = (self.A_TT @ T) - op.advection(psi, T)
        d_T = np.where(self.T_evolves, d_T, 0.0)
        return d_om, d_T, psi

    def diagnostics(self, omega, T, flux):
        op, g = self.op, self.op.grid
        psi = self.streamfunction(omega)
        u, v = op.velocity(psi)
        hot, cold = op.wall_nusselt(T.reshape(g.nx, g.ny), flux)
        wy = np.full(g.ny, g.hy)
        wy[[0, -1]] /= 2
        wx = np.full(g.nx, g.hx)
        wx[[0, -1]] /= 2
        W = np.outer(wx, wy).ravel()
        div = op.Dx @ u + op.Dy @ v
        return {
            "psi": psi, "u": u, "v": v,
            "nu_hot": float(hot @ wy) / g.aspect, "nu_cold": float(cold @ wy) / g.aspect,
            "kinetic_energy": float(0.5 * W @ (u * u + v * v)),
            "max_div": float(np.max(np.abs(div[self.interior]), initial=0.0)),
        }


def march(op: VorticityStreamfunctionFD, scene, tolerance: float, flux: str, ctl,
          stop_when_steady: bool = True):
    """March from the seed's initial state (rest, T = 1 - x) with py-pde; ``ctl`` (a
    :class:`~cavitybench.numerics.march.MarchControl`) keeps the run control and the history, and ends
    with status converged when steady (``stop_when_steady``) or at t_end, timeout or diverged.

    Returns
    -------
    dict with the final ``omega``, ``T`` (flat; None after a failure), ``t_final``, ``steps``
    and the final steady-state measure ``steady_rate``.
    """
    import pde  # heavy: imported only when a transient run is asked for

    # py-pde: only for a transient run
    from pde.trackers.base import FinishedSimulation, TrackerBase

    g = op.grid
    rhs = VorticityPDE(op)
    grid = pde.CartesianGrid([[-g.hx / 2, 1 + g.hx / 2], [-g.hy / 2, g.aspect + g.hy / 2]],
                             [g.nx, g.ny])
    X0 = op.conduction_state()
    n = op.n
    state = pde.FieldCollection([
        pde.ScalarField(grid, X0[n:2 * n].reshape(g.nx, g.ny), label="omega"),
        pde.ScalarField(grid, X0[2 * n:].reshape(g.nx, g.ny), label="T"),
    ])

    class _Equations(pde.PDEBase):
        check_implementation = False

        def evolution_rate(self, state, t=0):
            d_om, d_T, _ = rhs.rates(state[0].data.ravel(), state[1].data.ravel())
            out = state.copy()
            out[0].data[:] = d_om.reshape(g.nx, g.ny)
            out[1].data[:] = d_T.reshape(g.nx, g.ny)
            return out

    monitor = SteadyStateMonitor(scene.steady_tol)

    class _Tracker(TrackerBase):
        """Records the history, applies the common steady criterion and the time budget."""

        def handle(self, field, t):
            omega, T = field[0].data.ravel(), field[1].data.ravel()
            if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(T))):
                ctl.diverged(f"non-finite values at t = {t:.6g}")
                raise FinishedSimulation("diverged")
            d = rhs.diagnostics(omega, T, flux)
            ctl.record(t=t, **{k: d[k] for k in ctl.series if k != "t"})
            steady = monitor.update(t, np.concatenate([d["u"], d["v"]]), T, d["nu_hot"])
            ctl.report(t)
            if ctl.cycle is not None and ctl.at_end(t):  # settled on the cycle asked for
                raise FinishedSimulation("periodic")
            if steady and stop_when_steady:  # a transient scene too: its history ends there
                ctl.stop(Status.CONVERGED, f"steady at t = {t:.6g}")
                raise FinishedSimulation("steady")
            if ctl.out_of_time(None, t):
                raise FinishedSimulation("timeout")

    eq = _Equations()
    solver = pde.solvers.RungeKuttaSolver(eq, backend="numpy", adaptive=True,
                                          tolerance=tolerance)
    controller = pde.Controller(solver, t_range=scene.t_end,
                                tracker=[_Tracker(interrupts=scene.history_interval)])
    times = ctl.history["t"]
    try:
        final = controller.run(state, dt=1e-6)
        if final is None:
            final = state
    except (FloatingPointError, RuntimeError, ValueError) as exc:
        ctl.diverged(f"{type(exc).__name__}: {exc}")
        return {"t_final": times[-1] if times else 0.0,
                "steps": int(solver.info.get("steps", 0)), "omega": None, "T": None,
                "steady_rate": monitor.rate}
    if ctl.status == Status.MAX_STEPS:  # no tracker stopped it: py-pde reached t_end
        ctl.stop(Status.CONVERGED, "reached t_end")
    omega, T = final[0].data.ravel().copy(), final[1].data.ravel().copy()
    if not (np.all(np.isfinite(omega)) and np.all(np.isfinite(T))):
        ctl.diverged("non-finite values")
    return {"t_final": times[-1] if times else 0.0,
            "steps": int(solver.info.get("steps", 0)), "omega": omega, "T": T,
            "steady_rate": monitor.rate}
