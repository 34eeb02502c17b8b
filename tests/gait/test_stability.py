"""Support margin: signed distance of the centre of mass to the support triangle."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from spidercal.gait.stability import shift_for_margin, support_margin

TRI = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])


@pytest.mark.parametrize(
    "com, margin",
    [
        ((1.0, 1.0), 1.0),  # nearest edges: the two legs
        ((2.0, 3.0), 2.0),
        ((5.0, 5.0), 0.0),  # on the hypotenuse
        ((-3.0, 4.0), -3.0),  # outside, beside an edge
        ((-3.0, -4.0), -5.0),  # outside, nearest a corner
        ((6.0, 6.0), -np.sqrt(2.0)),
    ],
)
def test_margin_values(com, margin):
    assert support_margin(TRI, np.array(com)) == pytest.approx(margin)


def test_margin_does_not_depend_on_corner_order():
    com = np.array([2.0, 3.0])
    assert support_margin(TRI[::-1], com) == pytest.approx(support_margin(TRI, com))


def test_margin_is_vectorised():
    tris = np.stack([TRI, TRI + 1.0])
    coms = np.array([[1.0, 1.0], [2.0, 2.0]])
    assert support_margin(tris, coms) == pytest.approx([1.0, 1.0])


@given(st.floats(-20, 20), st.floats(-20, 20), st.floats(0.0, 2.0))
def test_shift_reaches_exactly_the_margin(x, z, margin):
    com = np.array([x, z])
    shift = shift_for_margin(TRI, com, margin)
    assert shift is not None
    achieved = support_margin(TRI, com + shift)
    assert achieved >= margin - 1e-9
    if support_margin(TRI, com) < margin:
        # the smallest shift puts it right on the shrunk triangle's boundary
        assert achieved == pytest.approx(margin, abs=1e-9)
    else:
        assert np.all(shift == 0)


def test_no_shift_when_the_triangle_cannot_hold_the_margin():
    # inradius of TRI is 10 / (2 + √2) ≈ 2.93 cm
    assert shift_for_margin(TRI, np.array([1.0, 1.0]), 2.9) is not None
    assert shift_for_margin(TRI, np.array([1.0, 1.0]), 3.0) is None
