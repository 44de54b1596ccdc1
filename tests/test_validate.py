"""The shared validators: what they accept, what they refuse, and that every message names the
value's place (``where``), says what was wrong and carries the fix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trocar import validate
from trocar.errors import ConfigurationError, RobotFileError, TrocarError

WHERE = "f.toml: [t].k"


@pytest.mark.parametrize(
    "text, value",
    [
        ("pi", math.pi),
        ("pi/2", math.pi / 2),
        ("-pi/2", -math.pi / 2),
        (" + 2*pi/3 ", 2 * math.pi / 3),
        ("0.5 pi / 4", 0.5 * math.pi / 4),
        (".5*pi", 0.5 * math.pi),
    ],
)
def test_angle_expressions(text, value):
    assert validate.angle(text, WHERE) == pytest.approx(value, rel=1e-15)


@pytest.mark.parametrize("text", ["pi/0", "-pi/0", "2*pi/0.0"])
def test_angle_division_by_zero_is_a_clear_error(text):
    """``"pi/0"`` is a TrocarError naming the place and the text, not a bare ZeroDivisionError."""
    with pytest.raises(TrocarError) as info:
        validate.angle(text, WHERE)
    assert not isinstance(info.value, ZeroDivisionError)
    msg = str(info.value)
    assert WHERE in msg and repr(text) in msg and "divides by zero" in msg


@pytest.mark.parametrize("bad", ["pie/2", "pi/2/2", "90deg", "", True, None, [1.0], float("nan")])
def test_angle_refuses_what_it_cannot_read(bad):
    with pytest.raises(ConfigurationError) as info:
        validate.angle(bad, WHERE, "write it in rad")
    assert WHERE in str(info.value) and str(info.value).endswith("; write it in rad")


@pytest.mark.parametrize(
    "value, options, words",
    [
        ("80", {}, "must be a number, got str '80'"),
        (True, {}, "must be a number, got bool"),
        (None, {}, "must be a number"),
        (np.array([1.0, 2.0]), {}, "must be a number"),
        (float("nan"), {}, "is not finite"),
        (float("-inf"), {}, "is not finite"),
        (0.0, {"positive": True}, "must be > 0, got 0.0"),
        (float("nan"), {"positive": True}, "must be > 0, got nan"),
        (-1e-9, {"nonnegative": True}, "must be >= 0"),
        (2.5, {"integer": True}, "must be an integer"),
    ],
)
def test_number_refusals_name_the_place(value, options, words):
    with pytest.raises(ConfigurationError) as info:
        validate.number(value, WHERE, **options)
    assert str(info.value).startswith(WHERE) and words in str(info.value)


def test_number_accepts_real_scalars_of_every_kind():
    for value in (3, 3.0, np.float64(3.0), np.float32(3.0), np.int64(3), np.array(3.0)):
        out = validate.number(value, WHERE, positive=True)
        assert out == 3.0 and type(out) is float
    assert (
        validate.number(4.0, WHERE, integer=True) == 4
        and type(validate.number(4, WHERE, integer=True)) is int
    )


def test_error_class_and_fix_are_the_callers():
    with pytest.raises(RobotFileError, match=r"must be >= 0, got -1.0; a negative mass is not"):
        validate.number(
            -1.0, WHERE, "a negative mass is not physical", nonnegative=True, error=RobotFileError
        )


def test_vector():
    out = validate.vector((1, 2, 3), WHERE)
    assert out.dtype == float and out.shape == (3,)
    source = np.array([[1.0], [2.0], [3.0]])
    out = validate.vector(source, WHERE)
    out[0] = 9.0
    assert source[0, 0] == 1.0  # a new array, never a view of the caller's
    assert validate.vector([1.0] * 5, WHERE, size=5).shape == (5,)
    assert validate.vector([1.0, 2.0], WHERE, size=None).shape == (2,)


@pytest.mark.parametrize(
    "value, size, words",
    [
        ([0.0, 0.0], 3, "must be 3 finite numbers (a 3-vector)"),
        ("down", 3, "got str 'down'"),
        (["1", "2", "3"], 3, "got list"),
        ([True, 0.0, 0.0], 3, "got list"),
        ([0.0, float("nan"), 0.0], 3, "is not finite"),
        ([], None, "at least one finite number"),
        (np.zeros(4), 5, "must be 5 finite numbers"),
    ],
)
def test_vector_refusals(value, size, words):
    with pytest.raises(ConfigurationError) as info:
        validate.vector(value, WHERE, size=size)
    assert str(info.value).startswith(WHERE) and words in str(info.value)


def test_number_list_names_the_entry():
    assert validate.number_list([1, "pi/2"], WHERE, item=validate.angle) == (1.0, math.pi / 2)
    with pytest.raises(ConfigurationError, match=r"\[t\]\.k\[1\] must be a number"):
        validate.number_list([1.0, "x", 3.0], WHERE, size=3)
    with pytest.raises(ConfigurationError, match="must be a list of 3 numbers"):
        validate.number_list([1.0, 2.0], WHERE, size=3)
    with pytest.raises(ConfigurationError, match="non-empty list"):
        validate.number_list([], WHERE)


def test_table_keys():
    t = {"length": 1.0, "axis": [0, 0, 1]}
    assert validate.table(t, WHERE, {"length"}, {"axis", "mass"}) is t
    with pytest.raises(ConfigurationError) as info:
        validate.table({"lenght": 1.0}, WHERE, (), {"length", "mass"})
    msg = str(info.value)
    assert "unknown key(s) ['lenght']" in msg and "did you mean 'length'?" in msg
    assert "allowed: ['length', 'mass']" in msg
    with pytest.raises(ConfigurationError, match=r"missing key\(s\) \['length'\]"):
        validate.table({}, WHERE, {"length"})
    with pytest.raises(ConfigurationError, match="expected a table, got list"):
        validate.table([1], WHERE)


def test_strings_and_notes():
    assert validate.string("a", WHERE) == "a"
    assert validate.notes("one", WHERE) == ("one",)
    assert validate.notes(["a", "b"], WHERE) == ("a", "b")
    with pytest.raises(ConfigurationError, match="must be a string, got int 2"):
        validate.string(2, WHERE)
    with pytest.raises(ConfigurationError, match="non-empty"):
        validate.string("", WHERE, nonempty=True)
    with pytest.raises(ConfigurationError, match="a string or a list of strings"):
        validate.notes(["a", 1], WHERE)


def test_vector_per_joint_settings():
    """One number for every joint, or one per joint; each entry's sign checked."""
    np.testing.assert_array_equal(validate.vector(2, WHERE, size=4, scalar=True), [2.0] * 4)
    np.testing.assert_array_equal(validate.vector([1, 2], WHERE, size=2, scalar=True), [1, 2])
    with pytest.raises(ConfigurationError, match="one finite number or 4 finite numbers"):
        validate.vector([1.0, 2.0], WHERE, size=4, scalar=True)
    with pytest.raises(ConfigurationError, match=r"must be > 0 \(every entry\)"):
        validate.vector([1.0, 0.0], WHERE, size=2, positive=True)
    with pytest.raises(ConfigurationError, match=r"must be >= 0 \(every entry\)"):
        validate.vector(-1.0, WHERE, size=2, scalar=True, nonnegative=True)
    assert validate.vector([0.0, 0.0], WHERE, size=2, nonnegative=True).tolist() == [0.0, 0.0]
