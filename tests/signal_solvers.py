"""Test plugins that march a known hot-wall Nu signal through the shared run control
(:class:`~cavitybench.numerics.march.MarchControl`): how the limit-cycle tests give a run, a
study or a plan an answer they know exactly."""

import numpy as np

from cavitybench.api.fields import TensorGridFields
from cavitybench.api.solver import Capabilities, Solution, Solver
from cavitybench.numerics.march import MarchControl


class SignalSolver(Solver):
    """A solver whose transient run is the signal :meth:`signal` gives, one value a step of
    :meth:`step` (the cold wall equal to the hot), stopped by the run control (its end, or
    the limit cycle once settled); its fields are the conduction state on a 5 x 5 grid."""

    capabilities = Capabilities()
    resolution_meaning = "the signal's variant"
    default_resolution = 10
    min_resolution = 1
    refinement_ladder = (10, 20)

    def step(self, scene, resolution, options) -> float:
        raise NotImplementedError

    def signal(self, scene, resolution, options, dt):
        """An iterator of Nu, one value a step."""
        raise NotImplementedError

    def extra(self, scene, resolution, options) -> dict:
        """What the run records beside its history (run.extra)."""
        return {}

    def solve(self, scene, resolution, options, progress):
        ctl = MarchControl(scene, progress)
        dt = self.step(scene, resolution, options)
        t, step, nu = 0.0, 0, float("nan")
        for nu in self.signal(scene, resolution, options, dt):
            t, step = t + dt, step + 1
            ctl.record(t=t, nu_hot=nu, nu_cold=nu, kinetic_energy=0.0, max_div=0.0)
            if ctl.at_end(t):
                break
        x = np.linspace(0, 1, 5)
        T = 1 - np.meshgrid(x, x, indexing="ij")[0]
        zero = np.zeros_like(T)
        fields = TensorGridFields(x, x, {"u": zero, "v": zero, "T": T, "psi": zero, "qx": zero})
        run = ctl.run_info(step, t, 0.0, 0.0)
        run.extra.update(self.extra(scene, resolution, options))
        sol = Solution(self.name, resolution, T.size, run, nu_hot_mean=nu, nu_cold_mean=nu,
                       fields=fields)
        sol.history = ctl.history_object()
        return sol
