"""Stored studies: what a study ran, kept in the store so its report re-renders alone.

Each study command (sweep, tradeoff, stability, refine) saves a :class:`StudyRecord` as
``<store>/studies/<stem>.json``: its kind, its parameters and the run keys it shows.
``cavitybench report`` rebuilds every stored study's report from the rows and arrays in the
store, running nothing.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .report import write_text_atomic


@dataclass
class StudyRecord:
    kind: str  # "sweep" | "tradeoff" | "stability" | "refine" | "transient"
    stem: str  # report file stem
    params: dict = field(default_factory=dict)
    keys: list = field(default_factory=list)

    def save(self, store_root) -> Path:
        path = Path(store_root) / "studies" / f"{self.stem}.json"
        write_text_atomic(path, json.dumps(asdict(self), indent=1))
        return path


def load_studies(store_root) -> list[StudyRecord]:
    folder = Path(store_root) / "studies"
    if not folder.is_dir():
        return []
    return [StudyRecord(**json.loads(p.read_text())) for p in sorted(folder.glob("*.json"))]


def build(record: StudyRecord, store):
    """The report of a stored study."""
    df = store.load()
    if record.kind == "sweep":
        from .sweep import build_sweep_report

        return build_sweep_report(df, record)
    if record.kind == "tradeoff":
        from .tradeoff import build_tradeoff_report

        return build_tradeoff_report(df, record)
    if record.kind == "stability":
        from .stability import build_stability_report

        return build_stability_report(df, record, store.arrays)
    if record.kind == "transient":
        from .transient import build_transient_report

        return build_transient_report(df, record, store.arrays)
    if record.kind == "inhouse":
        from .inhouse import build_inhouse_report

        return build_inhouse_report(df, record, store.arrays, store.root)
    if record.kind == "refine":
        from .refine import build_refine_report

        return build_refine_report(df, record.params["solver"], record.params["ra"],
                                   record.keys)
    raise ValueError(f"unknown study kind {record.kind!r}")


def parse_range(text: str, field_name: str = "--ra") -> list[float]:
    """``1e3:1e8:log`` (one per decade), ``1e3:1e8:11:log`` (11 log-spaced values),
    ``0:1e3:5:lin``, or a comma-separated list."""
    import math

    from .errors import InputError

    allowed = "A:B:log (per decade), A:B:N:log, A:B:N:lin, or a comma-separated list"
    text = text.strip()
    if ":" not in text:
        try:
            return [float(t) for t in text.split(",") if t.strip()]
        except ValueError:
            raise InputError(field_name, text, allowed) from None
    parts = text.split(":")
    try:
        if len(parts) == 3 and parts[2] == "log":
            a, b = float(parts[0]), float(parts[1])
            n = int(round(math.log10(b / a))) + 1
        elif len(parts) == 4 and parts[3] in ("log", "lin"):
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
        else:
            raise ValueError
    except (ValueError, ZeroDivisionError):
        raise InputError(field_name, text, allowed) from None
    import numpy as np

    kind = parts[-1]
    if n < 1 or (kind == "log" and (a <= 0 or b <= 0)):
        raise InputError(field_name, text, allowed + " (log ranges need positive ends)")
    vals = np.geomspace(a, b, n) if kind == "log" else np.linspace(a, b, n)
    return [float(f"{v:.6g}") for v in vals]
