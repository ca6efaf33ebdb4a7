"""Issue 31: property-based tests (hypothesis) of the two readers of files from elsewhere, the
row codec with the store behind it, and the scene loader."""

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cavitybench.api.scene import SCENE_KEYS, Scene, load_scene
from cavitybench.base.errors import InputError
from cavitybench.harness.store import DamagedRow, ResultStore, normalise_row

# derandomize: the same examples on every run, so that CI is reproducible; a new seed is a
# new search, made on purpose (hypothesis's --hypothesis-seed)
SETTINGS = settings(max_examples=300, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.function_scoped_fixture])

scalars = st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | \
    st.text(max_size=20)
values = st.recursive(scalars, lambda inner: st.lists(inner, max_size=4)
                      | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)
field_names = st.text(st.characters(categories=("L", "N"), include_characters="_"),
                      min_size=1, max_size=12).filter(lambda k: not k.startswith("option_"))


def _same(a, b) -> bool:
    """Equality with NaN equal to NaN (inside the JSON columns NaN stays NaN)."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b and type(a) is type(b)


@SETTINGS
@given(extra=st.dictionaries(field_names, values, max_size=6),
       options=st.dictionaries(st.text(min_size=1, max_size=8), scalars, max_size=4),
       nu=st.floats() | st.none())
def test_every_row_comes_back_from_the_store_as_written(tmp_path_factory, extra, options,
                                                        nu):
    """Any row of plain values, written and read back, is the row as the codec normalises
    it (NaN and inf as None at the top level), and its checksum verifies: nothing is set
    aside. A row the schema would refuse on reading is refused on writing."""
    store = ResultStore(tmp_path_factory.mktemp("s"))
    row = {**extra, "key": "0" * 20, "solver": "x", "status": "converged", "resolution": 8,
           "scene": {"ra": 1e3}, "options": options, "schema_version": 3, "nu_hot_mean": nu}
    try:
        store.write(row)
    except DamagedRow:  # a field of the row schema with a value of the wrong type
        assert not store.keys()
        return
    back = store.get("0" * 20)
    assert back is not None, "a written row was set aside"
    assert _same(back, normalise_row({"has_arrays": False, **row}))
    assert not (store.root / "quarantine").exists()


@SETTINGS
@given(data=st.dictionaries(st.sampled_from(SCENE_KEYS) | st.text(max_size=10), values,
                            max_size=6))
def test_a_scene_mapping_is_a_scene_or_an_input_error(data):
    """Whatever a scene table holds, the loader gives a Scene or one InputError, never
    another exception (integers beyond the float range included)."""
    try:
        scene = Scene.from_dict(data)
    except InputError:
        return
    assert math.isfinite(scene.ra) and scene.pr > 0 and scene.aspect > 0


@SETTINGS
@given(text=st.text(max_size=200) | st.builds(
    lambda k, v: f"{k} = {v}\n", st.sampled_from(SCENE_KEYS),
    st.sampled_from(["1e3", "-1", "nan", "inf", "1" + "0" * 400, "'x'", "[1, 2]", "{a = 1}",
                     "true", "[[[[[[1]]]]]]", '"steady"', "0x1F", "1_000"])))
def test_a_scene_file_is_a_scene_or_an_input_error(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("scene") / "s.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_scene(str(path))
    except InputError:
        pass


def test_an_integer_beyond_the_float_range_is_an_input_error_from_python_too():
    with pytest.raises(InputError, match="ra"):
        Scene(ra=10 ** 400)
