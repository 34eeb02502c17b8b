"""The expression language of profiles and options (the calibration chain (docs/reference.md)), parsed without eval."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from spidercal.units import ANGLE, LENGTH, ExpressionError, evaluate, parse_quantity

PI = math.pi


@pytest.mark.parametrize(
    "text, value, dimension",
    [
        ("0.34pi-0.1", 0.34 * PI - 0.1, ANGLE),
        ("-(0.34pi-0.005)", -(0.34 * PI - 0.005), ANGLE),
        ("0.34pi+0.02", 0.34 * PI + 0.02, ANGLE),
        ("45deg", PI / 4, ANGLE),
        ("45 deg", PI / 4, ANGLE),
        ("45°", PI / 4, ANGLE),
        ("pi/4", PI / 4, ANGLE),
        ("2*pi", 2 * PI, ANGLE),
        ("(1/3)pi", PI / 3, ANGLE),
        ("0.3rad", 0.3, ANGLE),
        ("-0.25pi", -0.25 * PI, ANGLE),
        ("20cm", 20.0, LENGTH),
        ("0.2m", 20.0, LENGTH),
        ("20mm", 2.0, LENGTH),
        ("1.5", 1.5, None),
        ("1e-3", 1e-3, None),
        (".5", 0.5, None),
        ("2 * (3 + 4) / 7", 2.0, None),
        ("--1", 1.0, None),
        ("90deg/2", PI / 4, ANGLE),
    ],
)
def test_expressions(text, value, dimension):
    q = evaluate(text)
    assert q.value == pytest.approx(value, abs=1e-15)
    assert q.dimension == dimension


@pytest.mark.parametrize(
    "text, reason",
    [
        ("", "empty"),
        ("0.34pi-", "ends too early"),
        ("(0.34pi", "ends too early"),
        ("1/0", "division by zero"),
        ("2 parsecs", "unknown unit 'parsecs'"),
        ("20cm + 5deg", "cannot add a length and an angle"),
        ("pi*pi", "cannot multiply an angle by an angle"),
        ("1/2cm", "cannot divide by a length"),
        ("__import__", "unknown unit '__import__'"),
        ("__import__('os')", "unexpected \"'\""),
        ("1 2", "unexpected '2'"),
        ("3 $", "unexpected '$'"),
        ("1e400", "not a finite number"),
    ],
)
def test_bad_expressions_say_why(text, reason):
    with pytest.raises(ExpressionError, match=reason.replace("(", r"\(").replace("$", r"\$")):
        evaluate(text)


def test_plain_numbers_take_the_field_unit():
    assert parse_quantity("30", ANGLE, default_factor=PI / 180) == pytest.approx(PI / 6)
    assert parse_quantity("0.5rad", ANGLE, default_factor=PI / 180) == 0.5
    assert parse_quantity("12", LENGTH) == 12.0
    with pytest.raises(ExpressionError, match="is a length, expected an angle"):
        parse_quantity("3cm", ANGLE)


@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), st.floats(min_value=1e-3, max_value=1e3))
def test_arithmetic_matches_python(a, b):
    text = f"({a!r}) * 2 - ({b!r}) / 4 + ({a!r})"
    assert evaluate(text).value == pytest.approx(a * 2 - b / 4 + a, rel=1e-12, abs=1e-9)
