"""Reports: what a study shows, rendered to Markdown and HTML from stored results alone.

1. :mod:`.model`: the report model (:class:`Report` of :class:`Table` and :class:`Figure`)
   and its two renderings, :func:`to_markdown` and :func:`to_html` (the Jinja template in
   ``templates/``), written side by side by :func:`write_report`;
2. :mod:`.plots`: every figure, drawn from stored arrays;
3. :mod:`.dashboard`: the timing dashboard of saved pytest-benchmark runs;
4. :mod:`.export`: a stored run's fields on the solver's own nodes, to VTK.

``from cavitybench.report import Report, Table, write_report`` works as it did when this
package was one module (cavitybench 0.1).
"""

from cavitybench.report.model import (FAILED_STATUSES, Figure, Report, Table, figure_file, to_html,
                                      to_markdown, write_report)

__all__ = ["FAILED_STATUSES", "Figure", "Report", "Table", "figure_file", "to_html",
           "to_markdown", "write_report"]
