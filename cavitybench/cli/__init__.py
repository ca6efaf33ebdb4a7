"""The command line, one module per kind of command; ``cavitybench.cli:main`` is the entry point.

1. :mod:`.app`: the ``cavitybench`` group, which imports each command when it is invoked, and
   :func:`main`, which turns bad input into one line and exit code 2;
2. :mod:`.grammar`: the one grammar of command-line values (numbers, ranges, resolutions,
   per-resolution values, choices), documented in its docstring;
3. :mod:`.options`: what every command shares (path types, default folders, :func:`given`);
4. :mod:`.study_options`: the options every study shares (execution, scene, names) and
   :func:`~.study_options.run_and_write`, the one way a study command ends;
5. the commands: :mod:`.run` (``run``, ``solvers``), :mod:`.studies` (one per study, and
   ``plan``), :mod:`.render` (``report``, ``export``, ``dashboard``: they run nothing).
"""

from cavitybench.cli.app import cli, main

__all__ = ["cli", "main"]
