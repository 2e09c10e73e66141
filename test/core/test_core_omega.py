"""The omega* search: the scalar reduction (R1), convexity, bounds, optimality, drivers."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dmv_sched.core import omega as om

SETTINGS = settings(derandomize=True, max_examples=150, deadline=None, database=None)


def random_spd(rng, n, scale, log_cond=2.0):
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    ev = scale * 10.0 ** rng.uniform(-log_cond / 2, log_cond / 2, n)
    P = Q @ np.diag(ev) @ Q.T
    return 0.5 * (P + P.T)


def random_pencil(seed, log_si, log_sj, log_sr, log_cond=2.0):
    """P_i (3x3), H_i (2x3), A, R (2x2) of a random range-bearing geometry."""
    rng = np.random.default_rng(seed)
    P_i = random_spd(rng, 3, 10.0**log_si, log_cond)
    P_j = random_spd(rng, 2, 10.0**log_sj, log_cond)
    R = random_spd(rng, 2, 10.0**log_sr, log_cond)
    r = 10.0 ** rng.uniform(-0.5, 1.3)
    th = rng.uniform(-math.pi, math.pi)
    dx, dy = r * math.cos(th), r * math.sin(th)
    D = np.array([[dx / r, dy / r], [-dy / r**2, dx / r**2]])
    H_i = np.hstack([-D, [[0.0], [-1.0]]])
    A = D @ P_j @ D.T
    return P_i, H_i, 0.5 * (A + A.T), R


def eq5_logdet(P_i, H_i, A, R, omegas):
    """logdet P(omega) straight from Eq. (5) of the seed paper, for an array of omegas."""
    w = np.asarray(omegas, dtype=np.float64)[:, None, None]
    inner = np.linalg.inv(A + (1.0 - w) * R)
    J = w * np.linalg.inv(P_i) + (1.0 - w) * (H_i.T @ inner @ H_i)
    sign, logdet = np.linalg.slogdet(J)
    assert (sign > 0).all()
    return -logdet


def invariants(H_i, P_i, A, R):
    B = H_i @ P_i @ H_i.T
    B = 0.5 * (B + B.T)
    return om.pencil_invariants(
        A[0, 0], A[0, 1], A[1, 1], B[0, 0], B[0, 1], B[1, 1], R[0, 0], R[0, 1], R[1, 1]
    )


def _edge(A, d=1.0):
    """P_i, H_i, A, R with x_j at (d, 0) of x_i: tr(A^-1 B) = 3 for A = I and d = 1."""
    H_i = np.array([[-1.0, 0.0, 0.0], [0.0, -1.0 / d, -1.0]])
    return np.diag([1.5, 1.0, 0.5]), H_i, A, np.diag([0.02, 0.01])


EDGE_PENCILS = {
    'tr3': _edge(np.eye(2)),  # exactly the edge of Eq. (6): omega* = 1
    'tr3+': _edge(np.eye(2) / (1 + 1e-6)),  # just past it: omega* < 1, u* tiny
    'tr3-': _edge(np.eye(2) / (1 - 1e-6)),
    'landmark': _edge(1e-12 * np.eye(2)),  # an exactly known landmark: u* ~ 1e-6
    'far': _edge(1e4 * np.eye(2)),  # a teammate that brings nothing
    'close': _edge(np.diag([1e-6, 1e2]), d=1e-3),  # range -> 0: the bearing row explodes
}


def pencil(case):
    """A boundary pencil by name, or a random one from (seed, log_si, log_sj, log_sr)."""
    if isinstance(case, str):
        return tuple(np.array(v, dtype=float) for v in EDGE_PENCILS[case])
    return random_pencil(*case)


def edges(test):
    """Decorate a property test of one ``case`` with every boundary pencil."""
    for name in EDGE_PENCILS:
        test = example(name)(test)
    return test


pencils = st.tuples(
    st.integers(0, 2**32 - 1),
    st.floats(-3.0, 1.0),
    st.floats(-4.0, 1.0),
    st.floats(-4.0, 0.0),
)


@SETTINGS
@given(pencils, st.floats(0.02, 1.0))
@example('tr3', 1.0)
@example('tr3+', 1.0 - 1e-7)
@example('landmark', 0.999)
@example('close', 0.5)
@example('far', 0.02)
def test_reduction_r1_equals_eq5(case, omega):
    P_i, H_i, A, R = pencil(case)
    inv = invariants(H_i, P_i, A, R)
    reduced = np.linalg.slogdet(P_i)[1] + om.logdet_ratio(1.0 - omega, *inv)
    direct = eq5_logdet(P_i, H_i, A, R, [omega])[0]
    assert reduced == pytest.approx(direct, rel=1e-9, abs=1e-9)


@SETTINGS
@given(pencils)
@edges
def test_derivatives_match_finite_differences(case):
    inv = [float(v) for v in invariants(*_hpar(case))]
    for u in (0.05, 0.3, 0.6):
        d1, d2, d3 = om.phi_derivatives(u, *inv)
        h = 1e-5 * u
        f = [om.logdet_ratio(u + k * h, *inv) for k in (-1, 0, 1)]
        assert d1 == pytest.approx((f[2] - f[0]) / (2 * h), rel=1e-5, abs=1e-6 * (1 + abs(d2)))
        d1p = om.phi_derivatives(u + h, *inv)
        d1m = om.phi_derivatives(u - h, *inv)
        assert d2 == pytest.approx((d1p[0] - d1m[0]) / (2 * h), rel=1e-5, abs=1e-6 * (1 + abs(d3)))
        assert d3 == pytest.approx((d1p[1] - d1m[1]) / (2 * h), rel=1e-4, abs=1e-5 * abs(d3) + 1e-6)


def _hpar(case):
    P_i, H_i, A, R = pencil(case)
    return H_i, P_i, A, R


@SETTINGS
@given(pencils)
@edges
def test_objective_is_convex_on_a_grid(case):
    P_i, H_i, A, R = pencil(case)
    inv = invariants(H_i, P_i, A, R)
    u = np.linspace(0.0, 0.99, 991)
    f = om.logdet_ratio(u, *inv)
    second = f[:-2] - 2.0 * f[1:-1] + f[2:]
    assert (second >= -1e-10 * (1.0 + np.abs(f).max())).all()
    assert (om.phi_derivatives(u, *inv)[1] > 0.0).all()


@SETTINGS
@given(pencils)
@edges
def test_search_beats_a_dense_grid_of_eq5(case):
    """logdet P(omega*) <= min over 20,000 grid points + 1e-9 (1e-9 relative in det P)."""
    P_i, H_i, A, R = pencil(case)
    B = H_i @ P_i @ H_i.T
    w_star, n = om.omega_star(A, B, R)
    assert 1.0 / 3.0 < w_star <= 1.0
    assert n <= 12
    grid = np.concatenate(
        [
            np.linspace(1e-3, 1.0, 10_000),
            np.clip(w_star + np.linspace(-1e-3, 1e-3, 10_001), 1e-3, 1.0),
        ]
    )
    f_grid = eq5_logdet(P_i, H_i, A, R, grid)
    f_star = eq5_logdet(P_i, H_i, A, R, [w_star])[0]
    assert f_star <= f_grid.min() + 1e-9


@SETTINGS
@given(pencils)
@edges
def test_omega_one_exactly_when_trace_condition_holds(case):
    """omega* = 1 iff tr(A^-1 B) <= 3: the derivative of logdet P at omega = 1 is tr(A^-1 B) - 3."""
    P_i, H_i, A, R = pencil(case)
    B = H_i @ P_i @ H_i.T
    ratio = np.trace(np.linalg.solve(A, B))
    w_star, _ = om.omega_star(A, B, R)
    if ratio <= 3.0 - 1e-9 or ratio == 3.0:  # 3 exactly: the zero slope at omega = 1
        assert w_star == 1.0
    elif ratio > 3.0 + 1e-9:
        assert w_star < 1.0
    if ratio < 1e3:  # beyond, finite differences of Eq. (5) at omega = 1 lose their digits
        h = 1e-6 / (1.0 + ratio)
        f0, f1, f2 = eq5_logdet(P_i, H_i, A, R, [1.0, 1.0 - h, 1.0 - 2 * h])
        slope = (3 * f0 - 4 * f1 + f2) / (2 * h)  # one-sided, second order
        assert slope == pytest.approx(ratio - 3.0, rel=1e-3, abs=1e-3 * (1 + ratio))


def test_omega_one_when_teammate_is_much_less_certain():
    P_i, H_i, A, R = random_pencil(7, -2.0, 1.0, -2.0)
    w_star, n = om.omega_star(A * 1e3, H_i @ P_i @ H_i.T, R)
    assert (w_star, n) == (1.0, 1)


def test_batch_and_scalar_drivers_agree_bitwise():
    rng = np.random.default_rng(11)
    As, Bs, Rs, scalar = [], [], [], []
    for _ in range(400):
        P_i, H_i, A, R = random_pencil(int(rng.integers(2**32)), *rng.uniform(-3, 1, 3))
        B = H_i @ P_i @ H_i.T
        As.append(A)
        Bs.append(0.5 * (B + B.T))
        Rs.append(R)
        scalar.append(om.omega_star(A, Bs[-1], R))
    w, n = om.omega_star_batch(np.array(As), np.array(Bs), np.array(Rs))
    assert np.array_equal(w, [s[0] for s in scalar])
    assert np.array_equal(n, [s[1] for s in scalar])
    assert (w < 1.0).sum() > 100  # the set exercises the iteration, not only omega* = 1


def test_iteration_counts_on_random_teammates_and_landmarks():
    """Median 5-6 evaluations (the one at omega = 1 included); never more than 12."""
    rng = np.random.default_rng(5)
    counts = []
    for k in range(2000):
        landmark = k % 2 == 1
        log_sj = rng.uniform(-10, -2) if landmark else rng.uniform(-4, 1)
        P_i, H_i, A, R = random_pencil(int(rng.integers(2**32)), rng.uniform(-3, 1), log_sj, -2)
        w, n = om.omega_star(A, H_i @ P_i @ H_i.T, R)
        if w < 1.0:
            counts.append(n)
    counts = np.array(counts)
    assert counts.size > 1000
    assert np.median(counts) <= 6
    assert counts.max() <= 12


@pytest.mark.parametrize('eps', [1e-6, 1e-10, 1e-14, 1e-18])
def test_near_singular_a_is_finite_and_accurate(eps):
    """A -> 0 (an exactly known landmark): u* -> 0 like sqrt(eps), no NaN, still optimal."""
    P_i, H_i, A, R = random_pencil(3, 0.0, -2.0, -2.0)
    A = eps * A
    B = H_i @ P_i @ H_i.T
    w, n = om.omega_star(A, B, R)
    assert math.isfinite(w) and 1.0 / 3.0 < w < 1.0
    assert n <= 12
    inv = invariants(H_i, P_i, A, R)
    assert abs(om.phi_derivatives(1.0 - w, *inv)[0]) <= 1e-6 * om.phi_derivatives(1 - w, *inv)[
        1
    ] * (1 - w)


def test_omega_star_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r'A must have shape \(2, 2\)'):
        om.omega_star(np.eye(3), np.eye(2), np.eye(2))
    with pytest.raises(ValueError, match='R must be finite'):
        om.omega_star(np.eye(2), np.eye(2), np.full((2, 2), np.nan))


def test_u_star_is_the_root_of_phi_prime_to_1e_10():
    """u* against a bracketing root finder (brentq, machine precision) of phi'(u) = 0.

    Halley converges cubically and keeps its last step, so u* is far closer than the
    stopping tolerance: within 1e-10 relative (the module measures < 3e-11). A search
    stopping early (or on a wrong bracket) is off by more.
    """
    from scipy.optimize import brentq

    rng = np.random.default_rng(11)
    worst, n_iter = 0.0, 0
    for k in range(300):
        landmark = k % 3 == 0
        log_sj = rng.uniform(-8, -2) if landmark else rng.uniform(-3, 1)
        P_i, H_i, A, R = random_pencil(int(rng.integers(2**32)), rng.uniform(-3, 1), log_sj, -2)
        inv = invariants(H_i, P_i, A, R)
        u, _ = om.solve_u(*inv)
        if u == 0.0:
            continue  # omega* = 1 (test_omega_one_exactly_when_trace_condition_holds)
        n_iter += 1
        ref = brentq(lambda s, inv=inv: om.phi_derivatives(s, *inv)[0], 1e-300, om.U_MAX,
                     xtol=1e-300, rtol=4 * np.finfo(float).eps, maxiter=500)  # fmt: skip
        worst = max(worst, abs(u - ref) / ref)
    assert n_iter > 150
    assert worst <= 1e-10, worst


@pytest.mark.parametrize('m', [0, 3, om.VECTOR_MIN_CANDIDATES + 2])
def test_omega_star_batch_is_the_scalar_omega_star_of_each_candidate(m):
    """omega_star_batch for no, a few (the loop driver) and many (vectorized) candidates."""
    pencils = [random_pencil(500 + k, -1.0, -1.0 + (k % 3), -2.0) for k in range(m)]
    A = np.array([p[2] for p in pencils]).reshape(m, 2, 2)
    B = np.array([p[1] @ p[0] @ p[1].T for p in pencils]).reshape(m, 2, 2)
    B = 0.5 * (B + B.transpose(0, 2, 1))
    R = np.array([p[3] for p in pencils]).reshape(m, 2, 2)
    omegas, n = om.omega_star_batch(A, B, R)
    assert omegas.shape == (m,) and n.shape == (m,) and n.dtype == np.int64
    want = [om.omega_star(A[k], B[k], R[k]) for k in range(m)]
    np.testing.assert_array_equal(omegas, [w for w, _ in want])
    np.testing.assert_array_equal(n, [e for _, e in want])
    if m:
        assert (omegas < 1.0).any() and (omegas > 1.0 / 3.0).all()
