"""The commands that run nothing: ``report`` (every stored study re-rendered), ``export`` (a
stored run's fields to VTK) and ``dashboard`` (saved benchmark timings)."""

from __future__ import annotations

from pathlib import Path

import click

from cavitybench.base.errors import InputError
from cavitybench.base.paths import checked_key, writable_directory
from cavitybench.cli.options import DEFAULT_STORE, DIRECTORY, FILE
from cavitybench.cli.study_options import out_option
from cavitybench.harness.store import ResultStore
from cavitybench.report.dashboard import build_dashboard, load_history
from cavitybench.report.export import check_out_path, export_vtk
from cavitybench.report.model import write_report
from cavitybench.studies.base import load_records, render


def _store(store: str) -> ResultStore:
    if not Path(store, "runs").is_dir():
        raise InputError("--store", store, "a result store: one a study wrote (`cavitybench "
                         "compare`, ...), or `cavitybench run ... --store DIR` (run stores "
                         "its run only when given --store)")
    return ResultStore(store)


@click.command("report")
@click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
              show_default=True)
@click.option("--name", "names", multiple=True,
              help="Only the study of this name (its report's file stem); repeatable.")
@out_option
def report_cmd(store, out, names):
    """Re-render every stored report (compare and each study) from the store, or those
    named, running nothing."""
    writable_directory(out, "--out")
    st = _store(store)
    records = load_records(st.root)
    if not records:
        raise InputError("--store", store, "a store with a comparison or a study (run "
                         "`cavitybench compare` first)")
    if names:
        stems = {rec.stem for rec in records}
        missing = [n for n in names if n not in stems]
        if missing:
            shown = sorted(stems)[:10]
            raise InputError("--name", missing[0], "the name of a stored study: "
                             + ", ".join(shown) + (", ..." if len(stems) > 10 else ""))
        records = [rec for rec in records if rec.stem in names]
    for rec in records:
        try:
            report = render(rec, st)
        except InputError:
            raise
        except Exception as exc:  # a record this code cannot render: the others still are
            click.echo(f"warning: study {rec.stem} ({rec.kind}) not rendered: "
                       f"{type(exc).__name__}: {exc}", err=True)
            continue
        md, html = write_report(report, Path(out), rec.stem)
        click.echo(f"wrote {md} and {html}")


@click.command("export")
@click.argument("key")
@click.option("--store", type=DIRECTORY, default=DEFAULT_STORE,
              show_default=True)
@click.option("--out", "out_path", type=FILE, default=None,
              help="Output file (default KEY.vtu); the suffix picks the format.")
def export_cmd(key, store, out_path):
    """Export a stored run's fields to VTK (meshio) for ParaView."""
    checked_key(key, "KEY")
    out = check_out_path(out_path or f"{key}.vtu")
    st = _store(store)
    if st.get(key) is None:
        raise InputError("KEY", key, f"a run key in {store} (see the runs tables; "
                         "`cavitybench run` stores its run only when given --store)")
    path, which = export_vtk(st.arrays(key), out)
    click.echo(f"wrote {path} ({which})")


@click.command("dashboard")
@click.option("--history", type=DIRECTORY, default=".benchmarks",
              show_default=True, help="pytest-benchmark storage folder (--benchmark-save).")
@out_option
@click.option("--threshold", type=float, default=1.5, show_default=True,
              help="Flag a median slower than this ratio against the previous run on the "
                   "same machine (run-to-run noise here is 10-25 %).")
def dashboard_cmd(history, out, threshold):
    """Timing dashboard from saved pytest-benchmark runs, grouped by machine."""
    runs = load_history(Path(history))
    if not runs:
        raise InputError("--history", history, "a folder with saved pytest-benchmark runs "
                         "(pytest tests/benchmarks --benchmark-enable --benchmark-save=NAME)")
    md, html = write_report(build_dashboard(runs, threshold), Path(out), "dashboard")
    click.echo(f"wrote {md} and {html}")
