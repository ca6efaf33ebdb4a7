"""What the numbers mean: published values, in-house references, convergence, uncertainty.

1. :mod:`.literature`: the published values (``reference_data/``), with their sources and how
   far each was verified;
2. :mod:`.reference`: the in-house reference of any scene (a converged spectral ladder, or a
   Richardson extrapolation), its profiles, and :func:`~.reference.reference_for`: the
   literature where it covers a scene, else the in-house reference;
3. :mod:`.convergence`: three-grid orders, Richardson extrapolation, the asymptotic check;
4. :mod:`.uncertainty`: every value's uncertainty (its run's own, a GCI from a stored ladder,
   repeats), its verdict against the reference and how a table cell shows both.

"Literature" is always a published value; "reference" is always the in-house one.
"""
