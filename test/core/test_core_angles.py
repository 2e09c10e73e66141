"""wrap_angle: into [-pi, pi), a multiple of 2 pi away, idempotent, vectorized."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dmv_sched.core.angles import wrap_angle

SETTINGS = settings(derandomize=True, max_examples=300, deadline=None, database=None)


@SETTINGS
@given(st.floats(-1e4, 1e4))
def test_wrap_is_in_interval_and_a_multiple_of_two_pi_away(a):
    w = wrap_angle(a)
    assert isinstance(w, float)
    assert -math.pi <= w < math.pi
    k = (a - w) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-9 * max(1.0, abs(a))
    assert wrap_angle(w) == w


@SETTINGS
@given(st.lists(st.floats(-1e4, 1e4), min_size=1, max_size=50))
def test_vectorized_matches_scalar(values):
    arr = wrap_angle(np.array(values))
    assert arr.shape == (len(values),)
    assert ((arr >= -math.pi) & (arr < math.pi)).all()
    for a, w in zip(values, arr, strict=True):
        assert abs(math.remainder(w - wrap_angle(a), 2 * math.pi)) < 1e-9


def test_edges():
    assert wrap_angle(math.pi) == -math.pi
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(0.0) == 0.0
    assert wrap_angle(-1e-300) == -1e-300
    tiny = np.nextafter(-math.pi, 0.0) - 2 * math.pi  # a value whose mod rounds up to 2 pi
    assert -math.pi <= wrap_angle(tiny) < math.pi
    assert -math.pi <= wrap_angle(np.array([tiny]))[0] < math.pi
    assert math.isnan(wrap_angle(float('nan')))
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)
