"""What a run will cost before it starts: its peak memory and wall time from its size.

Each solver may declare a :class:`CostModel` (``Solver.cost_model``): power laws in the
effective resolution n = N sqrt(aspect) (N the solver's resolution; the number of points
grows as N^2 times the aspect ratio),

    memory  = base_mb + mb_coeff * n**memory_exponent          (MB)
    seconds = base_s  + s_coeff  * n**time_exponent            (wall s, one thread)

with exponents from the structure of the method (a sparse LU with nested dissection fills as
about n^2 log n; a dense LU holds n^4 numbers and costs n^6) and constants fitted to the peak
memory and wall time of stored runs on this project's 2-core machine (each model names its
runs). The memory model decides the **resolution ceiling**: a run whose estimate exceeds the
machine's physical memory is refused before any work starts (``--allow-large`` runs it
anyway). The time model gives the expected cost of a run, which orders the runs and drives the
progress estimate; it holds within a factor of about three at Ra <= 1e6 (a marching solver's
step count grows with Ra, which the model does not know), so it is never a limit. A solver
that computes eigenvalues may declare what their search adds, as a third power law.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from cavitybench.base.errors import InputError
from cavitybench.base.formatting import duration

#: The share of the machine's physical memory a run may be estimated to need.
MEMORY_SHARE = 0.9


@dataclass(frozen=True)
class CostModel:
    """Peak memory and wall time of a run as power laws in n = N sqrt(aspect)."""

    base_mb: float
    mb_coeff: float
    memory_exponent: float
    base_s: float
    s_coeff: float
    time_exponent: float
    #: the stored runs the constants were fitted to
    fitted_to: str = ""
    #: the eigenvalue search a case asking for ``eigenvalues`` adds, seconds = coeff * n**exp
    #: (0: none declared); fitted to the search that spreads its shifts, the dearer kind
    eigen_s_coeff: float = 0.0
    eigen_exponent: float = 0.0
    eigen_fitted_to: str = ""

    def memory_mb(self, resolution: int, aspect: float = 1.0) -> float:
        n = resolution * math.sqrt(aspect)
        return self.base_mb + self.mb_coeff * n ** self.memory_exponent

    def seconds(self, resolution: int, aspect: float = 1.0, eigenvalues: bool = False) -> float:
        """Wall seconds of a run; ``eigenvalues``: with its eigenvalue search."""
        n = resolution * math.sqrt(aspect)
        extra = self.eigen_s_coeff * n ** self.eigen_exponent if eigenvalues else 0.0
        return self.base_s + self.s_coeff * n ** self.time_exponent + extra

    def max_resolution(self, memory_mb: float, aspect: float = 1.0) -> int:
        """The largest N whose estimated memory fits in ``memory_mb``."""
        room = max(memory_mb - self.base_mb, 0.0)
        return int((room / self.mb_coeff) ** (1 / self.memory_exponent) / math.sqrt(aspect))


def machine_memory_mb() -> float:
    """This machine's physical memory in MB."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**20
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return math.inf


def machine_cores() -> int:
    """The cores this process may run on (its CPU affinity; the machine's count where that
    is not known)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def estimate(case) -> tuple[float, float] | None:
    """(peak MB, wall s) expected of a :class:`~cavitybench.harness.runner.Case`, or None when its
    solver declares no model (an external program)."""
    model = getattr(case.cls, "cost_model", None)
    if model is None:
        return None
    aspect = float(case.scene.aspect)
    eigen = "eigenvalues" in (case.scene.outputs or ())
    return (model.memory_mb(case.resolution, aspect),
            model.seconds(case.resolution, aspect, eigenvalues=eigen))


def expected_seconds(case, default: float = 10.0) -> float:
    """The expected wall time of a case (``default`` without a model)."""
    est = estimate(case)
    return default if est is None else est[1]


def check_affordable(cases, allow_large: bool = False, memory_mb: float | None = None) -> None:
    """Refuse, before any run, a case whose estimated peak memory exceeds
    :data:`MEMORY_SHARE` of the machine's memory (``memory_mb``: of that instead), naming the
    resolution and the largest one that fits; nothing with ``allow_large``."""
    if allow_large:
        return
    total = machine_memory_mb() if memory_mb is None else memory_mb
    room = MEMORY_SHARE * total
    for case in cases:
        est = estimate(case)
        if est is None or est[0] <= room:
            continue
        model = case.cls.cost_model
        top = model.max_resolution(room, float(case.scene.aspect))
        raise InputError(
            "--resolution", f"{case.solver_name}={case.resolution}",
            f"at most {top} for {case.solver_name} on this machine: the estimated peak memory "
            f"at {case.resolution} is {est[0] / 1024:.3g} GB of {total / 1024:.3g} GB "
            f"(expected {duration(est[1])}; cavitybench.api.cost); --allow-large runs it anyway")

