"""Every report figure is readable at the HTML report's width (issue 32, item 8).

The HTML page shows each figure at the width of its text column, 80em = 1280 px in a browser
window of 1400 px (`report.html`). Each figure function is drawn here from data shaped like a
study's, including the cases that once went wrong: a log axis spanning less than a decade,
Nu(y) at Ra = 1e3, a stability map of long status names. For each one:

- every piece of text is at least 10 px high as the page shows it;
- no two tick labels of one axis overlap;
- the figure fills the column to within 15 %, or is a stability map of few cells.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest
from matplotlib.text import Text

from cavitybench.api import arrays as names
from cavitybench.report import plots

#: The report's text column in a 1400 px window: 80em of 16 px (report.html's max-width).
COLUMN_PX = 1280
#: The smallest text a reader can read comfortably, in screen pixels.
MIN_TEXT_PX = 10.0


def _png_width(data: bytes) -> int:
    """Width in pixels from a PNG's IHDR chunk."""
    return struct.unpack(">I", data[16:20])[0]


@pytest.fixture
def drawn(monkeypatch):
    """Each figure handed to ``plots.png``, drawn, with the width of its PNG."""
    seen = []
    real = plots.png

    def keep(fig):
        fig.canvas.draw()
        texts = _texts(fig)
        ticks = _tick_labels(fig)
        data = real(fig)
        seen.append((texts, ticks, _png_width(data)))
        return data
    monkeypatch.setattr(plots, "png", keep)
    return seen


def _texts(fig) -> list[tuple[str, float]]:
    return [(t.get_text(), t.get_fontsize()) for t in fig.findobj(Text)
            if t.get_visible() and t.get_text().strip()]


def _tick_labels(fig) -> list[list]:
    """Per axis of each axes: the window extents of its visible, non-empty tick labels."""
    renderer = fig.canvas.get_renderer()
    out = []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            boxes = []
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                label = tick.label1
                if (label.get_visible() and label.get_text().strip()
                        and lo - 1e-12 * abs(hi) <= tick.get_loc() <= hi + 1e-12 * abs(hi)):
                    boxes.append((label.get_text(), label.get_window_extent(renderer)))
            out.append(boxes)
    return out


def _picture(ra_like: float) -> dict:
    x = np.linspace(0, 1, 41)
    X, Y = np.meshgrid(x, x, indexing="ij")
    psi = np.sin(np.pi * X) * np.sin(np.pi * Y) * (1 + ra_like * X)
    return {names.PICTURE_X: x, names.PICTURE_Y: x, names.picture("psi"): psi,
            names.picture("T"): 1 - X + 0.1 * np.sin(np.pi * X) * np.sin(2 * np.pi * Y)}


def _profiles(shift: float) -> dict:
    s = np.linspace(0, 1, 81)
    out = {}
    for (name, coord), f in ((names.profile("x0.5", "u"), np.sin(2 * np.pi * s) * 3.6),
                             (names.profile("y0.5", "v"), -np.sin(2 * np.pi * s) * 3.7),
                             (names.profile("y0.5", "T"), 1 - s),
                             # Nu(y) at Ra = 1e3: a narrow span about 1.1
                             (names.wall_nu("hot"), 1.1 + 0.4 * np.cos(np.pi * s))):
        out[name], out[coord] = f * (1 + shift), s
    return out


SOLVERS = ("fd (81)", "fem (24)", "grid-isph (41)", "lagrangian-isph (40)", "spectral (24)")


def _draw_all() -> None:
    entries = [(lab, {**_picture(k), **_profiles(1e-3 * k)}) for k, lab in enumerate(SOLVERS)]
    plots.field_pictures(entries, "Ra = 1e3: streamlines and isotherms")
    plots.profiles(entries, "Ra = 1e3: profiles")
    plots.profile_differences([(lab, a, "polynomial") for lab, a in entries], _profiles(0.0),
                              "polynomial", "spectral 24",
                              {"u(y) at x = 0.5": [("de Vahl Davis 1983", 0.813, 3.649)]},
                              "Ra = 1e3: profiles minus the reference")
    wall = [(lab, a) for lab, a in entries]
    plots.wall_nusselt(wall, "Ra = 1e3: local Nu on the hot wall")
    # a tradeoff's costs and errors span less than a decade on each axis
    plots.speed_accuracy({s: [(f"Ra = 1e{j}", 1.0 + 0.3 * k + 0.1 * j, 0.011 + 0.002 * k * j)
                              for j in range(3, 7)] for k, s in enumerate(SOLVERS)},
                         "Speed against accuracy")
    plots.pareto({s: (np.array([1.2, 1.9, 3.1]) * (1 + k / 9), np.array([0.03, 0.02, 0.012]),
                      [21, 41, 81]) for k, s in enumerate(SOLVERS)},
                 [(1.2, 0.03), (3.1, 0.012)], "Ra = 1e5: error against wall time")
    plots.convergence({"Nu": (np.array([0.05, 0.025, 0.0125, 0.00625]),
                              np.array([0.02, 0.005, 0.0013, 0.0003])),
                       "u_max": (np.array([0.05, 0.025, 0.0125, 0.00625]),
                                 np.array([0.03, 0.01, 0.004, 0.001]))}, "Convergence")
    plots.metric_against_ra({s: (np.array([1e3, 1e4, 1e5, 1e6]),
                                 np.array([1.12, 2.24, 4.52, 8.8]) * (1 + k / 50))
                             for k, s in enumerate(SOLVERS)},
                            {"de Vahl Davis 1983": (np.array([1e3, 1e4, 1e5, 1e6]),
                                                    np.array([1.118, 2.243, 4.519, 8.8]))},
                            "Nu", "Nu against Ra")
    t = np.linspace(0, 0.3, 151)
    plots.histories([(s, {names.HISTORY_T: t, names.HISTORY_NU_HOT: 4.5 + np.exp(-t * 20),
                          names.HISTORY_NU_COLD: 4.5 - np.exp(-t * 20)}) for s in SOLVERS],
                    "Nu_m(t)")
    statuses = ("converged", "physically unstable", "under-resolved", "diverged", "max_steps",
                "timeout")
    ras = [0.0, 1e3, 1e5, 1e7, 1e8, 2e8]
    plots.status_map(list(SOLVERS), ras,
                     {(s, ra): statuses[(k + j) % len(statuses)]
                      for k, s in enumerate(SOLVERS) for j, ra in enumerate(ras)},
                     "Stability", "Ra", "solver")


def test_every_figure_is_readable_at_the_page_width(drawn):
    _draw_all()
    assert len(drawn) == 10
    for texts, ticks, width in drawn:
        scale = COLUMN_PX / width
        for text, size in texts:
            px = size * plots.DPI / 72 * scale
            assert px >= MIN_TEXT_PX, (text, size, width, px)
        for boxes in ticks:
            for (a, ba), (b, bb) in zip(boxes, boxes[1:]):
                assert not ba.overlaps(bb), f"tick labels {a!r} and {b!r} overlap"
        assert width >= 0.85 * COLUMN_PX or texts[0][0] == "Stability", width


def test_the_stability_map_writes_statuses_whole(drawn):
    plots.status_map(["fd", "fem"], [1e3, 1e8], {("fd", 1e3): "physically unstable",
                                                 ("fem", 1e8): "under-resolved"},
                     "Stability", "Ra", "solver")
    texts = [t for t, _ in drawn[0][0]]
    assert "physically\nunstable" in texts
    assert "under-\nresolved" in texts
    assert not any(t in ("phys", "unde", "stab", "dive") for t in texts)


def test_the_page_shows_figures_at_the_column_width():
    """The scale the checks above assume: each image as wide as the text column."""
    from cavitybench.report import Figure, Report, to_html
    page = to_html(Report(title="t", intro=[], tables=[],
                          figures=[Figure("f", b"\x89PNG")]))
    assert 'style="width:100%"' in page
    assert "max-width: 80em" in page
