"""The flat module names of cavitybench 0.1, kept for one release as aliases of their layers.

Two old names are packages now and answer themselves: ``cavitybench.report`` (the report layer
re-exports what the old module held) and ``cavitybench.cli`` (``main`` and ``cli``).

Before the layers had folders, every module sat directly under ``cavitybench``
(``cavitybench.solver``, ``cavitybench.fields``, ...). A third-party plugin written then still
imports: :class:`MovedFinder` answers each old name with the module now in its layer (the same
module object, so classes, registries and ``isinstance`` agree) and warns once with the new
name. New code imports the layer: :mod:`cavitybench.api` for a plugin.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import warnings

#: Old module (under ``cavitybench.``) -> its module now.
MOVED = {
    "errors": "base.errors", "atomic": "base.atomic", "formatting": "base.formatting",
    "scene": "api.scene", "solver": "api.solver", "fields": "api.fields",
    "arrays": "api.arrays", "checkpoint": "api.checkpoint", "cost": "api.cost",
    "metrics": "api.metrics", "external": "api.external",
    "newton": "numerics.newton", "eigen": "numerics.eigen", "march": "numerics.march",
    "steady": "numerics.steady", "sparse_lu": "numerics.sparse_lu", "meshes": "numerics.meshes",
    "memory": "numerics.memory", "sph": "numerics.sph",
    "registry": "plugins.registry", "entrypoints": "plugins.entrypoints",
    "command": "plugins.command",
    "convergence": "analysis.convergence", "uncertainty": "analysis.uncertainty",
    "reference": "analysis.literature", "profiles": "analysis.reference",
    "runner": "harness.runner", "execution": "harness.execution", "store": "harness.store",
    "startup": "harness.startup", "conformance": "harness.conformance",
    "plots": "report.plots", "dashboard": "report.dashboard",
    "export": "report.export",
    "study": "studies.base", "compare": "studies.compare", "sweep": "studies.sweep",
    "refine": "studies.refine", "tradeoff": "studies.tradeoff", "stability": "studies.stability",
    "transient": "studies.transient", "onset": "studies.onset", "plan": "studies.plan",
    "inhouse": "studies.reference", "grammar": "cli.grammar",
}

_PREFIX = "cavitybench."


def new_name(old: str) -> str | None:
    """The module that ``old`` (``cavitybench.solver``, ``cavitybench.sph.kernels``) is now,
    or None when ``old`` is not a moved name."""
    if not old.startswith(_PREFIX):
        return None
    head, _, tail = old[len(_PREFIX):].partition(".")
    if head not in MOVED:
        return None
    return _PREFIX + MOVED[head] + ("." + tail if tail else "")


# Plain classes: importlib.abc would import importlib.resources into every process.
class _Alias:
    def __init__(self, target: str):
        self.target = target

    def create_module(self, spec):
        # The module itself, not a copy: one module object under two names.
        return importlib.import_module(self.target)

    def exec_module(self, module):
        pass


class MovedFinder:
    """Finds the old flat names (and their submodules, ``cavitybench.sph.kernels``)."""

    def find_spec(self, fullname, path=None, target=None):
        new = new_name(fullname)
        if new is None:
            return None
        warnings.warn(f"{fullname} is now {new}; the old name goes in the next release",
                      DeprecationWarning, stacklevel=2)
        return importlib.util.spec_from_loader(fullname, _Alias(new))


def install() -> None:
    """Put the finder first on ``sys.meta_path``, once. First, because an old package name's
    submodule (``cavitybench.sph.kernels``) would otherwise be found again on disk by the path
    finder, through the package's ``__path__``, and loaded a second time."""
    if not any(isinstance(f, MovedFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, MovedFinder())
