"""Monte-Carlo consistency: with an unknown, non-zero cross-covariance DMV stays conservative
(average NEES <= the chi-square band's upper end) while a naive EKF that assumes zero
correlation becomes over-confident; the innovation gates' false-rejection rates."""

import math

import numpy as np
import pytest
from scipy.stats import binom, chi2

from dmv_sched.core.angles import wrap_angle
from dmv_sched.core.belief import Belief
from dmv_sched.core.dmv import dmv_update, independent_update
from dmv_sched.core.gating import Gate, GateCovariance
from dmv_sched.core.measurement import range_bearing
from dmv_sched.core.motion import MotionNoise, propagate, unicycle

X_I = np.array([0.0, 0.0, 0.3])
X_J = np.array([4.0, 2.0, -1.0])
P_I = np.diag([0.04, 0.05, 0.004])
P_J = np.diag([0.03, 0.04, 0.004])
R = np.diag([0.05**2, 0.02**2])


def joint_covariance(rho):
    """Joint covariance of (i, j), position errors correlated by rho (unknown to the filters)."""
    S = np.zeros((6, 6))
    S[:3, :3] = P_I
    S[3:, 3:] = P_J
    cross = rho * np.sqrt(np.diag(P_I)[:2] * np.diag(P_J)[:2])
    S[0, 3] = S[3, 0] = cross[0]
    S[1, 4] = S[4, 1] = cross[1]
    assert np.linalg.eigvalsh(S).min() > 0
    return S


def nees(e, P):
    return float(e @ np.linalg.solve(P, e))


def single_step(rho, n, seed, gate=None):
    rng = np.random.default_rng(seed)
    S = joint_covariance(rho)
    out = {'dmv': [], 'naive': [], 'accepted': 0}
    for _ in range(n):
        err = rng.multivariate_normal(np.zeros(6), S)
        x_i, x_j = X_I + err[:3], X_J + err[3:]  # the estimates; the truth is X_I, X_J
        z = range_bearing(X_I, X_J) + rng.multivariate_normal(np.zeros(2), R)
        z[1] = wrap_angle(z[1])
        for name, update in (('dmv', dmv_update), ('naive', independent_update)):
            kw = {'gate': gate} if name == 'dmv' and gate is not None else {}
            res = update(x_i, P_I, x_j, P_J, z, R, check=False, **kw)
            e = X_I - res.x
            e[2] = wrap_angle(e[2])
            out[name].append(nees(e, res.P))
            if name == 'dmv':
                out['accepted'] += res.accepted
    return {k: (np.mean(v) if isinstance(v, list) else v) for k, v in out.items()}


def band(n, dof=3, p=0.99):
    return chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * n) / n


def test_correlated_errors_dmv_conservative_naive_over_confident():
    n = 3000
    lo, hi = band(n)
    avg = single_step(rho=0.9, n=n, seed=1)
    assert avg['dmv'] <= hi
    assert avg['naive'] > hi
    assert avg['naive'] > 1.2 * hi  # not marginal: the naive EKF is well outside the band


def test_uncorrelated_errors_naive_consistent_dmv_conservative():
    """Sanity check of the machinery: with zero cross-covariance the naive EKF is exact."""
    n = 3000
    lo, hi = band(n)
    avg = single_step(rho=0.0, n=n, seed=2)
    assert lo <= avg['naive'] <= hi
    assert avg['dmv'] <= hi


def test_repeated_mutual_updates_build_correlation_naive_diverges():
    """Two robots measure each other every step; the filter itself creates the correlation."""
    rng = np.random.default_rng(3)
    noise = MotionNoise(alpha_v=0.1, sigma_w=0.05)
    Rm = np.diag([0.05**2, 0.03**2])
    runs, steps, dt = 60, 25, 0.5
    v = np.array([0.3, 0.25])
    w = np.array([0.05, -0.04])
    scores = {'dmv': [], 'naive': []}
    for _ in range(runs):
        truth = [np.array([0.0, 0.0, 0.0]), np.array([3.0, 1.0, 2.0])]
        P0 = np.diag([0.01, 0.01, 0.002])
        est = {
            name: [Belief(t + rng.multivariate_normal(np.zeros(3), P0), P0) for t in truth]
            for name in scores
        }
        for _ in range(steps):
            v_m = [v[k] + noise.sigmas(v[k], w[k])[0] * rng.normal() for k in range(2)]
            w_m = [w[k] + noise.sigmas(v[k], w[k])[1] * rng.normal() for k in range(2)]
            truth = [unicycle(truth[k], v[k], w[k], dt) for k in range(2)]
            z = [range_bearing(truth[0], truth[1]), range_bearing(truth[1], truth[0])]
            z = [zz + rng.multivariate_normal(np.zeros(2), Rm) for zz in z]
            for name, update in (('dmv', dmv_update), ('naive', independent_update)):
                b = [propagate(est[name][k], v_m[k], w_m[k], dt, noise) for k in range(2)]
                new = []
                for k in range(2):  # both use the other's prior belief (as exchanged)
                    o = b[1 - k]
                    res = update(b[k].x, b[k].P, o.x, o.P, z[k], Rm, check=False)
                    new.append(Belief.unchecked(res.x, res.P))
                est[name] = new
        for name in scores:
            for k in range(2):
                e = truth[k] - est[name][k].x
                e[2] = wrap_angle(e[2])
                scores[name].append(nees(e, est[name][k].P))
    n = 2 * runs
    lo, hi = band(n)
    assert np.mean(scores['dmv']) <= hi
    assert np.mean(scores['naive']) > hi


def rejection_rate(gate, rho, n, seed):
    res = single_step(rho=rho, n=n, seed=seed, gate=gate)
    return 1.0 - res['accepted'] / n


def test_plain_gate_false_rejection_rate_uncorrelated():
    """Uncorrelated errors: the plain S = B + A + R gate rejects 1 - p of good measurements."""
    n, p = 4000, 0.9
    rate = rejection_rate(Gate(p), rho=0.0, n=n, seed=4)
    lo, hi = binom.ppf([0.0005, 0.9995], n, 1 - p) / n
    assert lo <= rate <= hi


@pytest.mark.parametrize('rho', [-0.9, 0.9])
def test_bound_gate_false_rejection_rate_is_bounded_for_any_correlation(rho):
    n, p = 4000, 0.9
    rate = rejection_rate(Gate(p, GateCovariance.BOUND), rho=rho, n=n, seed=5)
    assert rate <= binom.ppf(0.9995, n, 1 - p) / n


def test_gate_rejects_gross_outliers():
    rng = np.random.default_rng(6)
    gate = Gate()
    assert gate.threshold == pytest.approx(chi2.ppf(0.997, 2), rel=1e-12)
    rejected = 0
    for _ in range(200):
        err = rng.multivariate_normal(np.zeros(6), joint_covariance(0.0))
        z = range_bearing(X_I, X_J) + [rng.choice([-1, 1]) * 1.5, rng.uniform(0.5, 1.0)]
        res = dmv_update(X_I + err[:3], P_I, X_J + err[3:], P_J, z, R, gate=gate)
        rejected += not res.accepted
        if not res.accepted:
            assert np.array_equal(res.P, P_I) and res.n_evals == 0 and res.nis > gate.threshold
    assert rejected == 200


def test_chi2_threshold_closed_form():
    for p in (0.5, 0.9, 0.99, 0.997, 0.999999):
        assert Gate(p).threshold == pytest.approx(chi2.ppf(p, 2), rel=1e-12)
    assert Gate(None).threshold == math.inf and not Gate(None).enabled
