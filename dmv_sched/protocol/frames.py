"""Planar transforms and the robot's frame chain, for the TF the agent publishes (REP-105).

Owns the one decision of REP-105 a localizer makes: with an ``odom -> ... -> base``
chain published by the robot (its odometry), the localizer publishes ``map -> odom``
= ``map -> base`` composed with the inverse of ``odom -> base``, so every frame keeps one
parent; without it, ``map -> base`` directly. :class:`FrameTree` keeps the recent
transforms of each child frame heard on /tf (the last :data:`HISTORY` per edge) and the
static ones of /tf_static, and composes a chain at the estimate's stamp: each hop is its
latest transform stamped at or before it (no interpolation: at most one period of the
robot's TF off; a static hop holds at any time).
It must not know ROS: the node converts ``geometry_msgs/TransformStamped`` to
:class:`Planar` (x, y, yaw of the z rotation; z, roll, pitch are not estimated).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass

from dmv_sched.core.angles import wrap_angle

#: Longest chain walked (a loop on /tf must not hang the agent).
MAX_HOPS = 32
#: Transforms kept per edge of /tf (at a robot's 20-100 Hz: 2-10 s).
HISTORY = 200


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


class _Edge:
    """One child frame's parent and its transforms by stamp (one, for a static edge)."""

    def __init__(self, parent: str, static: bool) -> None:
        self.parent = parent
        self.static = static
        self.stamps: deque[int] = deque(maxlen=1 if static else HISTORY)
        self.tfs: deque[Planar] = deque(maxlen=1 if static else HISTORY)

    def at(self, stamp_ns: int | None) -> Planar:
        """The latest transform stamped at or before ``stamp_ns`` (the oldest if none is)."""
        if self.static or stamp_ns is None:
            return self.tfs[-1]
        k = bisect.bisect_right(self.stamps, stamp_ns) - 1
        return self.tfs[max(k, 0)]


class FrameTree:
    """The recent transforms of each child frame: parent, and Planar by stamp [ns]."""

    def __init__(self) -> None:
        """An empty tree."""
        self._edges: dict[str, _Edge] = {}

    def add(
        self, parent: str, child: str, tf: Planar, stamp_ns: int, *, static: bool = False
    ) -> None:
        """The transform parent -> child at ``stamp_ns`` (static: at any time).

        A new parent replaces the edge; a transform older than the edge's newest is
        dropped (one publisher's stream arrives in order).
        """
        edge = self._edges.get(child)
        if edge is None or edge.parent != parent or edge.static != static:
            edge = self._edges[child] = _Edge(parent, static)
        elif edge.stamps and stamp_ns < edge.stamps[-1]:
            return
        edge.stamps.append(int(stamp_ns))
        edge.tfs.append(tf)

    def chain(self, parent: str, child: str, stamp_ns: int | None = None) -> Planar | None:
        """Parent -> child composed along the tree at ``stamp_ns`` (None: the latest).

        None without such a chain.
        """
        tf = Planar(0.0, 0.0, 0.0)
        frame = child
        for _ in range(MAX_HOPS):
            if frame == parent:
                return tf
            edge = self._edges.get(frame)
            if edge is None:
                return None
            tf = edge.at(stamp_ns).compose(tf)
            frame = edge.parent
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
