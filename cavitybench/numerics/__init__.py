"""Numerics shared by the solvers, written once; with :mod:`cavitybench.api` the only part of
the core a solver plugin imports.

1. :mod:`.newton`: damped Newton, continuation in Ra, the Newton options and linear solvers
   (a reused LU, or GMRES on the LU of a sparser approximation);
2. :mod:`.sparse_lu`: sparse LU with a nested-dissection order of grid unknowns;
3. :mod:`.eigen`: the shift-invert search for the rightmost eigenvalues of a steady state,
   and its options;
4. :mod:`.steady`: the common steady-state criterion, batch means for noisy marches, the
   Student-t coverage factor;
   :mod:`.periodic`: the periodic-state criterion of a transient signal (a limit cycle's
   frequency, amplitude and mean, with their spread over cycles);
5. :mod:`.march`: the run control of a time-marching solver (budget, history, stop reasons);
6. :mod:`.meshes`: the graded tensor mesh and its triangles (``fem`` and ``dolfinx`` share it);
7. :mod:`.memory`: freed memory returned to the system (peak memory is a measured cost);
8. :mod:`.sph`: the SPH numerics of both SPH solvers (kernel, mirrors, operators, pair sums).

Nothing here is imported by ``import cavitybench.numerics``: a solver loads what it uses.
"""
