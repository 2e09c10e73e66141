"""Planar transforms and the robot's frame chain, for the TF the agent publishes (REP-105).

Owns the one decision of REP-105 a localizer makes: with an ``odom -> ... -> base``
chain published by the robot (its odometry), the localizer publishes ``map -> odom``
= ``map -> base`` composed with the inverse of ``odom -> base``, so every frame keeps one
parent; without it, ``map -> base`` directly. :class:`FrameTree` keeps the latest
transform of each child frame heard on /tf and /tf_static and composes chains; it holds
the latest transform per edge (no interpolation in time: the chain is read at the
estimate's publication, within one odometry period of the estimate's stamp on a robot).
It must not know ROS: the node converts ``geometry_msgs/TransformStamped`` to
:class:`Planar` (x, y, yaw of the z rotation; z, roll, pitch are not estimated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dmv_sched.core.angles import wrap_angle

#: Longest chain walked (a loop on /tf must not hang the agent).
MAX_HOPS = 32


@dataclass(frozen=True)
class Planar:
    """A planar rigid transform: translation (x, y) [m] and rotation yaw [rad] about z.

    As a TF transform parent -> child it maps child coordinates into the parent's:
    p_parent = R(yaw) p_child + (x, y).
    """

    x: float
    y: float
    yaw: float

    def compose(self, other: Planar) -> Planar:
        """Self * other: first ``other`` (b -> c), then self (a -> b): a -> c."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Planar(
            self.x + c * other.x - s * other.y,
            self.y + s * other.x + c * other.y,
            wrap_angle(self.yaw + other.yaw),
        )

    def inverse(self) -> Planar:
        """The transform child -> parent."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return Planar(-(c * self.x + s * self.y), s * self.x - c * self.y, wrap_angle(-self.yaw))


class FrameTree:
    """The latest transform of each child frame (parent, Planar, stamp [ns])."""

    def __init__(self) -> None:
        """An empty tree."""
        self._edges: dict[str, tuple[str, Planar, int]] = {}

    def add(self, parent: str, child: str, tf: Planar, stamp_ns: int) -> None:
        """The transform parent -> child at ``stamp_ns``; kept if not older than the last."""
        old = self._edges.get(child)
        if old is not None and old[0] == parent and old[2] > stamp_ns:
            return
        self._edges[child] = (parent, tf, int(stamp_ns))

    def chain(self, parent: str, child: str) -> Planar | None:
        """Parent -> child composed along the tree, or None without such a chain."""
        tf = Planar(0.0, 0.0, 0.0)
        frame = child
        for _ in range(MAX_HOPS):
            if frame == parent:
                return tf
            edge = self._edges.get(frame)
            if edge is None:
                return None
            up, t, _ = edge
            tf = t.compose(tf)
            frame = up
        return None

    def __len__(self) -> int:
        """Number of child frames known."""
        return len(self._edges)


def map_transform(estimate: Planar, odom_to_base: Planar | None) -> tuple[bool, Planar]:
    """(via_odom, transform) to publish: map -> odom if odom -> base is known, else map -> base.

    ``estimate`` is map -> base (the localizer's pose); map -> odom = (map -> base) *
    (odom -> base)^-1 (REP-105).
    """
    if odom_to_base is None:
        return False, estimate
    return True, estimate.compose(odom_to_base.inverse())
