"""QoS conversions and the project's per-topic QoS choices.

rosbag2 stores each connection's offered QoS; rosbags and rclpy use the same
numeric policy values (those of rmw), so conversion is by value.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

#: /clock as ros2 bag play offers it: latest only, best effort.
CLOCK_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: Sensor streams replayed from bags (odometry, measurements, ground truth): reliable,
#: and a queue deep enough that a reader falling behind (a loaded machine, a fast replay)
#: loses nothing: 20000 samples are ~55 s of a 5x replay at UTIAS's ~75 Hz odometry.
#: Measured: at depth 1000 a 5x replay on a machine at load 20 lost a third of the
#: odometry and 56% of the decisions differed from the offline engine; at 20000, none.
STREAM_QOS = QoSProfile(
    depth=20000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: Teammate metadata: best effort (a lost sample is superseded by the next; no
#: retransmission traffic on a lossy link), keep last 2000: a step at t uses the latest
#: sample stamped before t, so a reader that falls behind (a loaded machine, a fast
#: replay) must still get the samples around t rather than only the newest (2000
#: samples = 40 s of a 5x replay at 10 Hz from one teammate). Measured at depth 20 on a
#: machine at load 20: ~100 steps per agent found a teammate's metadata missing or stale
#: and 85% of the decisions differed from the offline engine. The depth also bounds what
#: a flood can queue at the reader (2000 small samples, well under a megabyte).
METADATA_QOS = QoSProfile(
    depth=2000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: Outputs for users and the evaluator (pose, schedule, diagnostics): reliable, and deep
#: enough (2000 poses = 40 s of a 5x replay at 10 Hz) that an evaluator falling behind on
#: a loaded machine loses nothing.
OUTPUT_QOS = QoSProfile(
    depth=2000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: initialpose / set_pose: reliable, volatile, depth 10 (what rviz2's 2D Pose Estimate
#: offers; a pose sent before the agent was up is not replayed to it).
POSE_INPUT_QOS = QoSProfile(
    depth=10,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /tf as tf2_ros broadcasters and listeners use it: reliable, volatile, depth 100.
TF_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: /tf_static as tf2_ros uses it: reliable, transient local (late joiners get it).
TF_STATIC_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

#: Data published once that late joiners must still get (the landmark map).
LATCHED_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _duration(t) -> Duration | None:
    """Convert a rosbags QosTime to a Duration; None if unset (0 or the infinite sentinel)."""
    sec, nsec = int(t.sec), int(t.nsec)
    if (sec == 0 and nsec == 0) or sec >= 0x7FFFFFFF:
        return None
    return Duration(seconds=sec, nanoseconds=nsec)


def _value(policy) -> int:
    """The rmw number of a rosbags policy enum (or of a plain int)."""
    return int(getattr(policy, 'value', policy))


def qos_from_bag(profiles, default: QoSProfile = STREAM_QOS) -> QoSProfile:
    """The QoS to publish a bag connection with: its first offered profile, else default.

    Depth is raised to the default's so a fast replay does not overrun readers that
    asked for more history than the recorder's publisher used.
    """
    if not profiles:
        return default
    p = profiles[0]
    history, reliability = _value(p.history), _value(p.reliability)
    durability, liveliness = _value(p.durability), _value(p.liveliness)
    kwargs = {
        'history': HistoryPolicy(history) if history in (1, 2) else default.history,
        'depth': max(int(p.depth), default.depth),
        'reliability': ReliabilityPolicy(reliability)
        if reliability in (1, 2)
        else default.reliability,
        'durability': DurabilityPolicy(durability) if durability in (1, 2) else default.durability,
    }
    if liveliness in (1, 3):
        kwargs['liveliness'] = LivelinessPolicy(liveliness)
    for name in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        d = _duration(getattr(p, name))
        if d is not None:
            kwargs[name] = d
    if kwargs['durability'] == DurabilityPolicy.TRANSIENT_LOCAL:
        kwargs['depth'] = max(int(p.depth), 1)
    return QoSProfile(**kwargs)
