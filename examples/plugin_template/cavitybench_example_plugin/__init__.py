"""Template plugin: the pure-conduction state as a 'solver' (exact at Ra = 0 only)."""

import numpy as np

from cavitybench.api import (PERFORMANCE, Capabilities, OptionSpec, RunInfo, Solution, Solver,
                             Status, TensorGridFields, trapezoid_weights)


class ConductionSolver(Solver):
    name = "conduction"
    description = "template plugin: fluid at rest, T = 1 - x (exact only at Ra = 0)"
    capabilities = Capabilities(modes=("steady",), horizontal_walls=("adiabatic", "conducting"))
    resolution_meaning = "nodes per side including walls"
    default_resolution = 11
    min_resolution = 3
    refinement_ladder = (5, 9, 17)
    smoke_resolution = 5
    conduction_tol = 1e-12  # what the conformance check holds it to at Ra = 0
    # An option's role tells the harness what it is: this one changes nothing, so it is a
    # performance knob that must leave the answer exactly as it is (checked by conformance).
    # The option that sets a time step would be role=TIME_STEP with its refine_factor.
    options = (OptionSpec("scale", 1.0, "multiplies nothing; shows how options are declared",
                          minimum=0.0, role=PERFORMANCE, invariance_tol=0.0, probe=(2.0,)),)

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
        # unknowns per scalar field: the harness derives h_eff from it
        return Solution(solver=self.name, resolution=resolution, unknowns=x.size * y.size,
                        run=RunInfo(status=Status.CONVERGED, reason="closed form"),
                        nu_hot_mean=mean, nu_cold_mean=mean,
                        wall_nu={"hot": (y, nu), "cold": (y, nu.copy())}, fields=fields)
