"""The one grammar of command-line values: numbers and ranges, resolution specifications."""

import pytest

from cavitybench import InputError
from cavitybench.cli.grammar import (ResolutionSpec, parse_fraction, parse_number, parse_numbers,
                                     parse_solvers)


def test_numbers_lists_and_ranges():
    assert parse_numbers("1e3:1e8:log") == [1e3, 1e4, 1e5, 1e6, 1e7, 1e8]
    assert parse_numbers("1e3:1e5:5:log") == pytest.approx([1e3, 3162.28, 1e4, 31622.8, 1e5])
    assert parse_numbers("0:1:3:lin") == [0.0, 0.5, 1.0]
    assert parse_numbers("1e3, 2e3") == [1e3, 2e3]
    assert parse_numbers("0,1e3:1e5:log,2e8") == [0.0, 1e3, 1e4, 1e5, 2e8]  # mixed


@pytest.mark.parametrize("bad", ["1e3:1e5", "a:b:log", "0:1e5:log", "1e3:1e5:x:log", "",
                                 ",", "nan", "inf", "1e3:inf:log", "1e3:1e6:1000000000:log",
                                 "0:1:3:log", "1:2:lin"])
def test_bad_numbers_are_input_errors(bad):
    with pytest.raises(InputError, match="--ra"):
        parse_numbers(bad)


def test_number_bounds_and_single_values():
    with pytest.raises(InputError, match=">= 0"):
        parse_numbers("-1,1e3", minimum=0)
    with pytest.raises(InputError, match="> 0"):
        parse_numbers("0", "--pr", minimum=0, exclusive=True)
    assert parse_number("1e5") == 1e5
    with pytest.raises(InputError, match="one number"):
        parse_number("1e3,1e4")


def test_resolution_specs():
    solvers = ["fd", "fem"]
    assert ResolutionSpec.parse(None).single(solvers) == {"fd": None, "fem": None}
    assert ResolutionSpec.parse("81").single(solvers) == {"fd": 81, "fem": 81}
    assert ResolutionSpec.parse("fd=81,fem=32").single(solvers) == {"fd": 81, "fem": 32}
    assert ResolutionSpec.parse("41,fem=16").single(solvers) == {"fd": 41, "fem": 16}
    assert ResolutionSpec.parse("41,81,161").ladders(solvers) == {"fd": [41, 81, 161],
                                                                  "fem": [41, 81, 161]}
    assert ResolutionSpec.parse("fd=21/41/81,fem=8/16").ladders(solvers) == {
        "fd": [21, 41, 81], "fem": [8, 16]}
    assert ResolutionSpec.parse("fd=21/41").ladders(solvers) == {"fd": [21, 41], "fem": None}


@pytest.mark.parametrize("bad, how", [("x", "single"), ("fd=x", "single"), ("=81", "single"),
                                      ("zz=81", "single"), ("41,81", "single"),
                                      ("fd=21/41", "ladder3")])
def test_bad_resolutions_are_input_errors(bad, how):
    spec = None
    with pytest.raises(InputError):
        spec = ResolutionSpec.parse(bad)
        if how == "single":
            spec.single(["fd", "fem"])
        else:
            spec.ladders(["fd", "fem"], 3)


def test_solvers_and_fractions():
    assert parse_solvers("fd,fd,fem") == ["fd", "fem"]
    for bad in (",", " "):
        with pytest.raises(InputError, match="--solvers"):
            parse_solvers(bad)
    assert parse_fraction("0.5%") == pytest.approx(0.005)
    assert parse_fraction("0.01") == 0.01
    for bad in ("x", "0", "100%", "-1%"):
        with pytest.raises(InputError, match="--tolerance"):
            parse_fraction(bad)
