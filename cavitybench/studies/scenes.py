"""The scene of a study and its names: the literature's scene by default, and what a study
takes beyond Ra.

- :func:`study_scene`: the preset at Ra with the physical fields a study sets
  (:data:`STUDY_FIELDS`, checked by :func:`check_study_fields`);
- :func:`departures`, :func:`scene_label`, :func:`scene_tag`: where a scene leaves the
  literature's (Pr = 0.71, the square, adiabatic walls), for titles and file names.
"""

from __future__ import annotations

from cavitybench.api.scene import scene_for_ra
from cavitybench.base.errors import InputError
from cavitybench.base.formatting import ra_tag

#: The literature's scene beyond Ra: field -> (its value there, label form, file-name form).
_LITERATURE_FIELDS = {"pr": (0.71, "Pr = {:g}", "pr{:g}"),
                      "aspect": (1.0, "aspect {:g}", "aspect{:g}"),
                      "horizontal_walls": ("adiabatic", "{} horizontal walls", "{}")}


def departures(scene_dict: dict) -> list[tuple[str, object]]:
    """(field, value) of the physical fields besides Ra where the scene leaves the
    literature's (Pr = 0.71, the square, adiabatic walls), in that order."""
    out = []
    for name, (default, _, _) in _LITERATURE_FIELDS.items():
        value = scene_dict.get(name, default)
        value = value if isinstance(default, str) else float(value)
        if value != default:
            out.append((name, value))
    return out


def scene_label(scene_dict: dict) -> str:
    """Ra, and Pr, aspect and walls where they differ from the literature's scene."""
    return ", ".join([f"Ra = {ra_tag(float(scene_dict['ra']))}"] +
                     [_LITERATURE_FIELDS[k][1].format(v) for k, v in departures(scene_dict)])


def scene_tag(scene_dict: dict) -> str:
    """File-name form of :func:`scene_label`: ``ra1e5``, ``ra3e4-pr2``, ``ra1e4-conducting``."""
    return "-".join([f"ra{ra_tag(float(scene_dict['ra']))}"] +
                    [_LITERATURE_FIELDS[k][2].format(v) for k, v in departures(scene_dict)])


def study_scene(ra: float, pr: float = 0.71, aspect: float = 1.0,
                horizontal_walls: str = "adiabatic"):
    """The scene of a study: the preset at ``ra`` with the physical fields given (named after
    them where they leave the literature's scene)."""
    base = scene_for_ra(ra)
    scene = base.with_(pr=pr, aspect=aspect, horizontal_walls=horizontal_walls)
    if scene.key() != base.key():
        scene = scene.with_(name=scene_tag(scene.key_dict()))
    return scene


#: The scene fields a study takes beyond Ra (:func:`study_scene`).
STUDY_FIELDS = ("pr", "aspect", "horizontal_walls")


def check_study_fields(fields: dict, where: str) -> None:
    """InputError unless ``fields`` holds only :data:`STUDY_FIELDS`."""
    unknown = sorted(set(fields) - set(STUDY_FIELDS))
    if unknown:
        raise InputError(f"{where} scene field", unknown[0], f"one of {list(STUDY_FIELDS)}")


def cycle_scene(ra: float, pr: float = 0.71, aspect: float = 1.0,
                horizontal_walls: str = "conducting", t_end: float = 2.0,
                history_interval: float = 5e-5, cycle_tol: float = 1e-4):
    """The transient scene of a limit-cycle study (:mod:`.cycle`, :mod:`.hopf`): from the
    seed's initial state to ``t_end``, the hot-wall Nu recorded every ``history_interval``,
    stopped once it has settled on a limit cycle within ``cycle_tol``."""
    return study_scene(ra, pr, aspect, horizontal_walls).with_(
        mode="transient", t_end=t_end, history_interval=history_interval, cycle_tol=cycle_tol,
        outputs=("metrics", "history", "cycle"))
