"""Export a stored run's fields to VTK (via meshio) for ParaView.

Every run keeps its solver's own fields on the solver's own tensor grid of nodes (arrays
``x``, ``y``, ``field_*``: velocity ``u``, ``v``, temperature, stream function and whatever
else the solver gives, such as pressure or vorticity), and the picture grid of the reports
(``picture_x``, ``picture_y``, ``picture_psi``, ``picture_T``). The export writes the solver's
grid where the run has it (runs stored before every run kept its fields have only the
picture grid; the export says which it wrote) as an unstructured grid of quadrilaterals with
point data. Only the VTK formats are written: ``.vtu`` (XML, the default) and ``.vtk``
(legacy); other meshio formats need libraries cavitybench does not declare (XDMF needs
h5py), so they are refused before anything is read.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import meshio
import numpy as np

from cavitybench.api import arrays as names
from cavitybench.api.fields import TensorGridFields
from cavitybench.base.atomic import write_bytes
from cavitybench.base.errors import InputError
from cavitybench.base.paths import writable_directory

#: Suffix -> meshio file format.
FORMATS = {".vtu": "vtu", ".vtk": "vtk"}


def check_out_path(path: str | Path, field: str = "--out") -> Path:
    """``path`` as an export file: a VTK suffix and a folder that can be written; an
    InputError naming ``field`` otherwise (before any work starts)."""
    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise InputError(field, str(path), f"a file name ending in one of {sorted(FORMATS)} "
                                           "(VTK, for ParaView)")
    if p.is_dir():
        raise InputError(field, str(path), "a file name, not a folder")
    writable_directory(str(p.parent), field)
    return p


def grid_arrays(arrays: dict) -> tuple[np.ndarray, np.ndarray, dict, str]:
    """``(x, y, fields, which)``: the solver's own grid and fields where stored, else the
    picture grid; ``which`` says which (for the user)."""
    own = TensorGridFields.from_arrays(arrays)
    if own is not None:
        return own.x, own.y, {k: own[k] for k in own.names}, \
            f"the solver's own {own.x.size} x {own.y.size} nodes"
    if names.PICTURE_X in arrays:
        prefix = names.picture("")
        x, y = arrays[names.PICTURE_X], arrays[names.PICTURE_Y]
        return x, y, {k[len(prefix):]: v for k, v in arrays.items()
                      if k.startswith(prefix) and k not in (names.PICTURE_X, names.PICTURE_Y)}, \
            (f"the {x.size} x {y.size} picture grid (psi and T only: this run was stored "
             "before every run kept its solver's fields; `--force` on its study reruns it)")
    raise InputError("KEY", "(no fields)", "a run stored with fields (a run that failed "
                     "before it had a solution has none)")


def export_vtk(arrays: dict, path: Path) -> tuple[Path, str]:
    """Write the run's fields to ``path`` (format from the suffix, :data:`FORMATS`); returns
    the path and which grid was written."""
    path = check_out_path(path)
    x, y, fields, which = grid_arrays(arrays)
    nx, ny = x.size, y.size
    X, Y = np.meshgrid(x, y, indexing="ij")
    points = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange(nx * ny).reshape(nx, ny)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(),
                             idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    data = {k: np.asarray(v, float).reshape(nx * ny) for k, v in fields.items()
            if np.size(v) == nx * ny}
    if {"u", "v"} <= set(data):  # one vector for ParaView's glyphs and stream tracers
        data["velocity"] = np.column_stack([data["u"], data["v"], np.zeros(nx * ny)])
    # meshio writes to a name, so it writes inside a folder only this process can enter
    # (mkdtemp: a fresh name, mode 0700), and the one atomic writer moves the bytes into place
    work = tempfile.mkdtemp(prefix=".tmp-export-", dir=path.parent)
    try:
        inner = Path(work) / f"out{path.suffix}"
        meshio.write(str(inner), meshio.Mesh(points, [("quad", quads)], point_data=data),
                     file_format=FORMATS[path.suffix.lower()])
        write_bytes(path, inner.read_bytes())
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return path, which
