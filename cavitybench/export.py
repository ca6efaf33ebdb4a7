"""Export stored fields to VTK (via meshio) for ParaView.

A run stored with ``outputs`` containing ``fields`` keeps its full fields on the solver's
tensor grid (arrays ``x``, ``y``, ``field_*``); every run keeps the picture grid
(``picture_x``, ``picture_y``, ``picture_psi``, ``picture_T``). The export writes the finest of
the two as an unstructured grid of quadrilaterals with point data, in any format meshio
writes (``.vtu`` by default).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import arrays as names
from .errors import InputError


def grid_arrays(arrays: dict) -> tuple[np.ndarray, np.ndarray, dict]:
    if "x" in arrays and any(k.startswith("field_") for k in arrays):
        return arrays["x"], arrays["y"], {k[6:]: v for k, v in arrays.items()
                                          if k.startswith("field_")}
    if names.PICTURE_X in arrays:
        prefix = names.picture("")
        return arrays[names.PICTURE_X], arrays[names.PICTURE_Y], {
            k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix) and
            k not in (names.PICTURE_X, names.PICTURE_Y)}
    raise InputError("run", "(no fields)", "a run stored with fields (every run since the "
                     "picture grid was added; full fields with outputs = [..., 'fields'])")


def export_vtk(arrays: dict, path: Path) -> Path:
    """Write the run's fields to ``path`` (format from the suffix); returns the path."""
    import meshio

    x, y, fields = grid_arrays(arrays)
    nx, ny = x.size, y.size
    X, Y = np.meshgrid(x, y, indexing="ij")
    points = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    idx = np.arange(nx * ny).reshape(nx, ny)
    quads = np.column_stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(),
                             idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()])
    data = {k: np.asarray(v, float).reshape(nx * ny) for k, v in fields.items()
            if np.size(v) == nx * ny}
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".tmp-{path.name}")
    meshio.write(str(tmp), meshio.Mesh(points, [("quad", quads)], point_data=data),
                 file_format=meshio.extension_to_filetypes[path.suffix][0]
                 if path.suffix in meshio.extension_to_filetypes else None)
    tmp.replace(path)
    return path
