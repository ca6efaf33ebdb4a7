"""Template plugin: the pure-conduction state as a 'solver' (exact at Ra = 0 only)."""

import numpy as np

from cavitybench.fields import TensorGridFields, trapezoid_weights
from cavitybench.solver import Capabilities, OptionSpec, RunInfo, Solution, Solver, Status


class ConductionSolver(Solver):
    name = "conduction"
    description = "template plugin: fluid at rest, T = 1 - x (exact only at Ra = 0)"
    capabilities = Capabilities(modes=("steady",), horizontal_walls=("adiabatic", "conducting"))
    resolution_meaning = "nodes per side including walls"
    default_resolution = 11
    min_resolution = 3
    refinement_ladder = (5, 9, 17)
    smoke_resolution = 5
    options = (OptionSpec("scale", 1.0, "multiplies nothing; shows how options are declared",
                          minimum=0.0),)

    def solve(self, scene, resolution, options, progress):
        x = np.linspace(0.0, 1.0, resolution)
        y = np.linspace(0.0, scene.aspect, resolution)
        X, _ = np.meshgrid(x, y, indexing="ij")
        T = 1.0 - X
        zero = np.zeros_like(T)
        fields = TensorGridFields(x, y, {"u": zero, "v": zero, "T": T, "psi": zero,
                                         "qx": np.ones_like(T)})
        nu = np.ones_like(y)
        mean = float(trapezoid_weights(y) @ nu) / scene.aspect
        return Solution(solver=self.name, resolution=resolution, h_eff=1.0 / resolution,
                        run=RunInfo(status=Status.CONVERGED, reason="closed form"),
                        nu_hot_mean=mean, nu_cold_mean=mean,
                        wall_nu={"hot": (y, nu), "cold": (y, nu.copy())}, fields=fields)
