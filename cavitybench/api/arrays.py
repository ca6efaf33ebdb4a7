"""The arrays stored beside every run's row, and their names.

:func:`solution_arrays` writes them; every reader (reports, plots, references, export) uses the
names defined here, never a string of its own.

- wall Nusselt numbers: ``wall_nu_hot`` over ``wall_nu_hot_y`` (and ``cold``);
- mid-line profiles: ``profile_x0.5_u`` over ``profile_x0.5_u_s`` (u, v, T along x = 1/2) and
  ``profile_y0.5_v`` over ``profile_y0.5_v_s`` (along y = A/2), when the scene asks for
  ``profiles``;
- the picture grid: ``picture_psi`` and ``picture_T`` on ``picture_x`` x ``picture_y``
  (:data:`PICTURE_POINTS` per unit length), for the report figures;
- the history: ``history_<series>`` (``history_t``, ``history_nu_hot``, ...), for transient runs;
- the solver's own fields on its own nodes (``x``, ``y``, ``field_<name>``), for every run
  with fields (the scene's ``fields`` output is kept for old scene files and changes
  nothing more).
"""

from __future__ import annotations

import numpy as np

#: Points per unit length of the stored picture grid.
PICTURE_POINTS = 41

PICTURE_X, PICTURE_Y = "picture_x", "picture_y"
HISTORY_T, HISTORY_NU_HOT, HISTORY_NU_COLD = "history_t", "history_nu_hot", "history_nu_cold"


def wall_nu(wall: str) -> tuple[str, str]:
    """(values, coordinates) names of the local Nu on ``wall`` ("hot" or "cold")."""
    return f"wall_nu_{wall}", f"wall_nu_{wall}_y"


def profile(line: str, name: str) -> tuple[str, str]:
    """(values, coordinates) names of field ``name`` along ``line``: "x0.5" (the vertical
    mid-line x = 1/2, coordinate y) or "y0.5" (the horizontal one, coordinate x)."""
    return f"profile_{line}_{name}", f"profile_{line}_{name}_s"


def picture(name: str) -> str:
    """Name of field ``name`` on the picture grid."""
    return f"picture_{name}"


def history(series: str) -> str:
    """Name of a history series (``t``, ``nu_hot``, ``nu_cold``, ``kinetic_energy``, ...)."""
    return f"history_{series}"


def solution_arrays(scene, solution) -> dict:
    """Arrays stored beside the row of ``solution`` (a run of ``scene``)."""
    out = {}
    for wall, (y, nu) in (solution.wall_nu or {}).items():
        name, coord = wall_nu(wall)
        out[coord], out[name] = y, nu
    f = solution.fields
    if f is not None and "profiles" in scene.outputs:
        for name in ("u", "v", "T"):
            if name in f.names:
                for line, (axis, at) in (("x0.5", ("y", 0.5)), ("y0.5", ("x", scene.aspect / 2))):
                    key, coord = profile(line, name)
                    out[coord], out[key] = f.line(name, axis, at)
    if f is not None and {"psi", "T"} <= set(f.names):
        # a small uniform picture grid for the report figures (streamlines, isotherms), kept
        # with every run so that the pictures re-render from the store
        aspect = scene.aspect
        px = np.linspace(0.0, 1.0, PICTURE_POINTS)
        py = np.linspace(0.0, aspect, max(2, int(round((PICTURE_POINTS - 1) * aspect)) + 1))
        X, Y = np.meshgrid(px, py, indexing="ij")
        out[PICTURE_X], out[PICTURE_Y] = px, py
        for name in ("psi", "T"):
            out[picture(name)] = np.asarray(f.sample(name, X.ravel(), Y.ravel()),
                                            float).reshape(X.shape)
    if f is not None:
        # the solver's own fields on its own nodes, for `cavitybench export`: every run keeps
        # them (a few hundred kB compressed at the default resolutions), so the run key in a
        # report's runs table is all a user needs to look at a run in ParaView
        out.update(f.arrays())
    if solution.history is not None:
        out.update({history(k): v for k, v in solution.history.to_dict().items()})
    return out
