"""Planar transforms and the REP-105 choice of the TF the agent publishes (protocol/frames.py)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dmv_sched.protocol.frames import FrameTree, Planar, map_transform

coord = st.floats(-50, 50)
angle = st.floats(-math.pi, math.pi)
planar = st.builds(Planar, coord, coord, angle)


def close(a: Planar, b: Planar, tol: float = 1e-9) -> bool:
    dyaw = math.remainder(a.yaw - b.yaw, 2 * math.pi)
    return abs(a.x - b.x) < tol and abs(a.y - b.y) < tol and abs(dyaw) < tol


def test_compose_maps_child_points_into_the_parent():
    a = Planar(1.0, 2.0, math.pi / 2)  # rotate 90 deg, then shift
    b = Planar(1.0, 0.0, 0.0)
    assert close(a.compose(b), Planar(1.0, 3.0, math.pi / 2))


@given(planar, planar)
def test_inverse_undoes_compose(a, b):
    assert close(a.compose(a.inverse()), Planar(0.0, 0.0, 0.0), 1e-9)
    assert close(a.compose(b).compose(b.inverse()), a, 1e-7)


def test_chain_walks_the_tree_and_composes():
    tree = FrameTree()
    tree.add('r/odom', 'r/base_footprint', Planar(2.0, 0.0, math.pi / 2), 10)
    tree.add('r/base_footprint', 'r/base_link', Planar(0.5, 0.0, 0.0), 0)
    assert close(tree.chain('r/odom', 'r/base_link'), Planar(2.0, 0.5, math.pi / 2))
    assert close(tree.chain('r/odom', 'r/odom'), Planar(0.0, 0.0, 0.0))
    assert tree.chain('r/odom', 'other/base_link') is None
    assert tree.chain('map', 'r/base_link') is None


def test_an_older_transform_does_not_replace_a_newer_one():
    tree = FrameTree()
    tree.add('odom', 'base', Planar(1.0, 0.0, 0.0), 20)
    tree.add('odom', 'base', Planar(9.0, 0.0, 0.0), 10)
    assert tree.chain('odom', 'base').x == 1.0


def test_a_loop_on_tf_does_not_hang():
    tree = FrameTree()
    tree.add('a', 'b', Planar(1.0, 0.0, 0.0), 1)
    tree.add('b', 'a', Planar(1.0, 0.0, 0.0), 1)
    assert tree.chain('odom', 'a') is None


@given(planar, planar)
def test_map_to_odom_times_odom_to_base_is_the_estimate(est, odom_base):
    via_odom, map_odom = map_transform(est, odom_base)
    assert via_odom
    assert close(map_odom.compose(odom_base), est, 1e-7)


def test_without_an_odom_chain_the_estimate_is_map_to_base():
    est = Planar(1.0, 2.0, 0.3)
    assert map_transform(est, None) == (False, est)


@pytest.mark.parametrize('yaw', [math.pi - 1e-3, -math.pi + 1e-3])
def test_composed_yaw_stays_wrapped(yaw):
    p = Planar(0.0, 0.0, yaw).compose(Planar(0.0, 0.0, yaw))
    assert -math.pi <= p.yaw < math.pi


def test_the_chain_is_read_at_the_estimates_stamp():
    tree = FrameTree()
    for k in range(10):  # the robot drives 1 m per 100 ms along x
        tree.add('odom', 'base_footprint', Planar(float(k), 0.0, 0.0), 1000 + 100 * k)
    tree.add('base_footprint', 'base', Planar(0.0, 0.5, 0.0), 0, static=True)
    assert close(tree.chain('odom', 'base', 1350), Planar(3.0, 0.5, 0.0))
    assert close(tree.chain('odom', 'base', 1300), Planar(3.0, 0.5, 0.0))
    assert close(tree.chain('odom', 'base'), Planar(9.0, 0.5, 0.0))  # the latest
    assert close(tree.chain('odom', 'base', 5), Planar(0.0, 0.5, 0.0))  # before all: oldest
