"""The scene: one case of the differentially heated cavity.

A scene fixes the physics and the outputs wanted; it says nothing about the method. Geometry:
the cavity [0, 1] x [0, aspect] in units of the width L; hot wall x = 0 (T = 1), cold wall
x = 1 (T = 0); horizontal walls adiabatic (dT/dy = 0) or perfectly conducting (T = 1 - x);
no slip everywhere. Equations (Boussinesq, velocity scale alpha/L, as the seed's eqs. 10-11)::

    div u = 0
    du/dt + u . grad u = -grad p + Pr lap u + Ra Pr (T - 1/2) e_y
    dT/dt + u . grad T = lap T

Gravity points in -y, so the buoyancy +Ra Pr (T - 1/2) e_y makes hot fluid rise. (The seed's
eq. (10) writes the buoyancy along the unit gravity vector, which would make hot fluid sink; its
results clearly rise at the hot wall.) The transient initial state is the seed's: fluid at rest,
T linear in x (T = 1 - x).

Scenes come from TOML files or from named presets (``dvd-1e3`` ... ``lequere-1e8``).
"""

from __future__ import annotations

import json
import math
import sys
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from cavitybench.base.errors import InputError
from cavitybench.base.tomlfile import load_toml

HORIZONTAL_WALLS = ("adiabatic", "conducting")
MODES = ("steady", "transient")
OUTPUTS = ("metrics", "profiles", "fields", "history", "eigenvalues", "cycle")
#: The outputs only a time march gives.
TRANSIENT_OUTPUTS = ("history", "cycle")

#: Keys a scene file may contain (the scripting contract; see the README).
SCENE_KEYS = (
    "ra",
    "pr",
    "aspect",
    "horizontal_walls",
    "mode",
    "t_end",
    "history_interval",
    "outputs",
    "steady_tol",
    "cycle_tol",
)


@dataclass(frozen=True)
class Scene:
    """One case of the differentially heated cavity.

    Parameters
    ----------
    ra : float
        Rayleigh number based on the width L (finite, >= 0; 0 is pure conduction).
    pr : float
        Prandtl number (> 0).
    aspect : float
        Height over width H/L (> 0).
    horizontal_walls : {"adiabatic", "conducting"}
        Top and bottom walls: dT/dy = 0, or T = 1 - x.
    mode : {"steady", "transient"}
        Whether the steady state or the time history from the seed's initial state is wanted.
    t_end : float
        Final dimensionless time of a transient run (> 0).
    history_interval : float
        Time between two recorded history samples (> 0, <= t_end).
    outputs : tuple of str
        Which of ``metrics``, ``profiles``, ``fields``, ``history``, ``eigenvalues`` are
        wanted (``eigenvalues``: the rightmost eigenvalues of the steady state's
        linearisation, from a solver that computes them; the row's ``growth_rate`` and
        ``frequency`` are the leading one's, in units alpha / L^2), ``cycle`` (transient: the
        limit cycle the hot-wall Nu settles on, :mod:`cavitybench.numerics.periodic`; a march
        stops once it has settled, and one that has not by ``t_end`` ends as
        ``not_periodic``). Every run keeps its
        solver's own fields (:func:`cavitybench.api.arrays.solution_arrays`), so ``fields``
        adds nothing; it stays valid for the scene files that name it.
    steady_tol : float
        Tolerance of the common steady-state criterion (:mod:`cavitybench.numerics.steady`): relative
        change per unit time of u, T (max norm) and of the hot-wall mean Nu.
    cycle_tol : float
        Tolerance of the periodic-state criterion (:mod:`cavitybench.numerics.periodic`), for
        the output ``cycle``: the relative agreement of the last cycles' periods, amplitudes
        and means, and the largest growth of the amplitude per cycle.
    name : str
        A label (the preset name or the file stem); not part of what determines a run.
    """

    ra: float = 1e3
    pr: float = 0.71
    aspect: float = 1.0
    horizontal_walls: str = "adiabatic"
    mode: str = "steady"
    t_end: float = 1.0
    history_interval: float = 0.01
    outputs: tuple[str, ...] = ("metrics", "profiles")
    steady_tol: float = 1e-5
    cycle_tol: float = 1e-4
    name: str = field(default="custom", compare=False)

    def __post_init__(self):
        _check_number("ra", self.ra, lambda v: v >= 0, "a finite number >= 0")
        _check_number("pr", self.pr, lambda v: v > 0, "a finite number > 0")
        _check_number("aspect", self.aspect, lambda v: v > 0, "a finite number > 0")
        _check_number("t_end", self.t_end, lambda v: v > 0, "a finite number > 0")
        _check_number(
            "history_interval",
            self.history_interval,
            lambda v: 0 < v <= self.t_end,
            f"a finite number > 0 and <= t_end ({self.t_end})",
        )
        _check_number("steady_tol", self.steady_tol, lambda v: v > 0, "a finite number > 0")
        _check_number("cycle_tol", self.cycle_tol, lambda v: 0 < v < 1,
                      "a finite number in (0, 1)")
        _check_choice("horizontal_walls", self.horizontal_walls, HORIZONTAL_WALLS)
        _check_choice("mode", self.mode, MODES)
        outputs = self.outputs
        if isinstance(outputs, str) or not isinstance(outputs, (list, tuple)):
            raise InputError("outputs", outputs, f"a list drawn from {list(OUTPUTS)}")
        for item in outputs:
            _check_choice("outputs", item, OUTPUTS)
        if "history" in outputs and self.mode != "transient":
            raise InputError("outputs", list(outputs), "'history' only with mode = 'transient'")
        if "cycle" in outputs and self.mode != "transient":
            raise InputError("outputs", list(outputs), "'cycle' only with mode = 'transient' "
                             "(the limit cycle of a transient run)")
        if "eigenvalues" in outputs and self.mode != "steady":
            raise InputError("outputs", list(outputs), "'eigenvalues' only with mode = 'steady' "
                             "(the linear stability of the steady state)")
        # Floats and a canonical, duplicate-free order make equal scenes hash equal.
        object.__setattr__(self, "outputs", tuple(o for o in OUTPUTS if o in outputs))
        for key in ("ra", "pr", "aspect", "t_end", "history_interval", "steady_tol",
                    "cycle_tol"):
            object.__setattr__(self, key, float(getattr(self, key)))

    # ------------------------------------------------------------------ conversion
    def to_dict(self) -> dict:
        """The scene as plain data (the keys of a scene file, plus ``name``)."""
        data = asdict(self)
        data["outputs"] = list(self.outputs)
        return data

    def key_dict(self) -> dict:
        """What determines a run: every field but the label."""
        data = self.to_dict()
        data.pop("name")
        if self.mode == "steady":  # transient-only settings do not change a steady result
            data.pop("t_end")
            data.pop("history_interval")
        if "cycle" not in self.outputs:  # only a run that looks for a limit cycle uses it
            data.pop("cycle_tol")
        return data

    def key(self) -> str:
        """Canonical JSON of :meth:`key_dict`, for content hashing."""
        return json.dumps(self.key_dict(), sort_keys=True)

    def with_(self, **changes) -> "Scene":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    @property
    def buoyancy(self) -> float:
        """Ra Pr, the coefficient of (T - 1/2) in the momentum equation."""
        return self.ra * self.pr

    @classmethod
    def from_dict(cls, data: dict, name: str = "custom", source: str = "scene") -> "Scene":
        """Build a scene from a mapping, refusing unknown keys and wrong types."""
        if not isinstance(data, dict):
            raise InputError(source, data, "a table of scene keys")
        unknown = sorted(set(data) - set(SCENE_KEYS))
        if unknown:
            raise InputError(f"{source} key", unknown[0], f"one of {list(SCENE_KEYS)}")
        kwargs = dict(data)
        for key in ("horizontal_walls", "mode"):
            if key in kwargs and not isinstance(kwargs[key], str):
                raise InputError(key, kwargs[key], "a string")
        if "outputs" in kwargs:
            kwargs["outputs"] = _as_output_list(kwargs["outputs"])
        return cls(**kwargs, name=name)


def _check_number(name, value, ok, allowed):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(name, value, allowed)
    if isinstance(value, int) and abs(value) > sys.float_info.max:  # no float holds it
        raise InputError(name, f"an integer of {len(str(abs(value)))} digits", allowed)
    if not math.isfinite(value) or not ok(value):
        raise InputError(name, value, allowed)


def _check_choice(name, value, choices):
    if not isinstance(value, str) or value not in choices:
        raise InputError(name, value, f"one of {list(choices)}")


def _as_output_list(value):
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise InputError("outputs", value, f"a list drawn from {list(OUTPUTS)}")
    return tuple(value)


# ---------------------------------------------------------------------- presets and files
#: The fields that define the physical problem (what a steady solution depends on besides the
#: numerics); the rest (mode, t_end, history_interval, outputs, steady_tol, cycle_tol) say what
#: to compute.
PHYSICAL_KEYS = ("ra", "pr", "aspect", "horizontal_walls")


def physical_part(scene_dict: dict, extra: tuple = ()) -> dict:
    """The physical fields of a scene mapping (:data:`PHYSICAL_KEYS`, plus ``extra``)."""
    return {k: scene_dict.get(k) for k in PHYSICAL_KEYS + tuple(extra)}


#: The built-in presets' directory (package data; pip installs packages as directories, so
#: a plain path serves, without importlib.resources' readers).
PRESETS_DIR = Path(__file__).parents[1] / "presets"


def preset_names() -> list[str]:
    """Names of the built-in presets, in Ra order."""
    names = [p.name[: -len(".toml")] for p in PRESETS_DIR.iterdir() if p.name.endswith(".toml")]
    return sorted(names, key=lambda n: (float(n.split("-")[1]), n))


def scene_for_ra(ra: float) -> Scene:
    """The named preset for a benchmark Ra, else a default scene at that Ra."""
    for name in preset_names():
        scene = load_scene(name)
        if math.isclose(scene.ra, ra, rel_tol=1e-12):
            return scene
    return Scene(ra=ra, name=f"ra-{ra:g}")


def _parse_toml(text: str, where: str) -> dict:
    return load_toml(text, "scene file", where)


def load_scene(spec: "str | Path | Scene") -> Scene:
    """A scene from a preset name, a TOML file path, or a Scene (returned unchanged).

    Raises
    ------
    InputError
        Unknown preset, unreadable or malformed file, unknown keys, wrong types or values.
    """
    if isinstance(spec, Scene):
        return spec
    text_spec = str(spec)
    if text_spec in preset_names():
        ref = PRESETS_DIR / f"{text_spec}.toml"
        return Scene.from_dict(_parse_toml(ref.read_text(), text_spec), name=text_spec)
    path = Path(text_spec)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise InputError("scene file", text_spec, "an existing TOML file")
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            raise InputError("scene file", text_spec, "a UTF-8 text (TOML) file") from None
        except OSError as exc:
            raise InputError("scene file", text_spec, f"a readable file ({exc.strerror})") from None
        return Scene.from_dict(_parse_toml(text, text_spec), name=path.stem)
    raise InputError("scene", text_spec, f"a preset ({', '.join(preset_names())}) or a .toml file")
