"""The base layer: what every other layer may use, and which uses nothing of cavitybench.

1. :mod:`.errors`: :class:`~.errors.InputError` (bad input: one line, exit code 2) and the
   failures a run ends with (:class:`~.errors.RunFailure` and its kinds);
2. :mod:`.atomic`: the one atomic writer (temporary file in the target folder, fsync,
   rename), so that nothing is ever written half;
3. :mod:`.paths`: folders the user names, checked before any work starts; the one name check
   for every name that becomes part of a file name, and the run-key check;
4. :mod:`.tomlfile`: TOML read with every failure an input error (syntax, nesting, numbers
   beyond the float range);
5. :mod:`.formatting`: numbers as tables print them;
6. :mod:`.moved`: the flat module names of cavitybench 0.1, answered for one more release.

The layers, lowest first: base, :mod:`~cavitybench.api`, :mod:`~cavitybench.numerics`,
:mod:`~cavitybench.plugins`, :mod:`~cavitybench.analysis`, :mod:`~cavitybench.harness`,
:mod:`~cavitybench.report`, :mod:`~cavitybench.studies`, :mod:`~cavitybench.cli`; a module
imports from its own layer and the ones below it only (``tests/test_layers.py``).
"""
