"""One report data model, rendered to Markdown and to self-contained HTML.

A :class:`Report` is a title, an introduction, a list of :class:`Table` and a list of
:class:`Figure` (PNG bytes, made by :mod:`cavitybench.report.plots`); the renderers know nothing about
cavities. HTML goes through Jinja2 with autoescaping, so strings that come from scene files
cannot inject markup; figures are embedded as data URIs (the page needs no network and no
side files). Markdown links the same figures written beside it as PNG files; its titles and
cells are backslash-escaped (CommonMark), so a scene name or a failure reason stays text
there too (introductions and notes are the report's own Markdown and are kept as written).

Cells that carry a verdict's mark (:data:`cavitybench.analysis.uncertainty.CELL_MARKS`: an error above
10 % or 1 %, an uncertainty that does not cover the error) and cells of failed runs stand out:
coloured in HTML, bold in Markdown.
"""

from __future__ import annotations

import base64
import re
from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from cavitybench.analysis.uncertainty import CELL_MARKS
from cavitybench.api.solver import Status
from cavitybench.base.atomic import write_bytes, write_text
from cavitybench.base.paths import file_name


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


def text_table(table: Table, width: int = 30) -> list[str]:
    """A table as aligned text for the terminal: its title, then its columns padded to their
    widest cell (each cell cut to ``width`` characters)."""
    def cut(text) -> str:
        text = str(text).replace("**", "")
        return text if len(text) <= width else text[:width - 1] + "…"
    cells = [[cut(c) for c in table.columns]] + [[cut(c) for c in row] for row in table.rows]
    widths = [max(len(row[k]) for row in cells if k < len(row)) for k in range(len(cells[0]))]
    lines = [table.title]
    for row in cells:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip())
    return lines


@dataclass
class Figure:
    title: str
    png: bytes
    caption: str = ""

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass
class Report:
    title: str
    intro: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    footer: list[str] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)


#: Failed-run statuses (:class:`cavitybench.api.solver.Status`), shown like a large error where
#: they stand alone in a cell (or before ': reason'); skipped and unsteady are not failures.
FAILED_STATUSES = tuple(s.value for s in (Status.DIVERGED, Status.MAX_STEPS, Status.TIMEOUT,
                                          Status.ERROR, Status.NOT_STEADY,
                                          Status.NOT_PERIODIC))

#: ASCII punctuation that Markdown would read as markup.
_MD_SPECIAL = re.compile(r"([\\`*_{}\[\]<>#|!~])")


def md_escape(text) -> str:
    """``text`` as literal Markdown: CommonMark backslash escapes, one line."""
    return _MD_SPECIAL.sub(r"\\\1", str(text)).replace("\r", " ").replace("\n", " ")


def cell_class(text) -> str:
    """The CSS class of a cell: a verdict's mark (``bad``, ``warn``, ``uncovered``), ``bad``
    for a failed run's status (alone, or followed by ': reason'), else ''."""
    text = str(text)
    for mark, css in CELL_MARKS:
        if mark in text:
            return css
    failed = text in FAILED_STATUSES or any(text.startswith(f"{st}: ") for st in FAILED_STATUSES)
    return "bad" if failed else ""


def _md_cell(text) -> str:
    out = md_escape(text)
    return f"**{out}**" if cell_class(text) and out else out


def figure_file(stem: str, k: int) -> str:
    return f"{stem}-fig{k + 1}.png"


def to_markdown(report: Report, stem: str = "report") -> str:
    lines = [f"# {md_escape(report.title)}", ""]
    for p in report.intro:
        lines += [p, ""]
    for t in report.tables:
        lines += [f"## {md_escape(t.title)}", ""]
        lines.append("| " + " | ".join(md_escape(c) for c in t.columns) + " |")
        lines.append("|" + "|".join("---" for _ in t.columns) + "|")
        for r in t.rows:
            lines.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
        lines.append("")
        for n in t.notes:
            lines += [n, ""]
    for k, fig in enumerate(report.figures):
        lines += [f"## {md_escape(fig.title)}", "",
                  f"![{md_escape(fig.title)}]({figure_file(stem, k)})", ""]
        if fig.caption:
            lines += [fig.caption, ""]
    for p in report.footer:
        lines += [p, ""]
    return "\n".join(lines)


_env = jinja2.Environment(
    loader=jinja2.PackageLoader("cavitybench.report", "templates"),
    autoescape=jinja2.select_autoescape(["html"]),
    keep_trailing_newline=True,
)
_env.filters["cell_class"] = cell_class


def to_html(report: Report) -> str:
    marked = any(cell_class(c) for t in report.tables for r in t.rows for c in r)
    return _env.get_template("report.html").render(report=report, marked=marked)


def write_report(report: Report, out_dir: Path, stem: str) -> tuple[Path, Path]:
    """Write ``stem.md`` (with its PNG figures) and ``stem.html`` into ``out_dir``, each file
    atomically. ``stem`` passes the one name check: it may come from a stored record."""
    out_dir = Path(out_dir)
    file_name(stem, "report stem")
    md, html = out_dir / f"{stem}.md", out_dir / f"{stem}.html"
    for k, fig in enumerate(report.figures):
        write_bytes(out_dir / figure_file(stem, k), fig.png)
    write_text(md, to_markdown(report, stem))
    write_text(html, to_html(report))
    return md, html
