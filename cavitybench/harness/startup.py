"""Start-up and exit of the processes cavitybench starts: NumPy submodules nobody uses, loaded
on use, and no garbage collection over what is still alive at exit.

Every ``cavitybench`` command that runs or reads a case imports SciPy, and so does every
run's child process (:mod:`cavitybench.harness.execution`). SciPy (1.15 and later, through its
vendored ``array_api_compat``) clones the ``numpy`` namespace with ``from numpy import *``
when ``scipy._lib._array_api`` is imported; since NumPy 2.0 ``numpy.__all__`` names the
submodules NumPy itself loads lazily, so that star-import executes all of them: among them
``numpy.f2py`` (its Fortran parser compiles its regular expressions at import),
``numpy.testing`` (with ``unittest``), ``numpy.polynomial`` and ``numpy.ctypeslib``, which no
cavitybench command uses (``numpy.ma`` and ``numpy.random`` are used: ``np.unique`` asks
``np.ma`` whether its argument is masked, and every run seeds ``np.random``).

:func:`defer_unused_numpy_submodules` registers each of them that is not yet imported as an
:class:`importlib.util.LazyLoader` module and binds it on ``numpy``: the same module, executed
on its first attribute access (a plugin's first use of ``numpy.testing``, say) instead of at
SciPy's star-import. On the machine of issue 14 (idle, 11 interleaved rounds) that takes
the small run of issue 14 from 0.48 s to 0.42 s (``import numpy, scipy.sparse.linalg``
alone: 0.40 s). Only the processes cavitybench starts call it (``cli.main`` and the run
child); ``import cavitybench`` changes nothing in the importing process. No result depends on
it (``CAVITYBENCH_EAGER_IMPORTS=1`` turns it off, and ``tests/test_startup.py`` checks a
run's row is the same either way).

At exit, the interpreter's finalisation clears every module and runs the cyclic garbage
collector over what is left: with NumPy and SciPy loaded, some 35 000 objects, and about 35 ms
of the small run's 50 ms from its last line to the end of its process, spent on memory the
operating system takes back anyway. :func:`freeze_at_exit` moves everything alive at exit
into the collector's permanent generation (:func:`gc.freeze`), which those collections skip.
Reference counting is untouched, so clearing the modules still deallocates, and so flushes
and closes, every object no cycle holds; what a cycle holds at exit is left to the operating
system, as CPython never promised to finalise it. Exit handlers registered after it (the
run's own, a library's) run first, with the collector as usual.
"""

from __future__ import annotations

import atexit
import gc
import importlib.util
import os
import sys

#: NumPy submodules SciPy's import executes and no cavitybench command uses.
DEFERRED = ("numpy.f2py", "numpy.testing", "numpy.polynomial", "numpy.ctypeslib")

#: Set to 1 to import them as SciPy asks (for comparison, or should a plugin need it).
EAGER_ENV = "CAVITYBENCH_EAGER_IMPORTS"


def defer_unused_numpy_submodules(names=DEFERRED) -> list[str]:
    """Register the modules ``names`` (not yet imported) to execute on first attribute access.

    Returns the names deferred (none when ``CAVITYBENCH_EAGER_IMPORTS=1``, or when each is
    imported already, as in a test process).
    """
    if os.environ.get(EAGER_ENV, "") not in ("", "0"):
        return []
    deferred = []
    for name in names:
        if name in sys.modules:
            continue
        spec = importlib.util.find_spec(name)  # imports the parent (numpy), which every run needs
        if spec is None or spec.loader is None:
            continue
        spec.loader = importlib.util.LazyLoader(spec.loader)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)  # lazy: only arms the load
        parent, _, child = name.rpartition(".")
        # bound on the parent, so that ``from numpy import *`` finds it as an attribute
        # instead of importing it through numpy's module __getattr__
        setattr(sys.modules[parent], child, module)
        deferred.append(name)
    return deferred


_freeze_registered = False


def freeze_at_exit() -> None:
    """Register :func:`gc.freeze` to run at exit (once per process; see the module docstring)."""
    global _freeze_registered
    if not _freeze_registered:
        atexit.register(gc.freeze)
        _freeze_registered = True
