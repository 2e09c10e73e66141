"""Sequential updates (Eq. (7)): one == single, chaining, gating counts, errors."""

import math

import numpy as np
import pytest

from dmv_sched.core.dmv import dmv_update
from dmv_sched.core.errors import CoreError
from dmv_sched.core.measurement import MeasurementNoise, range_bearing
from dmv_sched.core.sequential import Gate, GateCovariance, sequential_update

X = np.array([1.0, -2.0, 0.4])
P = np.array([[0.3, 0.05, 0.01], [0.05, 0.2, -0.02], [0.01, -0.02, 0.05]])
R = MeasurementNoise().R
TEAM = [
    (np.array([4.0, 1.0, 2.0]), np.diag([0.05, 0.04, 0.01])),
    (np.array([-2.0, 3.0]), np.diag([1e-4, 1e-4])),  # a landmark
    (np.array([0.0, -6.0, -1.0]), np.diag([0.2, 0.1, 0.05])),
]


def updates(offsets=(0.0, 0.0, 0.0)):
    out = []
    for (x_j, P_j), off in zip(TEAM, offsets, strict=True):
        z = range_bearing(X, x_j) + [0.05, off]
        out.append((x_j, P_j, z, R))
    return out


def test_sequential_of_one_equals_single():
    (u,) = updates()[:1]
    seq = sequential_update(X, P, [u])
    single = dmv_update(X, P, *u)
    assert np.array_equal(seq.x, single.x) and np.array_equal(seq.P, single.P)
    assert seq.results[0] == single
    assert (seq.n_accepted, seq.n_gated) == (1, 0)


def test_sequential_chains_the_beliefs_in_order():
    ups = updates()
    seq = sequential_update(X, P, ups)
    x, P_ = X, P
    for res, u in zip(seq.results, ups, strict=True):
        step = dmv_update(x, P_, *u)
        assert step == res
        x, P_ = step.x, step.P
    assert np.array_equal(seq.x, x) and np.array_equal(seq.P, P_)
    assert np.linalg.det(seq.P) < np.linalg.det(P)
    b = seq.belief(stamp_ns=9)
    assert b.stamp_ns == 9 and b.x is seq.x


def test_outliers_are_gated_counted_and_not_fused():
    ups = updates(offsets=(0.0, 2.0, 0.0))  # the landmark's bearing is 2 rad off
    seq = sequential_update(X, P, ups, Gate())
    assert (seq.n_accepted, seq.n_gated) == (2, 1)
    assert not seq.results[1].accepted and seq.results[1].nis > Gate().threshold
    clean = sequential_update(X, P, [ups[0], ups[2]], Gate())
    assert np.array_equal(seq.x, clean.x) and np.array_equal(seq.P, clean.P)
    ungated = sequential_update(X, P, ups, None)
    assert ungated.n_accepted == 3 and not np.allclose(ungated.x, clean.x)
    off = sequential_update(X, P, ups, Gate(None))
    assert off.n_gated == 0 and np.array_equal(off.x, ungated.x)


def test_bound_gate_is_looser_than_plain():
    ups = updates(offsets=(0.0, 0.0, 0.45))
    plain = sequential_update(X, P, ups, Gate(0.9))
    bound = sequential_update(X, P, ups, Gate(0.9, GateCovariance.BOUND))
    assert plain.n_gated >= bound.n_gated
    assert Gate(0.9, 'bound').covariance is GateCovariance.BOUND


def test_empty_updates_return_the_prior():
    seq = sequential_update(X, P, [])
    assert np.array_equal(seq.x, X) and np.array_equal(seq.P, P) and seq.results == ()
    assert not seq.x.flags.writeable


def test_errors_name_the_measurement():
    ups = updates()
    ups[1] = (ups[1][0], -ups[1][1], ups[1][2], R)
    with pytest.raises(CoreError, match=r'updates\[1\]: P_j must be symmetric positive definite'):
        sequential_update(X, P, ups)
    with pytest.raises(CoreError, match=r'updates\[0\] must be a tuple \(x_j, P_j, z, R\)'):
        sequential_update(X, P, [(1, 2)])
    with pytest.raises(
        CoreError, match=r'probability must be in \(0, 1\) or None \(off\); got 1\.5'
    ):
        Gate(1.5)
    with pytest.raises(CoreError, match=r"covariance must be one of \['plain', 'bound'\]"):
        Gate(0.9, 'tight')


def test_generator_input_is_consumed_once():
    seq = sequential_update(X, P, (u for u in updates()))
    assert seq.n_accepted == 3 and math.isfinite(seq.results[-1].nis)
