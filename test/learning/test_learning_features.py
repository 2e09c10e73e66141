import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import (
    FEATURE_SETS,
    FeatureSpec,
    build_features,
    get_feature_spec,
    prior_trace,
)


def random_spd(rng, scale=1.0):
    A = rng.normal(size=(3, 3))
    return scale * (A @ A.T + 0.1 * np.eye(3))


def candidates(rng, m):
    x = np.array([1.5, -2.0, 0.7])
    P = random_spd(rng, 0.01)
    R = np.diag([0.147**2, 0.1**2])
    tj = rng.uniform(0.01, 1.0, m)
    z = np.column_stack([rng.uniform(0.5, 5.0, m), rng.uniform(-np.pi, np.pi, m)])
    return x, P, R, tj, z


def test_registry_specs_are_consistent():
    known = {'paper16', 'paper16+z', 'los12', 'los_pc14', 'los_n12', 'los_npc14'}
    assert set(FEATURE_SETS) == known
    assert FEATURE_SETS['los_npc14'].metadata == 'position_cov'
    assert FEATURE_SETS['los_pc14'].n_features == 14
    assert FEATURE_SETS['los_pc14'].metadata == 'position_cov'
    assert FEATURE_SETS['los_pc14'].names[:11] == FEATURE_SETS['los12'].names[:11]
    assert FEATURE_SETS['paper16'].n_features == 16
    assert FEATURE_SETS['paper16+z'].n_features == 18
    assert FEATURE_SETS['los12'].n_features == 12
    for spec in FEATURE_SETS.values():
        assert len(set(spec.names)) == spec.n_features
        assert FeatureSpec.from_dict(spec.to_dict()) is spec
    assert FEATURE_SETS['paper16+z'].names[:16] == FEATURE_SETS['paper16'].names


@pytest.mark.parametrize('name', sorted(FEATURE_SETS))
def test_shapes_and_dtype(name):
    rng = np.random.default_rng(0)
    x, P, R, tj, z = candidates(rng, 7)
    if FEATURE_SETS[name].metadata == 'position_cov':
        tj = np.column_stack([tj, 0.1 * tj, 0.5 * tj])  # [Pxx, Pxy, Pyy], SPD
    f = build_features(name, x, P, R, tj, z)
    assert f.shape == (7, FEATURE_SETS[name].n_features)
    assert f.dtype == np.float32
    assert np.isfinite(f).all()
    np.testing.assert_allclose(prior_trace(name, f), np.trace(P), rtol=1e-6)


def test_paper16_column_order():
    rng = np.random.default_rng(1)
    x, P, R, tj, z = candidates(rng, 3)
    R = np.array([[0.02, 0.001], [0.001, 0.01]])
    f = build_features('paper16', x, P, R, tj).astype(np.float64)
    np.testing.assert_allclose(f[:, 0:3], np.broadcast_to(x, (3, 3)), rtol=1e-6)
    np.testing.assert_allclose(f[:, 3:12], np.broadcast_to(P.reshape(9), (3, 9)), rtol=1e-6)
    np.testing.assert_allclose(f[:, 12:15], [[0.02, 0.001, 0.01]] * 3, rtol=1e-6)
    np.testing.assert_allclose(f[:, 15], tj, rtol=1e-6)
    fz = build_features('paper16+z', x, P, R, tj, z)
    np.testing.assert_array_equal(fz[:, :16], f.astype(np.float32))
    np.testing.assert_allclose(fz[:, 16:], z, rtol=1e-6)


def test_heading_is_wrapped():
    rng = np.random.default_rng(2)
    x, P, R, tj, z = candidates(rng, 2)
    a = build_features('paper16', x, P, R, tj)
    b = build_features('paper16', x + [0, 0, 2 * np.pi], P, R, tj)
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_single_belief_broadcasts_like_per_row():
    rng = np.random.default_rng(3)
    x, P, R, tj, z = candidates(rng, 5)
    one = build_features('los12', x, P, R, tj, z)
    rows = build_features(
        'los12', np.tile(x, (5, 1)), np.tile(P, (5, 1, 1)), np.tile(R, (5, 1, 1)), tj, z
    )
    np.testing.assert_array_equal(one, rows)


def rotation_about_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@settings(max_examples=40, deadline=None)
@given(
    angle=st.floats(-np.pi, np.pi),
    dx=st.floats(-20, 20),
    dy=st.floats(-20, 20),
    seed=st.integers(0, 2**31),
)
@example(angle=np.pi, dx=0.0, dy=0.0, seed=0)  # a half turn: yaw through the +-pi seam
@example(angle=-np.pi, dx=20.0, dy=-20.0, seed=1)
@example(angle=0.0, dx=0.0, dy=0.0, seed=2)  # the identity
def test_los12_is_invariant_to_the_world_frame(angle, dx, dy, seed):
    """Rotating and translating the world frame changes nothing in the LOS features."""
    rng = np.random.default_rng(seed)
    x, P, R, tj, z = candidates(rng, 4)
    T = rotation_about_z(angle)
    x2 = T @ x + [dx, dy, angle]
    P2 = T @ P @ T.T
    a = build_features('los12', x, P, R, tj, z)
    b = build_features('los12', x2, P2, R, tj, z)
    np.testing.assert_allclose(a, b, atol=2e-5)


@settings(max_examples=40, deadline=None)
@given(angle=st.floats(-np.pi, np.pi), seed=st.integers(0, 2**31))
@example(angle=np.pi, seed=0)
@example(angle=-np.pi, seed=1)
@example(angle=0.5 * np.pi, seed=2)
def test_los_pc14_is_invariant_to_the_world_frame(angle, seed):
    """Rotating the world rotates both position blocks; the LOS features do not change."""
    rng = np.random.default_rng(seed)
    x, P, R, _, z = candidates(rng, 4)
    B = rng.normal(size=(4, 2, 2))
    Pj = B @ B.transpose(0, 2, 1) + 0.05 * np.eye(2)
    T = rotation_about_z(angle)
    Pj2 = T[:2, :2] @ Pj @ T[:2, :2].T

    def pc(M):
        return np.stack([M[:, 0, 0], M[:, 0, 1], M[:, 1, 1]], axis=1)

    a = build_features('los_pc14', x, P, R, pc(Pj), z)
    b = build_features('los_pc14', T @ x + [0, 0, angle], T @ P @ T.T, R, pc(Pj2), z)
    np.testing.assert_allclose(a, b, atol=2e-5)
    with pytest.raises(LearningError, match=r'position_cov metadata has shape \(4,\)'):
        build_features('los_pc14', x, P, R, np.ones(4), z)


def test_errors():
    rng = np.random.default_rng(4)
    x, P, R, tj, z = candidates(rng, 3)
    with pytest.raises(LearningError, match=r"unknown feature set 'nope'; known: los12"):
        build_features('nope', x, P, R, tj)
    with pytest.raises(LearningError, match=r"'paper16\+z' needs the measurements z"):
        build_features('paper16+z', x, P, R, tj)
    with pytest.raises(LearningError, match=r'P_i has shape \(2, 2\); expected \(3, 3\)'):
        build_features('paper16', x, np.eye(2), R, tj)
    with pytest.raises(LearningError, match=r'trace_j has shape \(3, 1\); expected \(m,\)'):
        build_features('paper16', x, P, R, tj[:, None])
    with pytest.raises(LearningError, match=r'z has shape \(2, 2\); expected \(2,\) or \(3, 2\)'):
        build_features('los12', x, P, R, tj, z[:2])
    with pytest.raises(LearningError, match=r'trace_j must be > 0 .* row 1 has -1.0'):
        build_features('los12', x, P, R, np.array([0.1, -1.0, 0.2]), z)


def test_spec_from_card_mismatch():
    data = get_feature_spec('paper16').to_dict()
    data['version'] = 99
    with pytest.raises(LearningError, match=r"'paper16' v99 .* does not match this package"):
        FeatureSpec.from_dict(data)
    with pytest.raises(LearningError, match=r'lacks name/version/names'):
        FeatureSpec.from_dict({'name': 'paper16'})


def reference_los(x, P, R, meta, z, pc: bool, ratio: bool):
    """The line-of-sight features written out with rotation matrices (no shared code).

    C = [e_l e_a] with e_l = (cos t, sin t), t = phi_i + bearing: the world angle of the
    line of sight; the position block of P_i (and P_j's) taken into that frame by
    C^T P C, the heading kept; correlations from the rotated 3x3 covariance. ``ratio``:
    the position variances (and R00, the teammate's) divided by the squared range.
    """
    rows = []
    for zk, mk in zip(z, meta, strict=True):
        t = x[2] + zk[1]
        c, s = math.cos(t), math.sin(t)
        T = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # columns e_l, e_a, e_phi
        Q = T.T @ P @ T
        r2 = zk[0] ** 2 if ratio else 1.0
        row = [
            math.log(np.trace(P)),
            math.log(Q[0, 0] / r2),
            math.log(Q[1, 1] / r2),
            math.log(Q[2, 2]),
            Q[0, 1] / math.sqrt(Q[0, 0] * Q[1, 1]),
            Q[0, 2] / math.sqrt(Q[0, 0] * Q[2, 2]),
            Q[1, 2] / math.sqrt(Q[1, 1] * Q[2, 2]),
            math.log(zk[0]),
            math.log(R[0, 0] / r2),
            math.log(R[1, 1]),
            R[0, 1] / math.sqrt(R[0, 0] * R[1, 1]),
        ]
        if pc:
            Pj = np.array([[mk[0], mk[1]], [mk[1], mk[2]]])
            Qj = T[:2, :2].T @ Pj @ T[:2, :2]
            row += [
                math.log(Qj[0, 0] / r2),
                math.log(Qj[1, 1] / r2),
                Qj[0, 1] / math.sqrt(Qj[0, 0] * Qj[1, 1]),
            ]
        else:
            row.append(math.log(mk / r2))
        rows.append(row)
    return np.array(rows)


@pytest.mark.parametrize(
    ('name', 'pc', 'ratio'),
    [
        ('los12', False, False),
        ('los_pc14', True, False),
        ('los_n12', False, True),  # the default dnn model's features (trace metadata)
        ('los_npc14', True, True),  # the default position_cov model's
    ],
)
@pytest.mark.parametrize('seed', range(3))
def test_los_features_equal_an_explicit_rotation_of_the_covariances(name, pc, ratio, seed):
    """Each column against C^T P C by hand: a swapped along/across pair, a bearing sign, a
    missing r^2 or a correlation of the wrong pair changes a value far beyond float32."""
    rng = np.random.default_rng(40 + seed)
    x, P, R, tj, z = candidates(rng, 5)
    x = np.array([3.0, -1.0, 2.9])  # yaw near +pi: the line of sight crosses the seam
    R = np.array([[0.03, 0.004], [0.004, 0.01]])  # correlated: rho_R is not 0
    z[0, 1] = 0.5 * math.pi  # a teammate to the left: along and across differ most
    if pc:
        B = rng.normal(size=(5, 2, 2))
        Pj = 0.1 * (B @ B.transpose(0, 2, 1)) + 0.01 * np.eye(2)
        meta = np.stack([Pj[:, 0, 0], Pj[:, 0, 1], Pj[:, 1, 1]], axis=1)
    else:
        meta = tj
    want = reference_los(x, P, R, meta, z, pc, ratio)
    got = build_features(name, x, P, R, meta, z).astype(np.float64)
    np.testing.assert_allclose(got, want, rtol=2e-6, atol=2e-6)
