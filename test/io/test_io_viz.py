"""The visualization's geometry: 2-sigma ellipses, chosen-teammate links, path buffers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from dmv_sched.errors import DmvSchedError
from dmv_sched.io.viz import PathBuffer, ellipse_points, sighted_position


@given(st.floats(0.01, 3.0), st.floats(0.01, 3.0), st.floats(-np.pi, np.pi), st.floats(-50, 50))
def test_ellipse_points_lie_at_mahalanobis_distance_k(sx, sy, angle, cx):
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    P = R @ np.diag([sx**2, sy**2]) @ R.T
    pts = ellipse_points(np.array([cx, 1.0]), P, k=2.0, n=24)
    assert pts.shape == (25, 2)
    np.testing.assert_allclose(pts[0], pts[-1], atol=1e-12)  # closed
    d = pts - [cx, 1.0]
    d2 = np.einsum('ni,ij,nj->n', d, np.linalg.inv(P), d)
    np.testing.assert_allclose(d2, 4.0, rtol=1e-9)


def test_ellipse_of_a_diagonal_covariance_has_its_half_axes():
    pts = ellipse_points(np.array([1.0, 2.0]), np.diag([0.04, 0.01]), k=2.0, n=4)
    # half axes 2 * 0.2 and 2 * 0.1 around (1, 2)
    np.testing.assert_allclose(np.abs(pts[:4] - [1.0, 2.0]).max(axis=0), [0.4, 0.2], atol=1e-12)


def test_ellipse_refuses_bad_covariances_naming_them():
    with pytest.raises(DmvSchedError, match='negative eigenvalue'):
        ellipse_points(np.zeros(2), np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(DmvSchedError, match='finite symmetric 2x2'):
        ellipse_points(np.zeros(2), np.array([[np.nan, 0.0], [0.0, 1.0]]))


def test_sighted_position_is_range_and_bearing_from_the_pose():
    p = sighted_position(np.array([1.0, 2.0, np.pi / 2]), np.array([2.0, -np.pi / 2]))
    np.testing.assert_allclose(p, [3.0, 2.0], atol=1e-12)


def test_path_buffer_decimates_bounds_and_restarts_on_a_jump_back():
    buf = PathBuffer(max_poses=3, min_step_ns=100)
    assert buf.add(0, 0, 0, 0) and not buf.add(50, 1, 0, 0) and buf.add(100, 2, 0, 0)
    buf.add(200, 3, 0, 0)
    buf.add(300, 4, 0, 0)
    assert [p[0] for p in buf.poses] == [100, 200, 300] and buf.version == 4
    buf.add(10, 9, 0, 0)  # the replay restarted
    assert list(buf.poses) == [(10, 9.0, 0.0, 0.0)]
    with pytest.raises(DmvSchedError, match='max_poses must be >= 2'):
        PathBuffer(max_poses=1)
