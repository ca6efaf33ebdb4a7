"""Figures for the reports, drawn from stored rows and arrays only (matplotlib, Agg backend).

Each function returns a :class:`cavitybench.report.model.Figure` (PNG bytes), so a report carries
its figures and re-renders them from the store without running anything:

- :func:`field_pictures`: streamlines and isotherms per solver side by side (seed Figs. 2-3);
- :func:`profiles`: mid-line T, u and v profiles per solver (seed Figs. 2-3, right panels);
- :func:`profile_differences`: each solver's mid-line and wall profiles minus the reference's,
  one panel per quantity, with the literature's extrema as points;
- :func:`speed_accuracy`: |error| against wall time, one colour per solver, one marker per Ra;
- :func:`metric_against_ra`: a metric against Ra per solver with the references overlaid;
- :func:`campaign_errors`: |error| against Ra in a grid of panels (walls x aspect ratio), one
  colour per Pr, one marker per solver, failed runs marked on the top edge;
- :func:`convergence`: |error| against h_eff per metric, log-log, with slope guides;
- :func:`pareto`: error against wall time (or memory), Pareto front marked;
- :func:`status_map`: a stability map, one coloured cell per run;
- :func:`histories`: Nu_m(t) on both walls per solver (seed Fig. 4);
- :func:`wall_nusselt`: the local Nu(y) on the hot wall per run (seed Figs. 5-8).
"""

from __future__ import annotations

import io

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FixedLocator, NullFormatter

from cavitybench.analysis.reference import PROFILES, resample
from cavitybench.api import arrays as names
from cavitybench.report.model import Figure

STATUS_COLOURS = {"converged": "#4caf50", "steady": "#4caf50", "stable": "#4caf50",
                  "unknown": "#a5d6a7", "under-resolved": "#cddc39",
                  "physically unstable": "#29b6f6", "unsteady": "#ffb300",
                  "diverged": "#e53935", "timeout": "#8e24aa", "max_steps": "#fb8c00",
                  "not_periodic": "#ffb300",
                  "error": "#424242", "skipped": "#bdbdbd", "not run": "#ffffff"}


#: Pixels per inch of every figure. With :data:`PAGE_WIDTH` the figures come out as wide as
#: the HTML report's text column (80em of 16 px), so a browser shows them at about their own
#: size and a point of font is 100/72 of a pixel.
DPI = 100
#: Width of every figure in inches: the report's column at :data:`DPI`.
PAGE_WIDTH = 12.8
#: The one style of the reports' figures. The smallest text, 9 pt, is 12.5 px at DPI.
STYLE = {"font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10,
         "xtick.labelsize": 9, "ytick.labelsize": 9, "legend.fontsize": 9,
         "figure.titlesize": 12, "figure.dpi": DPI, "savefig.dpi": DPI}


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed), in the reports' style."""
    matplotlib.use("Agg", force=True)
    matplotlib.rcParams.update(STYLE)
    return plt


def figure(height: float, rows: int = 1, cols: int = 1, **kw):
    """A new figure a page wide and ``height`` inches high, with a grid of axes."""
    # constrained layout keeps legends placed beside the axes inside the page width
    return pyplot().subplots(rows, cols, figsize=(PAGE_WIDTH, height), layout="constrained",
                             **kw)


def png(fig) -> bytes:
    """The figure as PNG bytes (and closed)."""
    plt = pyplot()
    buf = io.BytesIO()
    # no timestamp in the PNG metadata: equal inputs give equal bytes
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def field_pictures(entries: list[tuple[str, dict]], title: str) -> Figure | None:
    """Streamlines (contours of psi) and isotherms per solver.

    ``entries``: (label, arrays) with ``picture_x``, ``picture_y``, ``picture_psi``,
    ``picture_T`` (the stored picture grid of each run).
    """
    entries = [(lab, a) for lab, a in entries if names.picture("psi") in a]
    if not entries:
        return None
    n = len(entries)
    # square panels side by side, a page wide
    fig, axes = figure(2 * min(PAGE_WIDTH / n, 3.2) + 0.6, 2, n, squeeze=False)
    for k, (label, a) in enumerate(entries):
        x, y = a[names.PICTURE_X], a[names.PICTURE_Y]
        for row, (name, cmap) in enumerate(((names.picture("psi"), "viridis"),
                                            (names.picture("T"), "coolwarm"))):
            ax = axes[row, k]
            Z = a[name].T
            if name == names.picture("T"):
                levels = np.linspace(0.05, 0.95, 10)
            else:  # psi: 10 levels inside, none at the wall value 0 (integration noise)
                ext = Z.flat[np.argmax(np.abs(Z))]
                levels = np.sort(ext * np.linspace(0.05, 0.95, 10)) if ext else 10
            ax.contour(x, y, Z, levels=levels, cmap=cmap, linewidths=0.8)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(label)
        axes[0, 0].set_ylabel("streamlines")
        axes[1, 0].set_ylabel("isotherms")
    fig.suptitle(title)
    return Figure(title, png(fig), "Contours of the stream function (top; 5 % to 95 % of "
                  "its extreme) and of the temperature (bottom; 0.05 to 0.95), from each run's "
                  "stored picture grid.")


def profiles(entries: list[tuple[str, dict]], title: str) -> Figure | None:
    """Mid-line profiles: u(y) at x = 0.5, v(x) and T(x) at y = 0.5."""
    plots = ((names.profile("x0.5", "u")[0], "u at x = 0.5", "y"),
             (names.profile("y0.5", "v")[0], "v at y = 0.5", "x"),
             (names.profile("y0.5", "T")[0], "T at y = 0.5", "x"))
    entries = [(lab, a) for lab, a in entries if names.profile("x0.5", "u")[0] in a]
    if not entries:
        return None
    fig, axes = figure(4.2, 1, 3)
    for ax, (key, name, coord) in zip(axes, plots):
        for label, a in entries:
            if key in a:
                if coord == "y":
                    ax.plot(a[key], a[key + "_s"], label=label, lw=1)
                else:
                    ax.plot(a[key + "_s"], a[key], label=label, lw=1)
        ax.set_title(name)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(title)
    return Figure(title, png(fig))


#: Markers that tell solvers apart where colours are not enough (print, colour blindness).
MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*", "<", ">")


def profile_differences(entries: list, reference: dict, ref_method: str, ref_label: str,
                        literature: dict, title: str) -> Figure | None:
    """Profiles as differences from the reference: one panel per quantity of
    :data:`cavitybench.analysis.reference.PROFILES` (u(y) at x = 1/2, v(x) and T(x) at y = 1/2, the hot
    wall's Nu(y)).

    ``entries``: (label, arrays, resampling method) per run; ``reference``: arrays holding the
    reference's profiles (an in-house reference, or the comparison's own spectral run),
    resampled by ``ref_method`` and named by ``ref_label``; ``literature``: panel label ->
    [(source, position, value)], points such as de Vahl Davis's (y, u_max), drawn at value
    minus the reference there. Runs and reference are resampled on 201 uniform points over the
    reference's span (:func:`cavitybench.analysis.reference.resample`)."""
    panels = [(lab, name, coord) for lab, name, coord in PROFILES if name in reference]
    entries = [e for e in entries if any(name in e[1] for _, name, _ in panels)]
    if not panels or not entries:
        return None
    fig, axes = figure(4.4, 1, len(panels))
    axes = np.atleast_1d(axes)
    for ax, (lab, name, coord) in zip(axes, panels):
        _difference_panel(ax, lab, name, coord, entries, reference, ref_method,
                          literature.get(lab, []))
    handles, labels = _merged_legend(axes)
    fig.legend(handles, labels, loc="outside lower center", ncol=5, frameon=False)
    fig.suptitle(f"{title} (reference: {ref_label})")
    return Figure(title, png(fig))


def _difference_panel(ax, lab: str, name: str, coord: str, entries: list, reference: dict,
                      ref_method: str, points: list) -> None:
    """One panel of :func:`profile_differences`: each run's profile minus the reference's,
    and the literature's ``points`` (source, position, value) likewise."""
    s = np.asarray(reference[coord], float)
    s = np.linspace(s.min(), s.max(), 201)
    g = resample(reference, name, coord, s, ref_method)
    vertical = lab.startswith("u(") or lab.startswith("Nu(")
    for k, (label, arrays, method) in enumerate(entries):
        f = resample(arrays, name, coord, s, method)
        if f is None:
            continue
        d = f - g
        xy = (d, s) if vertical else (s, d)
        ax.plot(*xy, lw=1, marker=MARKERS[k % len(MARKERS)], markevery=(k * 3 % 20, 20),
                ms=4, label=label, color=f"C{k % 10}")
    if points:
        at = np.array([p[1] for p in points])
        offset = np.array([p[2] for p in points]) - resample(reference, name, coord, at,
                                                             ref_method)
        for j, ((source, _, _), a, o) in enumerate(zip(points, at, offset)):
            xy = (o, a) if vertical else (a, o)
            ax.plot(*xy, "k", marker="x+1234"[j % 6], ms=8, ls="none", label=source)
    (ax.axvline if vertical else ax.axhline)(0.0, color="k", lw=0.6)
    ax.set_title(f"{lab}: minus reference")
    ax.set_xlabel("difference" if vertical else coord_label(coord))
    ax.set_ylabel(coord_label(coord) if vertical else "difference")
    ax.grid(alpha=0.3)


def _merged_legend(axes) -> tuple[list, list]:
    """The legend entries of every panel, each label once, in the order first met."""
    handles, labels = axes[0].get_legend_handles_labels()
    for ax in axes[1:]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    return handles, labels


def coord_label(coord: str) -> str:
    """The axis label of a stored profile's coordinate array."""
    return "y" if coord in (names.profile("x0.5", "u")[1], names.wall_nu("hot")[1]) else "x"


def speed_accuracy(points: dict, title: str, xlabel: str = "wall time (s)",
                   ylabel: str = "|relative error of Nu|") -> Figure | None:
    """``points``: solver -> [(label, cost, |error|)]: one colour per solver, one marker per
    label (the Ra of a comparison, in the order first given), log-log."""
    points = _positive(points)
    if not points:
        return None
    fig, ax = figure(5.0)
    labels = list(dict.fromkeys(lab for pts in points.values() for lab, _, _ in pts))
    marker = {lab: MARKERS[k % len(MARKERS)] for k, lab in enumerate(labels)}
    for k, (solver, pts) in enumerate(points.items()):
        for lab, c, e in pts:
            ax.plot(c, e, marker[lab], color=f"C{k % 10}", ms=6, ls="none")
        ax.plot([], [], "o", color=f"C{k % 10}", label=solver)
    for lab in labels:
        ax.plot([], [], marker[lab], color="0.4", ls="none", label=lab)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), frameon=False)
    ax.set_title(title)
    return Figure(title, png(fig))


def _positive(points: dict) -> dict:
    """Each solver's points with a positive cost and error (all a log axis can show); the
    solvers left with none are dropped."""
    kept = {s: [(lab, c, e) for lab, c, e in pts if c and e and c > 0 and e > 0]
            for s, pts in points.items()}
    return {s: pts for s, pts in kept.items() if pts}


def metric_against_ra(series: dict, references: dict, metric: str, title: str,
                      xlabel: str = "Ra") -> Figure:
    """``series``: label -> (ra array, values); ``references``: label -> (ra, values); the x
    axis (log) is Ra, or the field ``xlabel`` names (a sweep over Pr or the aspect ratio)."""
    fig, ax = figure(5.0)
    for label, (ra, val) in series.items():
        ax.plot(ra, val, "o-", label=label, ms=4, lw=1)
    for label, (ra, val) in references.items():
        ax.plot(ra, val, "k", marker="x", ls="none", label=label, ms=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(metric)
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title)
    return Figure(title, png(fig))


#: Markers and line styles of the solvers of a campaign figure, in order.
SOLVER_STYLES = (("o", "-"), ("s", "--"), ("^", ":"), ("D", "-."), ("v", (0, (5, 1))))


def campaign_errors(panels: dict, failed: dict, rows: list, cols: list, solvers: list,
                    title: str, row_label: str, col_label: str, ylabel: str) -> Figure:
    """``panels``: (row value, col value) -> {(solver, Pr): (Ra list, |error| list)};
    ``failed``: (row value, col value) -> Ra of the runs without a state, drawn as red
    crosses on the panel's top edge. One panel per row and column value, axes shared, log-log;
    one colour per Pr, one marker and line style per solver."""
    prs = sorted({pr for series in panels.values() for _, pr in series})
    cmap = matplotlib.colormaps["viridis"]
    colour = {pr: cmap(k / max(len(prs) - 1, 1) * 0.9) for k, pr in enumerate(prs)}
    style = {s: SOLVER_STYLES[k % len(SOLVER_STYLES)] for k, s in enumerate(solvers)}
    fig, axes = figure(0.8 + 2.4 * len(rows), len(rows), len(cols), sharex=True, sharey=True,
                       squeeze=False)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            ax = axes[i][j]
            for (solver, pr), (ra, err) in sorted(panels.get((r, c), {}).items()):
                order = np.argsort(ra)
                marker, ls = style.get(solver, ("o", "-"))
                ax.plot(np.asarray(ra)[order], np.asarray(err)[order], marker=marker, ls=ls,
                        color=colour[pr], ms=3.5, lw=0.9)
            lost = failed.get((r, c), [])
            if lost:
                ax.plot(lost, [1.0] * len(lost), "x", color="#e53935", ms=6, clip_on=False,
                        transform=ax.get_xaxis_transform())
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.grid(alpha=0.3, which="both")
            ax.set_title(f"{row_label} {r}, {col_label} {c:g}", fontsize=9)
            if i == len(rows) - 1:
                ax.set_xlabel("Ra")
            if j == 0:
                ax.set_ylabel(ylabel)
    handles = ([Line2D([], [], color=colour[pr], lw=2, label=f"Pr {pr:g}") for pr in prs]
               + [Line2D([], [], color="k", marker=m, ls=ls, ms=4, label=s)
                  for s, (m, ls) in style.items()]
               + [Line2D([], [], color="#e53935", marker="x", ls="none", label="no state")])
    fig.legend(handles=handles, loc="outside right upper")
    fig.suptitle(title)
    return Figure(title, png(fig))


def convergence(series: dict, title: str) -> Figure | None:
    """``series``: label -> (h_eff array, |relative error| array); slopes 1, 2 for scale."""
    series = {k: (np.asarray(h), np.asarray(e)) for k, (h, e) in series.items()
              if len(h) and np.any(np.asarray(e) > 0)}
    if not series:
        return None
    fig, ax = figure(5.0)
    for label, (h, e) in series.items():
        ok = e > 0
        ax.plot(h[ok], e[ok], "o-", label=label, ms=4, lw=1)
    hs = np.concatenate([h for h, _ in series.values()])
    es = np.concatenate([e[e > 0] for _, e in series.values()])
    h0, e0 = hs.max(), np.median(es)
    for p in (1, 2):
        hh = np.array([hs.min(), h0])
        ax.plot(hh, e0 * (hh / h0) ** p, "k:", lw=0.8)
        ax.annotate(f"slope {p}", (hh[0], e0 * (hh[0] / h0) ** p))
    ax.set_xscale("log")
    ax.set_yscale("log")
    # the grids' own h as the x labels: a ladder spans less than a decade or two, where the
    # log axis would label its minor ticks on top of each other
    ticks = np.unique(hs)
    ax.xaxis.set_major_locator(FixedLocator(ticks))
    ax.set_xticklabels([f"{h:.3g}" for h in ticks])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("h_eff")
    ax.set_ylabel("|relative error|")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title)
    return Figure(title, png(fig))


def pareto(points: dict, front: list, title: str, xlabel: str = "wall time (s)",
           bars: dict | None = None) -> Figure:
    """``points``: solver -> (cost array, error array, resolutions); ``front``: (cost, err);
    ``bars``: solver -> (cost low/high offsets (2, n), error uncertainty (n,)) drawn as error
    bars on both axes (NaN: none)."""
    fig, ax = figure(5.0)
    for label, (c, e, res) in points.items():
        c, e = np.asarray(c, float), np.asarray(e, float)
        ok = e > 0
        line, = ax.plot(c[ok], e[ok], "o-", label=label, ms=4, lw=1)
        if bars and label in bars:
            xerr, yerr = (np.nan_to_num(np.asarray(b, float))[..., ok] for b in bars[label])
            # an error bar on a log axis may not reach below zero
            ax.errorbar(c[ok], e[ok], xerr=xerr, yerr=np.minimum(yerr, 0.999 * e[ok]),
                        fmt="none", ecolor=line.get_color(), elinewidth=0.8, capsize=2)
        for ci, ei, r in zip(c[ok], e[ok], np.asarray(res)[ok]):
            ax.annotate(str(r), (ci, ei), xytext=(2, 2), textcoords="offset points")
    if front:
        fc, fe = zip(*sorted(front))
        ax.step(fc, fe, "k--", where="post", lw=0.8, label="Pareto front")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("|relative error|")
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    ax.set_title(title)
    return Figure(title, png(fig))


#: Inches a status map's cell needs for its status written whole: "physically" at 9 pt.
CELL_TEXT_WIDTH = 0.9


def status_map(rows: list, cols: list, cells: dict, title: str, xlabel: str,
               ylabel: str, labels=None) -> Figure:
    """``cells``: (row value, col value) -> status; one coloured cell each; ``labels``:
    (row label, column label) functions of a value (default: the number)."""
    row_label, col_label = labels or (None, None)

    def text(v, fn):
        if fn is not None:
            return fn(v)
        return f"{v:g}" if isinstance(v, float) else str(v)
    plt = pyplot()
    # the cells share the page left of the legend; a status is written whole in its cell
    # where the widest word fits, and the legend names the colours always
    cell = min(2.5, (PAGE_WIDTH - 3.0) / max(len(cols), 1))
    fig, ax = plt.subplots(figsize=(2.0 + cell * len(cols), 1.2 + 0.55 * len(rows)),
                           layout="constrained")
    words = cell >= CELL_TEXT_WIDTH
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            status = cells.get((r, c), "not run")
            ax.add_patch(plt.Rectangle((j, i), 1, 1, color=STATUS_COLOURS.get(status, "#999"),
                                       ec="k", lw=0.5))
            if words:
                ax.text(j + 0.5, i + 0.5, status.replace(" ", "\n").replace("-", "-\n"),
                        ha="center", va="center", fontsize="small")
    ax.set_xlim(0, len(cols))
    ax.set_ylim(0, len(rows))
    ax.set_xticks(np.arange(len(cols)) + 0.5)
    ax.set_xticklabels([text(c, col_label) for c in cols], rotation=45)
    ax.set_yticks(np.arange(len(rows)) + 0.5)
    ax.set_yticklabels([text(r, row_label) for r in rows])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    used = sorted({s for s in cells.values()})
    ax.legend(handles=[Patch(color=STATUS_COLOURS.get(s, "#999"), label=s) for s in used],
              loc="upper left", bbox_to_anchor=(1.01, 1))
    ax.set_title(title)
    return Figure(title, png(fig))


def histories(entries: list[tuple[str, dict]], title: str) -> Figure | None:
    """Nu_m(t) on the hot (solid) and cold (dashed) wall per run (seed Fig. 4)."""
    entries = [(lab, a) for lab, a in entries if names.HISTORY_T in a and len(a[names.HISTORY_T]) > 1]
    if not entries:
        return None
    fig, ax = figure(5.0)
    for k, (label, a) in enumerate(entries):
        colour = f"C{k % 10}"
        ax.plot(a[names.HISTORY_T], a[names.HISTORY_NU_HOT], "-", color=colour, lw=1,
                label=f"{label} hot")
        ax.plot(a[names.HISTORY_T], a[names.HISTORY_NU_COLD], "--", color=colour, lw=1,
                label=f"{label} cold")
    ax.set_xlabel("t (L^2/alpha)")
    ax.set_ylabel("Nu_m")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return Figure(title, png(fig))


def wall_nusselt(entries: list[tuple[str, dict]], title: str) -> Figure | None:
    """Local Nu(y) on the hot wall per run (seed Figs. 5-8, right panels)."""
    entries = [(lab, a) for lab, a in entries if names.wall_nu("hot")[0] in a]
    if not entries:
        return None
    fig, ax = figure(5.0)
    for label, a in entries:
        ax.plot(a[names.wall_nu("hot")[0]], a[names.wall_nu("hot")[1]], label=label, lw=1)
    ax.set_xlabel("Nu(y), hot wall")
    ax.set_ylabel("y")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(title)
    return Figure(title, png(fig))


def cycle_errors(points: list[tuple[str, str, float, float]], title: str) -> Figure | None:
    """Each run that found the limit cycle as a point: its frequency error against its
    amplitude error (percent, against the reference), one colour per solver, each point
    labelled with its resolution and time step. ``points``: (solver, label, omega error,
    amplitude error) as fractions."""
    if not points:
        return None
    fig, ax = figure(5.0)
    colours = {s: f"C{k % 10}" for k, s in enumerate(dict.fromkeys(p[0] for p in points))}
    # runs on the same point (a time step that changes nothing) share one label
    spots: dict = {}
    for solver, label, e_omega, e_amp in points:
        spot = (solver, round(100 * e_omega, 3), round(100 * e_amp, 3))
        spots.setdefault(spot, []).append(label)
    for (solver, x, y), labels in spots.items():
        ax.plot(x, y, "o", color=colours[solver], label=solver)
        ax.annotate("; ".join(labels), (x, y), fontsize=7, xytext=(4, 3),
                    textcoords="offset points")
    ax.axhline(0, color="k", lw=0.6)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel("frequency error (%)")
    ax.set_ylabel("amplitude error (%)")
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    once = dict(zip(labels, handles))  # one entry per solver
    ax.legend(list(once.values()), list(once), fontsize=8)
    ax.set_title(title)
    return Figure(title, png(fig))


def cycle_waveforms(entries: list[tuple[str, str, dict]], omega: float | None,
                    title: str) -> Figure | None:
    """The hot-wall Nu over the last three periods of the reference frequency ``omega``,
    shifted so that each run's last maximum is at 0: amplitude, mean and waveform side by
    side. ``entries``: (solver, label, arrays); one colour per solver, one line style per
    entry of that solver."""
    entries = [e for e in entries if names.HISTORY_T in e[2] and len(e[2][names.HISTORY_T]) > 2]
    if not entries or not omega:
        return None
    fig, ax = figure(5.0)
    period = 2 * np.pi / omega
    colours = {s: f"C{k % 10}" for k, s in enumerate(dict.fromkeys(e[0] for e in entries))}
    styles, seen = ("-", "--", ":", "-."), {}
    for solver, label, a in entries:
        t = np.asarray(a[names.HISTORY_T], float)
        nu = np.asarray(a[names.HISTORY_NU_HOT], float)
        keep = t >= t[-1] - 3 * period
        if keep.sum() < 3:
            continue
        tk, nk = t[keep], nu[keep]
        last = tk[np.argmax(np.where(tk >= t[-1] - period, nk, -np.inf))]
        k = seen[solver] = seen.get(solver, -1) + 1
        ax.plot((tk - last) / period, nk, styles[k % len(styles)], color=colours[solver],
                lw=1, label=label)
    ax.set_xlabel("(t - t of the last maximum) / reference period")
    ax.set_ylabel("Nu_m, hot wall")
    ax.grid(alpha=0.3)
    fig.legend(*_merged_legend([ax]), loc="outside right center", fontsize=7)
    ax.set_title(title)
    return Figure(title, png(fig))


def hopf(res: dict, title: str) -> Figure | None:
    """A Hopf study (:func:`cavitybench.studies.hopf.hopf_result`): A^2 against Ra with its
    line down to zero (left), the cycle's frequency and the leading eigenvalue's against Ra
    (right); the onsets it is judged against as vertical lines."""
    pts = [q for q in res["points"] if q["amplitude"] is not None]
    if not pts:
        return None
    fig, (amp, freq) = figure(4.5, 1, 2)
    ra = np.array([q["ra"] for q in pts])
    amp.plot(ra, [q["amplitude"] ** 2 for q in pts], "o", color="C0", label="limit cycle")
    freq.plot(ra, [q["omega"] for q in pts], "o", color="C0", label="limit cycle")
    eig = [(q["ra"], abs(q["eigenvalue"][1])) for q in res["points"] if q["eigenvalue"]]
    if eig:
        freq.plot(*zip(*eig), "s", mfc="none", color="C1", label="leading eigenvalue")
    if res["ra_h"] is not None:
        x = np.linspace(min(res["ra_h"], ra.min()), ra.max(), 50)
        slope = res["slope"]
        amp.plot(x, slope * (x - res["ra_h"]), "-", color="C0", lw=1, label="A^2 line")
        freq.plot([res["ra_h"]], [res["omega_h"]], "*", color="C0", ms=10,
                  label="cycle frequency at Ra_H")
    for k, c in enumerate(res["checks"]):
        for ax in (amp, freq):
            ax.axvline(c["ra_c"], color=f"C{k + 2}", ls="--", lw=1,
                       label=f"Ra_c: {c['against']}")
        if c["omega_c"]:
            freq.plot([c["ra_c"]], [c["omega_c"]], "x", color=f"C{k + 2}", ms=9)
    amp.set_xlabel("Ra")
    amp.set_ylabel("A^2 (A: half the peak-to-peak of Nu, hot wall)")
    freq.set_xlabel("Ra")
    freq.set_ylabel("angular frequency (alpha / L^2)")
    for ax in (amp, freq):
        ax.grid(alpha=0.3)
    fig.legend(*_merged_legend([amp, freq]), loc="outside lower center", ncols=3, fontsize=7)
    amp.set_title(title)
    return Figure(title, png(fig))
