"""The Lagrangian ISPH solver: particles that move with the flow, mirror walls, heat.

Light to import; the numerics (numba-compiled pair loops) load in :meth:`LagrangianISPHSolver.solve`.
The method is in :mod:`.scheme`, one run's march (steady criterion, output grid, checkpoints) in
:mod:`.march`; the shared SPH numerics (kernel, mirror rules, pair weights,
neighbour search, pair sums, shifting, moment-corrected interpolation) in :mod:`cavitybench.numerics.sph`.

Steady state under particle noise, by batch means (:class:`cavitybench.numerics.steady.BatchMeansMonitor`):
windows of dimensionless time 0.025 are batches of the hot-wall Nusselt number; the run is
steady once the mean of the last four batches differs from the mean of the four before by
less than the standard error of that difference (from the later four: a start-up transient in
the earlier ones would inflate it). The reported Nusselt numbers, profiles and
fields are averages over the last four windows; every metric carries its uncertainty at 95 %,
k batch-means standard errors (the spread of the metric over those four windows / 2, k = 3.18
the Student-t factor of four batches). A run
that reaches ``steady_max_time`` first ends as ``not_steady``, with the drift and its error.

Repeats sample the realisation noise: the first repeat of a case starts on the lattice, each
later one on the lattice jittered by 1e-6 particle spacings, drawn from the run's seed
(:data:`.march.REPEAT_JITTER`). The march is chaotic at convective Ra, so such repeats end
on independent realisations; at Ra = 1e3 they agree to about the jitter.
"""

from __future__ import annotations

from cavitybench.api import PERFORMANCE, TIME_STEP, Capabilities, CostModel, OptionSpec, Solver
from cavitybench.numerics.march import velocity_scale

#: The steady criterion of a companion started from the run it estimates: windows of half the
#: default length, so that its shortest steady span (twice four windows) is 0.1. It holds for
#: a start near the steady state only: from rest at Ra = 1e6 on 30^2 it stops at t = 0.125,
#: within the spin-up that the default criterion follows to 0.225.
STARTED_COMPANION = {"steady_window": 0.0125}

#: Cavity crossings at the a-priori velocity scale within that span, below which companions
#: start from the lattice at rest instead. A started companion begins on a fresh lattice, and
#: its Nu depends on the particles' disorder (the Cleary-Monaghan wall exchange is not
#: consistent on disordered particles): the flow must shear them into it, and carry the
#: start's differences away, first. Measured on 24 December 2026: at Ra = 1e3 on 12^2 (0.9
#: crossings) a run started from its own fields gave Nu 1.1167, against 1.1292 from rest
#: (1.1 %); 30^2 companions of 40^2 runs, started and from rest, agreed within their noise at
#: Ra = 1e5 (9 crossings) and 1e6 (30). The rule keeps a margin above 9.
STARTED_CROSSINGS = 20.0


class LagrangianISPHSolver(Solver):
    """Incompressible SPH with moving particles (projection, Cummins & Rudman 1999)."""

    name = "lagrangian-isph"
    description = ("Lagrangian ISPH: moving particles, projection with an AMG-CG pressure "
                   "solve, mirror walls, Fickian shifting; window-averaged steady state")
    # bumped whenever stored results change; the git log says what changed
    version = "5"
    capabilities = Capabilities()
    resolution_meaning = "particles per side (at cell centres, none on the walls)"
    default_resolution = 40
    min_resolution = 8
    refinement_ladder = (20, 40, 80, 160)
    #: Peak memory and wall time from the resolution (the resolution ceiling on a machine).
    cost_model = CostModel(240, 0.0073, 2.0, 5.0, 1.2e-3, 3.0,
                           fitted_to='lagrangian-isph 20, 40, 80, 160 in reports/refine-lagrangian-isph-ra1e5/1e6 (steps grow with n and with Ra)')
    smoke_resolution = 12
    # kernel-gradient-corrected operators are exact for linear fields on disordered particles:
    # first-order consistent
    formal_order = {"default": 1.0}
    # batch-means noise: three runs would not observe an order
    checks_order = False
    # to steady through AMG rebuilds and the adaptive time step (about 1 500 steps)
    determinism_case = (1e5, 20)
    thread_invariant = True  # serial numba loops, serial sparse algebra
    realisations = True  # a repeat after the first starts from a seeded jitter
    # conduction gives the lattice factor of the Cleary-Monaghan wall exchange, 1 + 8e-4 at
    # h = dx (nothing moves at Ra = 0, so the lattice stays perfect)
    conduction_tol = 2e-3
    options = (
        OptionSpec("h_ratio", 1.0, "smoothing length h / dx", minimum=0.8, maximum=2.0),
        OptionSpec("eta", 1e-3, "eta / h in the Cleary-Monaghan Laplacian (37)", minimum=0.0,
                   maximum=0.5),
        # Without it a stratified fluid at rest does not stay at rest (measured: spurious
        # velocities grow to O(1) within t = 0.02 at Ra = 1e6 on 20^2) and the cavity runs
        # lose particles through the walls: the default is on.
        OptionSpec("kernel_gradient_correction", True, "eqs. (58)-(59) on the gradient and "
                   "divergence (the PPE Laplacian stays uncorrected: symmetric)"),
        OptionSpec("dt_safety", 1.0, "safety factor on dt = min(0.25 h/U, 0.125 h^2/Pr, "
                   "0.125 h^2, 0.25 sqrt(h/|f|))", minimum=1e-3, maximum=100.0,
                   role=TIME_STEP, refine_factor=0.5, moves_answer=True),
        OptionSpec("shifting", True, "Fickian particle shifting with Taylor correction"),
        # Defaults chosen on Ra = 1e3 (t in [0.4, 0.5], Nu std over that span, mean
        # nearest-neighbour spread / dx): on 12^2 A = 2, floor 0.1 blew up at t = 0.37; on
        # 24^2 it gave Nu 1.1048 +- 0.0026, spread 0.133, while A = 6, floor 0.3 gave
        # 1.1160 +- 0.0007, spread 0.093 (reference 1.118).
        OptionSpec("shift_coefficient", 6.0, "A in D = A h max(|u|, u_floor) dt (Skillen "
                   "et al. 2013 use A in [1, 6])", minimum=0.0, maximum=20.0),
        OptionSpec("shift_cap", 0.1, "largest shift per step, in dx", minimum=0.0,
                   maximum=1.0),
        OptionSpec("shift_floor", 0.3, "velocity floor of the shifting coefficient, as a "
                   "fraction of the a-priori velocity scale 0.35 sqrt(Ra Pr)", minimum=0.0,
                   maximum=10.0),
        # performance knobs: the PPE is solved to ppe_tol whichever way. On the conformance
        # case at Ra = 1e3 the metrics agree to ~1e-10. At Ra = 1e5 the march is chaotic and
        # a knob picks another realisation, within the noise: check_knobs_against_noise.
        OptionSpec("ppe_preconditioner", "auto", "CG preconditioner for the PPE (auto: the LU "
                   "factors of a recent PPE matrix up to 6400 particles, AMG above)",
                   choices=("auto", "lu", "amg", "jacobi", "none"), role=PERFORMANCE,
                   invariance_tol=1e-8),
        OptionSpec("ppe_tol", 1e-8, "relative CG tolerance of the PPE", minimum=1e-14,
                   maximum=1e-3),
        OptionSpec("amg_reuse", 20, "steps an AMG hierarchy is reused (rebuilt earlier when "
                   "CG needs more than twice its first iteration count)", minimum=1,
                   role=PERFORMANCE, invariance_tol=1e-8, probe=(1,)),
        OptionSpec("lu_reuse", 10, "steps the LU preconditioner is reused (rebuilt earlier when "
                   "CG needs more than 40 iterations on it)", minimum=1, role=PERFORMANCE,
                   invariance_tol=1e-8, probe=(1,)),
        OptionSpec("pressure_mirror", "buoyant_midpoint", "ghost pressure: p_s + f . dr with "
                   "f at the midpoint, at the source, or a plain Neumann copy",
                   choices=("buoyant_midpoint", "buoyant_source", "neumann")),
        # Experimental: exact for linear fields on disordered particles, but measured worse
        # on the cavity (Ra = 1e3, 40^2: Nu 1.0639 against 1.1091 with eq. 37; reference
        # 1.118), and it stops conserving heat pairwise. Not the default until understood.
        OptionSpec("diffusion_laplacian", "cleary_monaghan", "Laplacian of the viscous and "
                   "heat terms: plain eq. (37) (conservative) or, experimental, eq. (37) on the "
                   "Taylor remainder (exact for linear fields on disordered particles)",
                   choices=("cleary_monaghan", "corrected")),
        # Measured without it: at Ra = 1e6 on 40^2 a particle crossed the bottom wall next to
        # the hot corner at t = 0.163 (step 6653). The reflections are counted and reported.
        OptionSpec("wall_guard", "reflect", "a particle closer than 1e-3 dx to a wall is "
                   "reflected back (counted in run.extra['wall_reflections']), or none: a "
                   "particle past a wall ends the run as diverged",
                   choices=("reflect", "none")),
        OptionSpec("density_invariance", 0.0, "gamma of the density-invariance term "
                   "gamma (C0 - C_i) / (C0 dt^2) added to the PPE source (C_i the kernel sum; "
                   "0: the divergence-free PPE alone)", minimum=0.0, maximum=1.0, added_in="1"),
        OptionSpec("steady_window", 0.025, "batch (window) length of the steady criterion "
                   "(dimensionless time)", minimum=1e-4, maximum=10.0),
        OptionSpec("steady_batches", 4, "batches in each half of the compared span (the "
                   "result averages the last half)", minimum=2, maximum=100),
        OptionSpec("steady_floor", 1e-5, "relative drift of the mean Nu that counts as none",
                   minimum=0.0, maximum=0.1),
        OptionSpec("steady_max_time", 3.0, "dimensionless time after which a steady run "
                   "that has not met the criterion ends as not_steady", minimum=1e-3),
        OptionSpec("samples_per_window", 5, "field samples averaged per window",
                   minimum=1, maximum=1000),
        OptionSpec("max_steps", 2_000_000, "time-step limit", minimum=1),
    )

    @classmethod
    def companion_start(cls, scene):
        """:data:`STARTED_COMPANION` where the flow is fast enough to disorder a started
        companion's particles within its shortest steady span (:data:`STARTED_CROSSINGS`),
        else None. From rest a companion at Ra = 1e6 runs as long as its run, about 0.25 to
        reach its steady state, and costs 30-42 % of it; started, it steadies at 0.1."""
        batches = cls.option_specs()["steady_batches"].default
        span = 2 * batches * STARTED_COMPANION["steady_window"]
        if velocity_scale(scene.ra, scene.pr) * span < STARTED_CROSSINGS:
            return None
        return dict(STARTED_COMPANION)

    def solve(self, scene, resolution, options, progress):
        from .march import ParticleMarch  # numba-compiled pair loops: loaded by a run only

        march = ParticleMarch(self.name, scene, resolution, options, progress)
        march.run()
        return march.solution()
