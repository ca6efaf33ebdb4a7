"""`cavitybench dashboard`: timing history from saved pytest-benchmark runs.

``pytest tests/benchmarks --benchmark-enable --benchmark-only -m "benchmark or not benchmark"
--benchmark-save=NAME`` leaves one JSON file per run in ``.benchmarks/<machine id>/``. The
dashboard reads them all and shows, per machine (timings from different machines are never
mixed) and per benchmark: the median time of each run across commits, the accuracy the
benchmark recorded in ``extra_info`` beside it, and a regression flag where the median grew
beyond a stated ratio against the previous run on the same machine.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

from matplotlib.ticker import MaxNLocator

from cavitybench.report.model import Figure, Report, Table
from cavitybench.report.plots import MARKERS, figure, png


@dataclass
class BenchRun:
    machine: str
    file: str
    datetime: str
    commit: str
    benchmarks: list


def load_history(folder: Path) -> list[BenchRun]:
    runs = []
    for path in sorted(Path(folder).glob("*/*.json")):
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        mi = data.get("machine_info", {})
        machine = f"{mi.get('node', '?')} ({mi.get('cpu', {}).get('brand_raw', mi.get('processor', '?'))})"
        ci = data.get("commit_info", {})
        commit = (ci.get("id") or "?")[:8] + (" (dirty)" if ci.get("dirty") else "")
        runs.append(BenchRun(machine, path.name, data.get("datetime", ""), commit,
                             data.get("benchmarks", [])))
    runs.sort(key=lambda r: (r.machine, r.datetime, r.file))
    return runs


def display_name(bench: dict) -> str:
    """A benchmark's name as the dashboard shows it: the solver it times (from its module,
    ``tests/benchmarks/test_bench_<solver>.py``), what it times, and its parameters with the
    resolution named (``fem: steady ra1e6 (resolution 30, grading cosine)``). Benchmarks
    outside that layout keep their test name."""
    full = bench.get("fullname") or bench["name"]
    module = full.split("::")[0].rsplit("/", 1)[-1].removesuffix(".py")
    test = bench["name"].split("[")[0]
    if not module.startswith("test_bench_"):
        return bench["name"]
    solver = module.removeprefix("test_bench_").replace("_", "-")
    what = re.sub(r"^test_(bench_)?", "", test).replace("_", " ")
    params = bench.get("params") or {}
    shown = [f"resolution {v}" if k in ("n", "resolution") else f"{k} {v}"
             for k, v in params.items() if k != "bound"]
    return f"{solver}: {what}" + (f" ({', '.join(shown)})" if shown else "")


def _accuracy(extra: dict) -> str:
    keys = [k for k in extra if any(w in k for w in ("err", "nu", "accuracy"))]
    return ", ".join(f"{k} {extra[k]:.4g}" if isinstance(extra[k], float) else f"{k} {extra[k]}"
                     for k in keys) or "—"


def _benchmark_rows(name: str, mine: list, threshold: float) -> tuple[list, list, int]:
    """Rows of one benchmark across the runs of one machine, its medians, its flags."""
    rows, medians, flags, prev = [], [], 0, None
    for r in mine:
        b = next((b for b in r.benchmarks if display_name(b) == name), None)
        if b is None:
            continue
        med = b["stats"]["median"]
        ratio = None if prev is None else med / prev
        flag = ratio is not None and ratio > threshold
        flags += flag
        rows.append([name, r.datetime[:19], r.commit, f"{med:.4g}", f"{b['stats']['min']:.4g}",
                     str(b["stats"]["rounds"]), "—" if ratio is None else f"{ratio:.2f}",
                     "REGRESSION" if flag else "", _accuracy(b.get("extra_info", {}))])
        medians.append(med)
        prev = med
    return rows, medians, flags


def build_dashboard(runs: list[BenchRun], threshold: float) -> Report:
    """Per machine: every benchmark's median across the saved runs, with regression flags."""
    tables, figures = [], []
    flags = 0
    for machine in sorted({r.machine for r in runs}):
        mine = [r for r in runs if r.machine == machine]
        rows, series = [], {}
        for name in sorted({display_name(b) for r in mine for b in r.benchmarks}):
            these, series[name], n = _benchmark_rows(name, mine, threshold)
            rows += these
            flags += n
        tables.append(Table(f"{machine}", ["benchmark", "run", "commit", "median s", "min s",
                                           "rounds", "ratio to previous", "flag", "accuracy"],
                            rows))
        figures.append(_trend(series, machine))
    intro = [f"{len(runs)} saved runs on {len({r.machine for r in runs})} machine(s). "
             f"Regression flag: median above {threshold:g} x the previous run of the same "
             "benchmark on the same machine (this machine's run-to-run noise is 10-25 %).",
             f"{flags} regression flag(s)."]
    return Report(title="cavitybench timing dashboard", intro=intro, tables=tables,
                  figures=figures)


def _trend(series: dict, machine: str):
    fig, ax = figure(5.0)
    for k, (name, meds) in enumerate(series.items()):
        ax.plot(range(1, len(meds) + 1), meds, lw=1, ms=4, label=name, color=f"C{k % 10}",
                marker=MARKERS[k % len(MARKERS)])
    ax.set_yscale("log")
    ax.set_xlabel("saved run (in time order)")
    ax.set_ylabel("median s")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # runs are counted, not measured
    ax.grid(alpha=0.3, which="both")
    # beside the axes, not over the data: a dashboard has a dozen benchmarks or more
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
    ax.set_title(machine)
    return Figure(f"Median time per run: {machine}", png(fig))
