"""Belief: validation with precise errors, immutability, helpers, the unchecked path."""

import numpy as np
import pytest

from dmv_sched.core.belief import Belief
from dmv_sched.core.errors import CoreError

P = np.array([[0.5, 0.1, 0.0], [0.1, 0.4, 0.02], [0.0, 0.02, 0.1]])


def test_valid_belief_is_copied_float64_and_read_only():
    x = [1, 2, 3]
    P_in = P.copy()
    b = Belief(x, P_in, stamp_ns=np.int64(5))
    assert b.x.dtype == np.float64 and b.P.dtype == np.float64
    assert type(b.stamp_ns) is int and b.stamp_ns == 5
    P_in[0, 0] = 99.0
    assert b.P[0, 0] == 0.5
    with pytest.raises(ValueError):
        b.x[0] = 1.0
    with pytest.raises(ValueError):
        b.P[0, 0] = 1.0
    with pytest.raises(AttributeError):
        b.stamp_ns = 3


def test_helpers():
    b = Belief(np.array([1.0, 2.0, 0.3]), P, 7)
    assert b.trace == pytest.approx(1.0)
    assert np.array_equal(b.position_block(), P[:2, :2])
    assert np.array_equal(b.position, [1.0, 2.0]) and b.yaw == 0.3
    assert b == Belief.from_arrays([1.0, 2.0, 0.3], P.tolist(), 7)
    assert b != Belief(np.array([1.0, 2.0, 0.3]), P, 8)


def test_tiny_asymmetry_is_removed_exactly():
    Q = P.copy()
    Q[0, 1] += 1e-12
    b = Belief(np.zeros(3), Q)
    assert np.array_equal(b.P, b.P.T)
    assert b.P[0, 1] == pytest.approx(0.1 + 5e-13, rel=1e-15)


def test_unchecked_skips_validation_and_copies():
    x = np.zeros(3)
    b = Belief.unchecked(x, P, 3)
    assert b.x is x and b.P is P and b.stamp_ns == 3


@pytest.mark.parametrize(
    'x, P_, stamp, pattern',
    [
        (
            [0.0, 0.0],
            P,
            0,
            r'x must have shape \(3,\) \(pose \[x m, y m, yaw rad\]\); got shape \(2,\)',
        ),
        ([0.0, np.nan, 0.0], P, 0, r'x must be finite .*nan'),
        (
            [0, 0, 0],
            np.eye(2),
            0,
            r'P must have shape \(3, 3\); got shape \(2, 2\).*pass a covariance '
            r'\(3x3, m\^2/rad\^2\)',
        ),
        ([0, 0, 0], np.diag([1.0, 1.0, np.inf]), 0, r'P must be finite'),
        (
            [0, 0, 0],
            np.diag([1.0, -2.0, 1.0]),
            0,
            r'P must be symmetric positive definite; got eigenvalues \[-2, 1, 1\]; '
            r'pass a covariance \(3x3, m\^2/rad\^2\)',
        ),
        (
            [0, 0, 0],
            np.array([[1.0, 0.3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]),
            0,
            r'P must be symmetric; got max \|P - P\^T\| = 0\.3',
        ),
        ([0, 0, 0], P, 1.5, r'stamp_ns must be an int of nanoseconds; got 1\.5 \(float\)'),
        ([0, 0, 0], P, True, r'stamp_ns must be an int of nanoseconds; got True'),
        ([0, 0, 0], P, -1, r'stamp_ns must be >= 0 \[ns\]; got -1'),
        (['a', 0, 0], P, 0, r'x must be numeric'),
    ],
)
def test_bad_beliefs_raise_naming_the_field(x, P_, stamp, pattern):
    with pytest.raises(CoreError, match=pattern):
        Belief(x, P_, stamp)
