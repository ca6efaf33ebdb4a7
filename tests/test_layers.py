"""The layers of cavitybench, declared once: no import runs upward, and plugins use one door.

Every import is read from the source, the ones inside functions too, so a deferred import
cannot hide an edge. A layer may import its own modules and any layer below it.
"""

from __future__ import annotations

import ast
import importlib
import sys
from pathlib import Path

import pytest

from cavitybench.base.moved import MOVED, new_name

ROOT = Path(__file__).resolve().parents[1]

#: The layers, lowest first (the README's map follows this order).
LAYERS = ("base", "api", "numerics", "plugins", "analysis", "harness", "report", "studies",
          "cli")

#: What a solver plugin may import from the core: the plugin door and the shared numerics.
PLUGIN_DOOR = ("api", "numerics")


def imported_modules(path: Path, package: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in the file at ``path``, whose own dotted
    package is ``package``; ``from X import name`` counts as X.name as well as X, since the
    name may be a module."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                module = base + ("." + node.module if node.module else "")
            else:
                module = node.module
            found.append((node.lineno, module))
            found += [(node.lineno, f"{module}.{alias.name}") for alias in node.names]
    return found


def layer_of(module: str, core: Path = ROOT / "cavitybench") -> str | None:
    """The layer of a ``cavitybench`` module, None outside the core. ``cavitybench`` itself
    and the names it exports (``cavitybench.Solver``, ``cavitybench.__version__``) re-export
    the plugin door, so they count as ``api``; a module beside the layers is in no layer."""
    parts = module.split(".")
    if parts[0] != "cavitybench":
        return None
    if len(parts) == 1 or parts[1] in LAYERS:
        return parts[1] if len(parts) > 1 else "api"
    on_disk = (core / parts[1]).is_dir() or (core / f"{parts[1]}.py").is_file()
    return parts[1] if on_disk else "api"


def package_of(path: Path, root: Path, top: str) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = [top, *rel.parts]
    if parts[-1] == "__init__":
        return ".".join(parts[:-1])
    return ".".join(parts[:-1])


def upward_imports(core: Path) -> list[str]:
    """Every import in the core package at ``core`` that runs to a higher layer, or to a
    module outside every layer, as 'file:line: layer -> module'."""
    bad = []
    for path in sorted(core.rglob("*.py")):
        rel = path.relative_to(core)
        own = rel.parts[0] if len(rel.parts) > 1 else None
        if own is None:  # cavitybench/__init__.py: the facade, above nothing but api
            own = "api"
        if own not in LAYERS:
            bad.append(f"{rel}: not in a layer ({', '.join(LAYERS)})")
            continue
        for line, module in imported_modules(path, package_of(path, core, "cavitybench")):
            target = layer_of(module, core)
            if target is None:
                continue
            if target not in LAYERS:
                bad.append(f"{rel}:{line}: {module} is in no layer")
            elif LAYERS.index(target) > LAYERS.index(own):
                bad.append(f"{rel}:{line}: {own} -> {module} ({target})")
    return bad


def test_no_import_runs_upward():
    assert upward_imports(ROOT / "cavitybench") == []


def test_a_planted_upward_import_is_found(tmp_path):
    """The check can fail: a numerics module that imports the store, in a function."""
    core = tmp_path / "cavitybench"
    (core / "numerics").mkdir(parents=True)
    (core / "__init__.py").write_text("")
    (core / "numerics" / "__init__.py").write_text("")
    (core / "numerics" / "ok.py").write_text("from cavitybench.api.solver import Solver\n"
                                            "from . import other\n")
    (core / "numerics" / "bad.py").write_text(
        "def f():\n    from cavitybench.harness.store import ResultStore\n")
    (core / "numerics" / "relative.py").write_text("from ..studies import base\n")
    assert upward_imports(core) == [
        "numerics/bad.py:2: numerics -> cavitybench.harness.store (harness)",
        "numerics/bad.py:2: numerics -> cavitybench.harness.store.ResultStore (harness)",
        "numerics/relative.py:1: numerics -> cavitybench.studies (studies)",
        "numerics/relative.py:1: numerics -> cavitybench.studies.base (studies)"]


def plugin_imports(solvers: Path) -> list[str]:
    """Every import in the solver plugins at ``solvers`` that leaves the plugin door
    (cavitybench.api, cavitybench.numerics) or reaches into another plugin."""
    bad = []
    for path in sorted(solvers.rglob("*.py")):
        rel = path.relative_to(solvers)
        plugin = rel.parts[0] if len(rel.parts) > 1 else None
        package = package_of(path, solvers, "cavitybench_solvers")
        for line, module in imported_modules(path, package):
            parts = module.split(".")
            if parts[0] == "cavitybench":
                if len(parts) > 1 and parts[1] not in PLUGIN_DOOR and not (
                        len(parts) == 2 and layer_of(module) == "api"):
                    bad.append(f"{rel}:{line}: {module}")
                elif len(parts) == 1:
                    bad.append(f"{rel}:{line}: {module} (import cavitybench.api instead)")
            elif parts[0] == "cavitybench_solvers" and len(parts) > 1 and parts[1] != plugin:
                bad.append(f"{rel}:{line}: {module} (another plugin)")
    return bad


@pytest.mark.parametrize("tree", ["solvers", "examples/plugin_template"])
def test_plugins_use_only_the_door(tree):
    assert plugin_imports(ROOT / tree) == []


def test_a_plugin_reaching_past_the_door_is_found(tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "__init__.py").write_text(
        "from cavitybench.api import Solver\n"
        "from cavitybench.numerics.newton import newton_solve\n"
        "def f():\n    from cavitybench.harness.runner import run_case\n"
        "    from cavitybench_solvers.fem import FiniteElementSolver\n")
    assert plugin_imports(tmp_path) == [
        "mine/__init__.py:4: cavitybench.harness.runner",
        "mine/__init__.py:4: cavitybench.harness.runner.run_case",
        "mine/__init__.py:5: cavitybench_solvers.fem (another plugin)",
        "mine/__init__.py:5: cavitybench_solvers.fem.FiniteElementSolver (another plugin)"]


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_flat_name_is_its_module_now_with_a_warning(old, monkeypatch):
    """Plugins written against cavitybench 0.1's flat modules keep importing for one release:
    the old name is the same module object as the new one, with a DeprecationWarning."""
    monkeypatch.delitem(sys.modules, f"cavitybench.{old}", raising=False)
    with pytest.warns(DeprecationWarning, match=f"cavitybench.{old} is now"):
        module = importlib.import_module(f"cavitybench.{old}")
    assert module is importlib.import_module(new_name(f"cavitybench.{old}"))


def test_old_submodules_and_from_imports_resolve(monkeypatch):
    import cavitybench

    for name in ("cavitybench.sph", "cavitybench.sph.kernels", "cavitybench.registry"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    monkeypatch.delattr(cavitybench, "registry", raising=False)  # as in a fresh process
    with pytest.warns(DeprecationWarning):
        from cavitybench.sph.kernels import QuinticSpline
    with pytest.warns(DeprecationWarning):
        from cavitybench import registry
    from cavitybench.numerics.sph import kernels
    from cavitybench.plugins import registry as now

    assert QuinticSpline is kernels.QuinticSpline and registry is now
    assert new_name("cavitybench.api.solver") is None and new_name("numpy") is None
