"""The plugin door: everything a solver needs from cavitybench, and nothing else.

A solver plugin imports this package and, for shared numerics, :mod:`cavitybench.numerics`;
``tests/test_layers.py`` holds every plugin to that. In the order a plugin author meets it:

1. :mod:`.scene`: the case a run is asked to solve (:class:`Scene`, its presets);
2. :mod:`.solver`: the one solver interface. :class:`Solver` says what a subclass must
   implement and what it may add; :class:`Solution` and :class:`RunInfo` are what ``solve``
   returns, with a :class:`Status`; :mod:`.options`: :class:`OptionSpec` declares an option
   and its role (a :data:`PERFORMANCE` knob never changes an answer; a :data:`TIME_STEP` is
   refined);
3. :mod:`.fields`: the fields of a solution on the solver's own nodes, sampled anywhere;
4. :mod:`.metrics`: the Table 1 quantities computed from those fields;
5. :mod:`.cost`: a solver's :class:`CostModel` (time and memory before a run starts);
6. :mod:`.checkpoint`: a marching solver's saved state, from which its rerun resumes;
7. :mod:`.external`: an external program run under the run's limits (the adapters);
8. :mod:`.arrays`: the names of the arrays a run stores;
9. the errors a solver raises (defined in :mod:`cavitybench.base.errors`).

Every name below is public and stable; ``examples/plugin_template`` imports nothing else.
"""

from cavitybench.api.checkpoint import Checkpoint, rng_state, set_rng_state, subset
from cavitybench.api.cost import CostModel
from cavitybench.api.external import ProgramRun, run_program
from cavitybench.api.fields import (FieldSet, TensorGridFields, consistent_wall_nusselt,
                                    grid_fields, streamfunction_from_u, trapezoid_weights,
                                    wall_derivative)
from cavitybench.api.metrics import compute_metrics, metric_names
from cavitybench.api.options import PERFORMANCE, ROLES, TIME_STEP, OptionSpec
from cavitybench.api.scene import HORIZONTAL_WALLS, MODES, Scene, load_scene, preset_names
from cavitybench.api.solver import (Capabilities, History, Progress, RunInfo, Solution, Solver,
                                    Status)
from cavitybench.base.errors import BudgetExpired, InputError, NewtonFailure, RunFailure

__all__ = [
    "BudgetExpired", "Capabilities", "Checkpoint", "CostModel", "FieldSet", "HORIZONTAL_WALLS",
    "History", "InputError", "MODES", "NewtonFailure", "OptionSpec", "PERFORMANCE", "ProgramRun",
    "Progress", "ROLES", "RunFailure", "RunInfo", "Scene", "Solution", "Solver", "Status",
    "TIME_STEP", "TensorGridFields", "compute_metrics", "consistent_wall_nusselt", "grid_fields",
    "load_scene", "metric_names", "preset_names", "rng_state", "run_program", "set_rng_state",
    "streamfunction_from_u", "subset", "trapezoid_weights", "wall_derivative",
]
