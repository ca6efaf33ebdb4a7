"""Running cases: one run, many runs, where their results go, and the solver conformance kit.

1. :mod:`.runner`: one case (solver, scene, resolution, options) run and turned into a tidy
   row with its arrays; the run key;
2. :mod:`.store`: the result store (one JSON row and one npz per run, written atomically; a
   damaged file is set aside and the run recomputed);
3. :mod:`.execution`: many cases, each in a child process under a hard time limit, locally
   (``--jobs``) or on Dask; an interrupted study resumes;
4. :mod:`.startup`: what the processes cavitybench starts defer and skip at exit;
5. :mod:`.conformance`: the checks every registered solver passes (``tests/test_conformance.py``
   runs them over the registry).
"""
