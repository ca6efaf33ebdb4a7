"""cavitybench: a comparative benchmark for the differentially heated square cavity.

The core holds what every solver shares: the scene (one case), the solver interface and its
entry-point registry, the common steady-state criterion, the Table 1 metrics, the reference
data loader, the result store and the reports. Solvers live in plugins (group
``cavitybench.solvers``).
"""

# The one place the version is written: pyproject.toml reads it from here (a literal, so that
# no process pays for importlib.metadata to learn it).
__version__ = "0.1.0"

from cavitybench.api.scene import Scene, load_scene, preset_names
from cavitybench.api.solver import Capabilities, OptionSpec, RunInfo, Solution, Solver, Status
from cavitybench.base import moved as _moved
from cavitybench.base.errors import InputError

_moved.install()

__all__ = [
    "Capabilities",
    "InputError",
    "OptionSpec",
    "RunInfo",
    "Scene",
    "Solution",
    "Solver",
    "Status",
    "__version__",
    "load_scene",
    "preset_names",
]
