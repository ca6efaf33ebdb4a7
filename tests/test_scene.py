import math

import pytest

from cavitybench import InputError, Scene, load_scene, preset_names


def test_presets_exist_and_load():
    names = preset_names()
    assert names == ["dvd-1e3", "dvd-1e4", "dvd-1e5", "dvd-1e6", "lequere-1e7", "lequere-1e8"]
    assert [load_scene(n).ra for n in names] == [1e3, 1e4, 1e5, 1e6, 1e7, 1e8]
    assert load_scene("dvd-1e5").pr == 0.71


def test_defaults():
    s = Scene()
    assert (s.aspect, s.horizontal_walls, s.mode, s.outputs) == (1.0, "adiabatic", "steady",
                                                                  ("metrics", "profiles"))


@pytest.mark.parametrize("field,value", [
    ("ra", -1.0), ("ra", math.nan), ("ra", math.inf), ("ra", "1e3"), ("ra", True),
    ("pr", 0.0), ("pr", -0.7), ("aspect", 0.0), ("t_end", 0.0), ("steady_tol", -1e-5),
    ("horizontal_walls", "insulated"), ("mode", "quasi"), ("outputs", ["metrics", "movie"]),
    ("outputs", "metrics"),
])
def test_bad_values_are_refused_naming_field_and_value(field, value):
    with pytest.raises(InputError) as err:
        Scene(**{field: value})
    assert err.value.field == field
    shown = value[-1] if isinstance(value, list) else value  # a list names its bad item
    assert repr(shown) in str(err.value)
    assert "allowed" in str(err.value)


def test_history_needs_transient():
    with pytest.raises(InputError, match="outputs"):
        Scene(outputs=["history"])
    assert Scene(mode="transient", outputs=["history"]).outputs == ("history",)


def test_toml_file(tmp_path):
    p = tmp_path / "tall.toml"
    p.write_text('ra = 2e4\naspect = 2.0\nhorizontal_walls = "conducting"\n'
                 'outputs = ["metrics"]\n')
    s = load_scene(p)
    assert (s.ra, s.aspect, s.horizontal_walls, s.name) == (2e4, 2.0, "conducting", "tall")


@pytest.mark.parametrize("text,field", [
    ("ra = 1e3\ncolour = 'red'\n", "scene key"),
    ("ra = [1\n", "scene file"),
    ("ra = -5\n", "ra"),
    ("mode = 3\n", "mode"),
])
def test_bad_files(tmp_path, text, field):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InputError) as err:
        load_scene(p)
    assert err.value.field == field


def test_unknown_preset():
    with pytest.raises(InputError, match="preset"):
        load_scene("dvd-1e9")


def test_key_ignores_name_and_transient_settings_in_steady_mode():
    a = Scene(ra=1e4, name="a", t_end=3.0)
    b = Scene(ra=1e4, name="b", t_end=5.0)
    assert a.key() == b.key()
    assert Scene(ra=1e4).key() != Scene(ra=1e5).key()
