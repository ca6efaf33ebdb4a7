"""Studies: one shape for every comparison cavitybench runs, registered by kind.

1. :mod:`.base`: :class:`~.base.Study` (cases, then execute, then render), its registry
   (:meth:`~.base.Study.from_name`, entry-point group ``cavitybench.studies``), the stored
   :class:`~.base.StudyRecord` and the :class:`~.base.Runner` that runs a study's cases;
2. :mod:`.scenes`: the scene of a study (the literature's by default) and its names;
3. one module per study: :mod:`.compare` (Table 1), :mod:`.sweep`, :mod:`.refine`,
   :mod:`.tradeoff`, :mod:`.stability`, :mod:`.transient`, :mod:`.reference` (the in-house
   reference of a scene), :mod:`.onset` (the onset of unsteadiness);
4. :mod:`.plan`: which solver and resolution meet a tolerance, from the stored studies.
"""
