"""The one solver interface: what a solver declares, what it returns.

A solver is a class with declarative metadata (name, description, capabilities, what its
resolution means, its default and minimum resolution, its refinement ladder, its options) and one
method, :meth:`Solver.solve`, that turns a :class:`~cavitybench.api.scene.Scene` into a
:class:`Solution`. Solvers are found through the entry-point group ``cavitybench.solvers``
(:mod:`cavitybench.plugins.registry`); ours register exactly as a third-party package would.
"""

from __future__ import annotations

import enum
import time
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, ClassVar

import numpy as np

from cavitybench.api.checkpoint import Checkpoint
from cavitybench.api.options import PERFORMANCE, ROLES, TIME_STEP, OptionSpec
from cavitybench.api.scene import HORIZONTAL_WALLS, MODES, Scene
from cavitybench.base.errors import InputError

# The option roles and OptionSpec are defined in api.options; they stay importable from here.
__all__ = ["PERFORMANCE", "ROLES", "TIME_STEP", "Capabilities", "History", "OptionSpec",
           "Progress", "RunInfo", "Solution", "Solver", "Status"]


class Status(str, enum.Enum):
    """How a run ended. Every run ends with exactly one of these."""

    CONVERGED = "converged"  #: steady state reached (or transient run completed)
    DIVERGED = "diverged"  #: non-finite values, CFL violation, Newton/continuation failure
    MAX_STEPS = "max_steps"  #: step or iteration limit reached before convergence
    TIMEOUT = "timeout"  #: the time budget ran out
    ERROR = "error"  #: the solver raised; the reason holds the message
    SKIPPED = "skipped"  #: the solver does not support the scene; the reason says why
    UNSTEADY = "unsteady"  #: no steady state exists (sustained oscillation)
    #: a noisy march reached its time limit without meeting its steady criterion
    NOT_STEADY = "not_steady"
    #: a transient run asked for its limit cycle (output ``cycle``) that had not settled on
    #: one by t_end: growing, decaying or irregular, the reason says which
    NOT_PERIODIC = "not_periodic"

    def __str__(self):  # pragma: no cover - cosmetic
        return self.value


@dataclass(frozen=True)
class Capabilities:
    """What scenes a solver can run.

    Parameters
    ----------
    modes : tuple of str
        Subset of ``("steady", "transient")``.
    horizontal_walls : tuple of str
        Subset of ``("adiabatic", "conducting")``.
    any_aspect : bool
        Whether aspect ratios other than 1 are supported.
    """

    modes: tuple[str, ...] = MODES
    horizontal_walls: tuple[str, ...] = HORIZONTAL_WALLS
    any_aspect: bool = True

    def why_not(self, scene: Scene) -> str | None:
        """The reason the scene is not supported, or None."""
        if scene.mode not in self.modes:
            return f"mode {scene.mode!r} not supported (supports {list(self.modes)})"
        if scene.horizontal_walls not in self.horizontal_walls:
            return (
                f"horizontal_walls {scene.horizontal_walls!r} not supported "
                f"(supports {list(self.horizontal_walls)})"
            )
        if scene.aspect != 1.0 and not self.any_aspect:
            return f"aspect {scene.aspect} not supported (square cavity only)"
        return None

    def to_dict(self) -> dict:
        return {
            "modes": list(self.modes),
            "horizontal_walls": list(self.horizontal_walls),
            "any_aspect": self.any_aspect,
        }


class Progress:
    """Run control handed to :meth:`Solver.solve`: progress reports, a time budget, and where
    a long march saves its state.

    Solvers call :meth:`update` now and then and stop with status ``timeout`` once
    :meth:`expired` is true (a cooperative budget; the harness may also enforce a hard limit).
    A solver that marches for long may save its state to :attr:`checkpoint` and resume from
    it (:mod:`cavitybench.api.checkpoint`); it is off (saves nothing, finds nothing) unless the
    run goes into a store.

    Parameters
    ----------
    callback : callable, optional
        Called as ``callback(fraction, message)``, fraction in [0, 1] or None.
    time_budget : float, optional
        Seconds of wall time the solve may take.
    checkpoint : cavitybench.api.checkpoint.Checkpoint, optional
        The run's checkpoint (default: off).
    seed : int, optional
        The seed of the run's own random draws, a function of its key (set by the harness).
    repeat : int
        Which repeat of its case the run is, 0 the first (set by the harness). A solver whose
        answer is one realisation of a noisy process draws a different realisation for each
        repeat > 0 from ``seed``, so that repeats sample that noise.
    start : cavitybench.api.fields.FieldSet, optional
        Fields (u, v, T) to start from instead of the solver's own initial state (set by the
        harness for a companion of a solver that declares :meth:`Solver.companion_start`: the
        fields of the run it estimates).
    """

    def __init__(self, callback: Callable[[float | None, str], None] | None = None,
                 time_budget: float | None = None, checkpoint=None, seed: int | None = None,
                 repeat: int = 0, start=None):
        self.callback = callback
        self.time_budget = time_budget
        self.checkpoint = checkpoint if checkpoint is not None else Checkpoint(None)
        self.seed, self.repeat = seed, int(repeat)
        self.start = start
        self._start = time.perf_counter()

    def update(self, fraction: float | None = None, message: str = "") -> None:
        if self.callback is not None:
            self.callback(fraction, message)

    @property
    def deadline(self) -> float | None:
        """The time budget's end on the ``time.perf_counter()`` clock, or None."""
        return None if self.time_budget is None else self._start + self.time_budget

    def expired(self) -> bool:
        return self.time_budget is not None and (
            time.perf_counter() - self._start > self.time_budget
        )


@dataclass
class RunInfo:
    """How a run went.

    ``steps`` counts time steps or Newton iterations; ``residual`` is the final Newton residual
    norm (``residual_kind = "newton"``) or the final value of the common steady-state measure
    (``"steady_change_rate"``). Times in seconds: ``setup_s`` includes assembly and JIT
    compilation, ``warmup_s`` any start-up phase (continuation), ``solve_s`` the rest.
    """

    status: Status
    reason: str = ""
    steps: int | None = None
    residual: float | None = None
    residual_kind: str = ""
    t_final: float | None = None
    setup_s: float = 0.0
    warmup_s: float = 0.0
    solve_s: float = 0.0
    peak_memory_mb: float | None = None
    extra: dict = field(default_factory=dict)


@dataclass
class History:
    """Time history of a transient run (seed Figure 4): one entry per history sample."""

    t: np.ndarray
    nu_hot: np.ndarray
    nu_cold: np.ndarray
    kinetic_energy: np.ndarray
    max_div: np.ndarray
    #: Further solver-specific series on the same times (e.g. particle disorder).
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        out = {k: np.asarray(v, dtype=float) for k, v in vars(self).items() if k != "extra"}
        out.update({k: np.asarray(v, dtype=float) for k, v in self.extra.items()})
        return out


@dataclass
class Solution:
    """What a solver returns.

    Parameters
    ----------
    solver, resolution :
        Who made it and at which resolution.
    unknowns : int or None
        Unknowns per scalar field (nodes, particles, degrees of freedom of the temperature):
        the harness derives the effective mesh size h_eff from it
        (:func:`cavitybench.harness.runner.h_eff`).
    run : RunInfo
        Status, steps, residual, timings.
    nu_hot_mean, nu_cold_mean : float or None
        Mean Nusselt numbers on the hot and cold wall, computed by the solver with its own
        consistent discretisation (the metrics module does not re-integrate them).
    wall_nu : dict
        ``{"hot": (y, Nu(y)), "cold": (y, Nu(y))}``, local Nusselt numbers at the solver's wall
        points (heat flux into the fluid at x = 0, out of it at x = 1, both positive).
    wall_nu_function : dict
        Optional ``{"hot": f, "cold": f}``, ``f(y) -> Nu(y)`` the solver's own local Nusselt
        number between its wall points (a smooth interpolant: the spectral solver's): the
        metrics then refine Nu_max and Nu_min on it.
    fields : FieldSet or None
        The fields ``u``, ``v``, ``T``, ``psi`` (and ``qx`` = u T - dT/dx, the horizontal heat
        flux) on the solver's own nodes, with sampling (:mod:`cavitybench.api.fields`).
    history : History or None
        For transient runs.
    uncertainty : dict
        Metric -> expanded uncertainty (about 95 %: twice a standard error) of the metrics the
        solver estimates itself (a time average's batch-means error, for instance); the
        harness adds the others it can estimate.
    uncertainty_kind : dict
        Metric -> how its uncertainty was estimated.
    uncertainty_dof : dict
        Metric -> degrees of freedom of a noise uncertainty (K - 1 for K batch means): what a
        statistical comparison of two runs needs. Absent for an uncertainty that is no
        statistical estimate.
    """

    solver: str
    resolution: int
    unknowns: int | None
    run: RunInfo
    nu_hot_mean: float | None = None
    nu_cold_mean: float | None = None
    wall_nu: dict = field(default_factory=dict)
    wall_nu_function: dict = field(default_factory=dict)
    fields: Any = None
    history: History | None = None
    uncertainty: dict = field(default_factory=dict)
    uncertainty_kind: dict = field(default_factory=dict)
    uncertainty_dof: dict = field(default_factory=dict)

    @property
    def status(self) -> Status:
        return self.run.status

    @classmethod
    def failed(cls, solver: str, resolution: int, status: Status, reason: str,
               unknowns: int | None = None, **run_kwargs) -> "Solution":
        """A solution that carries only the reason it has no values (the one way to build a
        failed Solution)."""
        return cls(solver=solver, resolution=resolution, unknowns=unknowns,
                   run=RunInfo(status=Status(status), reason=reason, **run_kwargs))


class Solver(ABC):
    """Base class of every solver (ours and third parties').

    Subclasses set the class attributes below and implement :meth:`solve`. They may override
    :meth:`why_not` (for scene restrictions beyond :class:`Capabilities`).
    """

    #: Registry name (what ``--solver`` takes).
    name: ClassVar[str]
    #: One line.
    description: ClassVar[str]
    #: Bumped when a change alters results, so stored runs are not reused across it.
    version: ClassVar[str] = "1"
    capabilities: ClassVar[Capabilities] = Capabilities()
    #: What the resolution number means, e.g. "nodes per side including walls".
    resolution_meaning: ClassVar[str]
    default_resolution: ClassVar[int]
    min_resolution: ClassVar[int]
    #: Default grid-refinement ladder, coarse to fine.
    refinement_ladder: ClassVar[tuple[int, ...]]
    #: Options with their defaults and allowed values.
    options: ClassVar[tuple[OptionSpec, ...]] = ()
    #: A resolution small enough for smoke tests (conformance check).
    smoke_resolution: ClassVar[int | None] = None
    #: (Ra, resolution) of a case long enough to reach every adaptive path of the solver, run
    #: twice by the conformance check's determinism test; None: the smoke case suffices.
    determinism_case: ClassVar[tuple[float, int] | None] = None
    #: Whether the answer is bitwise independent of the thread count (checked with 1 and 2).
    thread_invariant: ClassVar[bool] = False
    #: Formal order of convergence of each metric in h_eff ("default" for the rest): what the
    #: asymptotic-range check of a refinement sets the observed order against.
    formal_order: ClassVar[dict] = {"default": 2.0}
    #: "algebraic" (errors fall as a power of h: refinements extrapolate, Richardson) or
    #: "exponential" (spectral: a ladder is refined until its two finest runs agree, and the
    #: finest run is the value, their difference its uncertainty).
    convergence: ClassVar[str] = "algebraic"
    #: Whether the solver's own Solution.uncertainty already holds the discretisation error
    #: of every metric (the spectral solver's Chebyshev tail): the harness then runs no
    #: companion (:meth:`companion_resolution`).
    estimates_discretisation: ClassVar[bool] = False
    #: Whether a run's estimate also runs the companion's own companion (h x 4: a sixteenth of
    #: the unknowns), so that three runs test the order the bar assumes
    #: (:func:`cavitybench.analysis.estimate.slow_orders`). Off for a solver whose values carry
    #: noise (a time average): the order of three noisy runs says little, and the coarse run
    #: is not cheap there.
    checks_order: ClassVar[bool] = True
    #: Whether each repeat after the first is another realisation of a noisy march, drawn
    #: from the run's seed (Lagrangian ISPH's start jitter); False: repeats are bitwise
    #: identical. The conformance check holds a solver to it. Where a realisation of the last
    #: companion diverges, the estimate tries the next one
    #: (:func:`cavitybench.harness.runner.companion_cases`).
    realisations: ClassVar[bool] = False
    #: For a node grid with the walls: its companion resolution is odd, so that the centre,
    #: where the mid-line values are read, stays a node (11 -> 7, not 6).
    odd_companion: ClassVar[bool] = False
    #: Jobs of the harness this solver is the preferred one for, where no solver is named:
    #: "reference" (the in-house reference of ``cavitybench reference``), "explore" (the
    #: cheap first refinement of ``cavitybench plan --explore``). See
    #: :func:`cavitybench.plugins.registry.preferred_solver`.
    preferred_for: ClassVar[tuple[str, ...]] = ()
    #: Whether the solver runs an external code (OpenFOAM, DOLFINx, a user's program): such a
    #: solver is left out of the default solver set of the studies (named, it runs), so the
    #: main job's defaults do not depend on what else is installed.
    external: ClassVar[bool] = False
    #: Largest |Nu - 1| the solver promises for pure conduction (Ra = 0) at its smoke
    #: resolution (conformance check): round-off for a consistent discretisation.
    conduction_tol: ClassVar[float] = 1e-8
    #: What a run costs before it starts (:class:`cavitybench.api.cost.CostModel`: peak memory and
    #: wall time from the resolution); the memory estimate is the solver's resolution ceiling
    #: on a machine. None: unknown (an external program), never refused.
    cost_model: ClassVar[Any] = None

    # ------------------------------------------------------------------ helpers
    @classmethod
    def option_specs(cls) -> dict[str, OptionSpec]:
        return {spec.name: spec for spec in cls.options}

    @classmethod
    def order_of(cls, metric: str) -> float:
        """The formal order of convergence of ``metric`` (:attr:`formal_order`)."""
        base = metric[:-5] if metric.endswith("_node") else metric
        return float(cls.formal_order.get(base, cls.formal_order["default"]))

    @classmethod
    def companion_resolution(cls, resolution: int) -> int | None:
        """The coarser resolution whose run gives this one's discretisation error estimate
        (:mod:`cavitybench.analysis.estimate`), None when there is none below it or the
        solver estimates the error itself (:attr:`estimates_discretisation`). Default: h
        doubled for an algebraic solver (``(n + 1) // 2``: 81 -> 41 nodes with the walls,
        24 -> 12 elements), 16 degrees fewer for an exponential one. Optional to override."""
        if cls.estimates_discretisation:
            return None
        n = (resolution + 1) // 2 if cls.convergence == "algebraic" else resolution - 16
        if cls.odd_companion and n % 2 == 0:
            n += 1
        n = max(n, cls.min_resolution)
        return n if n < resolution else None

    @classmethod
    def companion_start(cls, scene: Scene) -> dict | None:
        """The option values of a companion of a run of ``scene`` that starts from the
        run's fields (:attr:`Progress.start`), or None (the default): companions start from
        the solver's own initial state. For a march to a steady state whose cost is mostly
        the time to get there: a companion started from the run's fields has only to relax
        from the run's discretisation to its own, and the values given here may shorten
        its steady criterion to that. Optional to override; the conformance check holds the
        values to the solver's options."""
        return None

    @classmethod
    def options_with_role(cls, role: str) -> list[OptionSpec]:
        """The solver's options of one role (:data:`TIME_STEP`, :data:`PERFORMANCE`)."""
        return [spec for spec in cls.options if spec.role == role]

    @classmethod
    def answer_knobs(cls, options: dict) -> str:
        """The options that move the converged answer (``moves_answer``), as
        ``name=value`` text for the reports ("" if none)."""
        return ", ".join(f"{s.name}={options.get(s.name, s.default):g}"
                         if isinstance(s.default, float) else f"{s.name}={options.get(s.name)}"
                         for s in cls.options if s.moves_answer)

    @classmethod
    def time_step_option(cls) -> OptionSpec | None:
        """The option that sets the time step, or None (a solver without a march)."""
        specs = cls.options_with_role(TIME_STEP)
        return specs[0] if specs else None

    @classmethod
    def resolve_options(cls, given: dict | None = None) -> dict:
        """All options, the given ones parsed and checked, the rest at their defaults."""
        specs = cls.option_specs()
        given = dict(given or {})
        for key in given:
            if key not in specs:
                raise InputError(f"option of solver {cls.name}", key,
                                 f"one of {sorted(specs)}" if specs else "no options")
        return {k: (spec.parse(given[k]) if k in given else spec.default)
                for k, spec in specs.items()}

    @classmethod
    def key_options(cls, options: dict) -> dict:
        """The options that identify a run: all of them, except options added later
        (``OptionSpec.added_in``) while they are at their default."""
        specs = cls.option_specs()
        return {k: v for k, v in options.items()
                if not (k in specs and specs[k].added_in is not None
                        and v == specs[k].default)}

    @classmethod
    def resolution_for(cls, scene: Scene) -> int:
        """The resolution a run of ``scene`` gets when none is given: the
        :attr:`default_resolution`, unless the solver chooses it from the scene (the spectral
        solver does, from Ra, Pr and the aspect ratio)."""
        return cls.default_resolution

    @classmethod
    def check_resolution(cls, resolution) -> int:
        if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)):
            raise InputError(f"resolution of solver {cls.name}", resolution,
                             f"an integer >= {cls.min_resolution} ({cls.resolution_meaning})")
        if resolution < cls.min_resolution:
            raise InputError(f"resolution of solver {cls.name}", int(resolution),
                             f"an integer >= {cls.min_resolution} ({cls.resolution_meaning})")
        return int(resolution)

    @classmethod
    def unavailable(cls) -> str | None:
        """Why the solver cannot run on this machine (an external program it needs is
        missing: the reason says how to install it), or None. The registry lists such a
        solver as unavailable with this reason."""
        return None

    def why_not(self, scene: Scene) -> str | None:
        """The reason this solver cannot run the scene, or None."""
        return self.capabilities.why_not(scene)

    @classmethod
    def info(cls) -> dict:
        """The registry entry as plain data."""
        return {
            "name": cls.name,
            "description": cls.description,
            "version": cls.version,
            "capabilities": cls.capabilities.to_dict(),
            "resolution_meaning": cls.resolution_meaning,
            "default_resolution": cls.default_resolution,
            "resolution_from_scene": cls.resolution_for.__func__ is not
            Solver.resolution_for.__func__,
            "min_resolution": cls.min_resolution,
            "external": cls.external,
            "refinement_ladder": list(cls.refinement_ladder),
            "options": [spec.to_dict() for spec in cls.options],
            "cost_model": None if cls.cost_model is None else asdict(cls.cost_model),
        }

    # ------------------------------------------------------------------ the one method
    @abstractmethod
    def solve(self, scene: Scene, resolution: int, options: dict,
              progress: Progress) -> Solution:
        """Solve the scene at the given resolution.

        ``options`` has been through :meth:`resolve_options`, ``resolution`` through
        :meth:`check_resolution`, and the scene through :meth:`why_not`. A run that fails
        numerically returns a Solution with the matching status and reason; it does not raise.
        """

