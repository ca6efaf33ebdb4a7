"""One report data model, rendered to Markdown and to self-contained HTML.

A :class:`Report` is a title, an introduction, a list of :class:`Table` and a list of
:class:`Figure` (PNG bytes, made by :mod:`cavitybench.plots`); the renderers know nothing about
cavities. HTML goes through Jinja2 with autoescaping, so strings that come from scene files
cannot inject markup; figures are embedded as data URIs (the page needs no network and no
side files). Markdown links the same figures written beside it as PNG files.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import jinja2

from .atomic import write_bytes, write_text


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[str]]
    notes: list[str] = field(default_factory=list)


@dataclass
class Figure:
    title: str
    png: bytes
    caption: str = ""

    @property
    def data_uri(self) -> str:
        import base64

        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass
class Report:
    title: str
    intro: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    footer: list[str] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)


def _md_cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def figure_file(stem: str, k: int) -> str:
    return f"{stem}-fig{k + 1}.png"


def to_markdown(report: Report, stem: str = "report") -> str:
    lines = [f"# {report.title}", ""]
    for p in report.intro:
        lines += [p, ""]
    for t in report.tables:
        lines += [f"## {t.title}", ""]
        lines.append("| " + " | ".join(_md_cell(c) for c in t.columns) + " |")
        lines.append("|" + "|".join("---" for _ in t.columns) + "|")
        for r in t.rows:
            lines.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
        lines.append("")
        for n in t.notes:
            lines += [n, ""]
    for k, fig in enumerate(report.figures):
        lines += [f"## {fig.title}", "", f"![{_md_cell(fig.title)}]({figure_file(stem, k)})", ""]
        if fig.caption:
            lines += [fig.caption, ""]
    for p in report.footer:
        lines += [p, ""]
    return "\n".join(lines)


_env = jinja2.Environment(
    loader=jinja2.PackageLoader("cavitybench", "templates"),
    autoescape=jinja2.select_autoescape(["html"]),
    keep_trailing_newline=True,
)


def to_html(report: Report) -> str:
    return _env.get_template("report.html").render(report=report)


def write_report(report: Report, out_dir: Path, stem: str) -> tuple[Path, Path]:
    """Write ``stem.md`` (with its PNG figures) and ``stem.html`` into ``out_dir``, each file
    atomically."""
    out_dir = Path(out_dir)
    md, html = out_dir / f"{stem}.md", out_dir / f"{stem}.html"
    for k, fig in enumerate(report.figures):
        write_bytes(out_dir / figure_file(stem, k), fig.png)
    write_text(md, to_markdown(report, stem))
    write_text(html, to_html(report))
    return md, html
