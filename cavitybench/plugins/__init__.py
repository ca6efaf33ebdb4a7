"""How solvers are found: entry points, solvers files, and the registry over both.

1. :mod:`.registry`: every solver by name (``solver_names``, ``get_solver_class``,
   ``available_solvers``), each listed even when its plugin fails to import or its external
   code is missing, with the reason and the install command;
2. :mod:`.entrypoints`: the entry points of cavitybench's groups (``cavitybench.solvers``,
   ``cavitybench.studies``), read from installed metadata and kept on disk;
3. :mod:`.command`: any executable as a solver, through a TOML solvers file and a file
   protocol (JSON in, npz out).
"""
