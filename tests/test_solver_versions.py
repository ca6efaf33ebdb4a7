"""A stored result never changes under the same solver version.

A store reuses a row whose key matches, and the key holds ``Solver.version``: a change to a
solver that moves its results but keeps its version would leave older rows in every store,
indistinguishable from new ones. This test pins each in-house solver's values on a small case
with the version that made them (``tests/data/pinned_results.json``). At the pinned version
the values must come back to ``RTOL``; at any other version the pins must be made again,
which is the moment to check that the bump was meant:

    python tests/test_solver_versions.py --pin

The external adapters are left out: their numbers depend on the installed external code.
"""

import json
import math
import sys
from pathlib import Path

import pytest

from cavitybench.api.metrics import metric_names
from cavitybench.api.scene import load_scene
from cavitybench.harness.runner import Case, run_case
from cavitybench.plugins import registry

PINS = Path(__file__).parent / "data" / "pinned_results.json"

#: The in-house solvers (the project's own plugins, external adapters aside), each on
#: dvd-1e3 at its smoke resolution: a new one fails here until it is pinned.
SOLVERS = tuple(n for n in registry.default_solvers()
                if registry.get_solver_class(n).__module__.startswith("cavitybench_solvers."))

#: How far a pinned value may move. These small runs came back bitwise with one and two
#: BLAS threads and in a fresh install (24 December 2026), so the margin is for another
#: machine's round-off; the smallest change that went unbumped (the spectral extremum
#: refinement of 23 December 2026) moved a value by 7e-8.
RTOL = 1e-9


def values(solver: str) -> dict:
    """The stored metrics of ``solver`` on the pinned case, with its version."""
    cls = registry.get_solver_class(solver)
    row, _, _ = run_case(Case(solver, load_scene("dvd-1e3"), cls.smoke_resolution), None,
                         estimate=False)
    assert row["status"] == "converged", row["reason"]
    metrics = {k: row.get(k) for k in metric_names()}
    return {"version": cls.version, "resolution": cls.smoke_resolution, "steps": row["steps"],
            "metrics": {k: v for k, v in metrics.items()
                        if isinstance(v, float) and math.isfinite(v)}}


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_solver_version_keeps_its_results(solver):
    pins = json.loads(PINS.read_text())["solvers"]
    assert solver in pins, f"{solver} has no pinned results: pin them (module docstring)"
    pinned = pins[solver]
    now = values(solver)
    assert now["version"] == pinned["version"], (
        f"{solver} is at version {now['version']}, its results were pinned at version "
        f"{pinned['version']}: pin them again (python tests/test_solver_versions.py --pin)")
    assert now["steps"] == pinned["steps"], f"{solver}: {now['steps']} steps, pinned " \
                                            f"{pinned['steps']}: bump {solver}'s version"
    moved = {k: (v, now["metrics"].get(k)) for k, v in pinned["metrics"].items()
             if now["metrics"].get(k) is None
             or abs(now["metrics"][k] - v) > RTOL * max(abs(v), 1e-3)}
    assert not moved, f"{solver} version {now['version']} gives other results than when " \
                      f"pinned (pinned, now): {moved}; bump {solver}'s version"


def pin() -> None:
    """Write the pins from the installed solvers."""
    data = {"case": "dvd-1e3 at each solver's smoke_resolution, estimate off",
            "made_by": "python tests/test_solver_versions.py --pin",
            "solvers": {s: values(s) for s in SOLVERS}}
    PINS.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__" and sys.argv[1:] == ["--pin"]:
    pin()
