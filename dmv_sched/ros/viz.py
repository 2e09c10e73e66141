"""The agent's and the evaluator's visualization publishers (rviz2, Foxglove).

Wiring only; the geometry comes from :mod:`dmv_sched.io.viz`. Everything is in the map
frame (``frame_id``, REP-105 ``map``), stamped with message time, and published from a
steady-clock timer at ``marker_rate`` (at most 2 Hz by default, whatever the replay rate),
and only while someone subscribes, so a replay without a viewer pays nothing but the
pose bookkeeping.

Agent (``AgentViz``, parameter ``publish_markers``; off on robots, on in replays), in the
robot's namespace:

``path`` (nav_msgs/Path)
    the estimate: the poses published on ``pose``, at least 0.1 s apart, the last 2000.
``markers`` (visualization_msgs/MarkerArray), namespaces
    ``ellipse`` (LINE_STRIP: the 2-sigma ellipse of the latest position covariance),
    ``chosen`` (LINE_LIST: at the latest decision, from the robot's pre-update estimate to
    where its measurement of each chosen teammate puts it), ``landmarks`` (CYLINDER per
    surveyed landmark and TEXT_VIEW_FACING with its id, from the ``/landmarks`` map; only
    agents with ``use_landmarks`` draw them).

Evaluator (``GroundTruthPaths``, its parameter ``publish_paths``, on by default: the
evaluator runs where ground truth exists, i.e. in replays): ``robotN/ground_truth_path``
(nav_msgs/Path) of each robot's ground truth (``<its namespace>/ground_truth_path``).
"""

from __future__ import annotations

from collections.abc import Mapping

from geometry_msgs.msg import Point, PoseStamped
from nav_msgs.msg import Path
from rclpy.clock import Clock, ClockType
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from dmv_sched.errors import DmvSchedError
from dmv_sched.io.viz import PathBuffer, ellipse_points, path_cdr, sighted_position
from dmv_sched.ros import convert
from dmv_sched.ros.qos import OUTPUT_QOS

#: publications per second of the markers and paths at most (steady clock) by default
DEFAULT_RATE_HZ = 2.0
#: colours (r, g, b) per robot id, cycled (the renderer uses the same)
_COLOURS = (
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.4, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
)


def colour(robot: int, alpha: float = 1.0) -> ColorRGBA:
    """The robot's colour (the renderer uses the same table)."""
    r, g, b = _COLOURS[(int(robot) - 1) % len(_COLOURS)]
    return ColorRGBA(r=r, g=g, b=b, a=alpha)


def path_msg(buffer: PathBuffer, frame_id: str) -> Path:
    """A nav_msgs/Path of ``buffer``'s poses (stamped with the last pose's time).

    The definition of what is published; the publishers send the same message as bytes
    (:func:`dmv_sched.io.viz.path_cdr`, cheaper than this one object per pose).
    """
    msg = Path()
    msg.header.frame_id = frame_id
    for t, x, y, yaw in buffer.poses:
        ps = PoseStamped()
        ps.header.frame_id = frame_id
        convert.set_stamp(ps.header.stamp, t)
        ps.pose.position.x, ps.pose.position.y = x, y
        _, _, qz, qw = convert.yaw_to_quaternion(yaw)
        ps.pose.orientation.z, ps.pose.orientation.w = qz, qw
        msg.poses.append(ps)
    if buffer.poses:
        convert.set_stamp(msg.header.stamp, buffer.poses[-1][0])
    return msg


def _marker(ns: str, mid: int, kind: int, frame_id: str, t_ns: int) -> Marker:
    m = Marker(ns=ns, id=mid, type=kind, action=Marker.ADD)
    m.header.frame_id = frame_id
    convert.set_stamp(m.header.stamp, t_ns)
    m.pose.orientation.w = 1.0
    m.frame_locked = False
    return m


def _points(xy) -> list[Point]:
    return [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in xy]


class AgentViz:
    """One agent's ``path`` and ``markers`` (see the module docstring)."""

    def __init__(self, node, robot_id: int, frame_id: str, rate_hz: float, landmarks: bool):
        """Create the publishers and the steady timer on ``node``."""
        self.node, self.robot, self.frame_id = node, int(robot_id), frame_id
        self.draw_landmarks = bool(landmarks)
        self.path = PathBuffer()
        self.belief = None
        self.links: tuple[int, list] | None = None  # (stamp, [(from xy, to xy)])
        self.landmarks: Mapping[int, object] = {}
        self.path_pub = node.create_publisher(Path, 'path', OUTPUT_QOS)
        self.marker_pub = node.create_publisher(MarkerArray, 'markers', OUTPUT_QOS)
        self._sent_version = -1
        self._sent_key = None
        self.errors = 0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0 / rate_hz, self.publish, clock=steady)

    # -- hooks of the agent node (cheap: no message is built here) -----------------------
    def on_pose(self, belief) -> None:
        """The estimate just published on ``pose``."""
        self.belief = belief
        self.path.add(belief.stamp_ns, *(float(v) for v in belief.x[:3]))

    def on_decision(self, report) -> None:
        """A measurement step's decision: the links to its chosen teammates."""
        base = report.pre_update
        if base is None:
            return
        z = {c.target_id: c.z for c in report.candidate_objs}
        links = [(base.x[:2], sighted_position(base.x, z[j])) for j in report.chosen if j in z]
        self.links = (report.stamp_ns, links)

    def on_landmarks(self, survey: Mapping[int, object]) -> None:
        """The surveyed landmarks (records with x, y)."""
        self.landmarks = dict(survey)

    # -- the timer -----------------------------------------------------------------------
    def publish(self) -> None:
        """Publish path and markers if someone listens and they changed since the last time."""
        if self.belief is None:
            return
        try:
            if (
                self.path_pub.get_subscription_count() > 0
                and self.path.version != self._sent_version
            ):
                self.path_pub.publish(path_cdr(self.path.poses, self.frame_id))
                self._sent_version = self.path.version
            key = (self.belief.stamp_ns, self.links, len(self.landmarks))
            if self.marker_pub.get_subscription_count() > 0 and key != self._sent_key:
                self.marker_pub.publish(self.markers())
                self._sent_key = key
        except DmvSchedError as err:  # e.g. a covariance the ellipse refuses: say, go on
            self.errors += 1
            if self.errors <= 3:
                self.node.get_logger().warning(f'markers not published: {err}')

    def markers(self) -> MarkerArray:
        """The MarkerArray of the latest estimate, decision and the landmarks."""
        b = self.belief
        out = MarkerArray()
        e = _marker('ellipse', self.robot, Marker.LINE_STRIP, self.frame_id, b.stamp_ns)
        e.scale.x = 0.02
        e.color = colour(self.robot)
        e.points = _points(ellipse_points(b.x[:2], b.P[:2, :2], k=2.0))
        out.markers.append(e)
        links = _marker('chosen', self.robot, Marker.LINE_LIST, self.frame_id, b.stamp_ns)
        links.scale.x = 0.015
        links.color = colour(self.robot, 0.8)
        if self.links is not None:
            convert.set_stamp(links.header.stamp, self.links[0])
            links.points = _points([p for pair in self.links[1] for p in pair])
        if not links.points:
            links.action = Marker.DELETE
        out.markers.append(links)
        if self.draw_landmarks:
            out.markers.extend(landmark_markers(self.landmarks, self.frame_id, b.stamp_ns))
        return out


def landmark_markers(survey: Mapping[int, object], frame_id: str, t_ns: int) -> list[Marker]:
    """A grey cylinder and an id label per landmark."""
    out = []
    for lid, lm in sorted(survey.items()):
        c = _marker('landmarks', int(lid), Marker.CYLINDER, frame_id, t_ns)
        c.pose.position.x, c.pose.position.y, c.pose.position.z = float(lm.x), float(lm.y), 0.1
        c.scale.x = c.scale.y = 0.15
        c.scale.z = 0.2
        c.color = ColorRGBA(r=0.4, g=0.4, b=0.4, a=0.9)
        out.append(c)
        label = _marker('landmark_ids', int(lid), Marker.TEXT_VIEW_FACING, frame_id, t_ns)
        label.pose.position.x, label.pose.position.y = float(lm.x), float(lm.y)
        label.pose.position.z = 0.35
        label.scale.z = 0.2
        label.color = ColorRGBA(r=0.1, g=0.1, b=0.1, a=1.0)
        label.text = str(lid)
        out.append(label)
    return out


class GroundTruthPaths:
    """The evaluator's ``robotN/ground_truth_path`` publishers (see the module docstring)."""

    def __init__(self, node, namespaces: Mapping[int, str], frame_id: str, rate_hz: float):
        """One Path publisher per robot (id -> its namespace); a steady timer at ``rate_hz``."""
        self.frame_id = frame_id
        team = list(namespaces)
        self.buffers = {r: PathBuffer() for r in team}
        self.pubs = {
            r: node.create_publisher(Path, f'{ns}/ground_truth_path', OUTPUT_QOS)
            for r, ns in namespaces.items()
        }
        self.sent = dict.fromkeys(team, -1)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(1.0 / rate_hz, self.publish, clock=steady)

    def add(self, robot: int, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        """A ground-truth pose of ``robot``."""
        buf = self.buffers.get(robot)
        if buf is not None:
            buf.add(stamp_ns, x, y, yaw)

    def publish(self) -> None:
        """Publish each changed path that has a subscriber."""
        for r, pub in self.pubs.items():
            buf = self.buffers[r]
            if buf.poses and buf.version != self.sent[r] and pub.get_subscription_count() > 0:
                pub.publish(path_cdr(buf.poses, self.frame_id))
                self.sent[r] = buf.version


def maybe_agent_viz(node, values: Mapping, robot_id: int, frame_id: str, landmarks: bool):
    """An :class:`AgentViz` if ``publish_markers`` is set, else None."""
    if not values['publish_markers']:
        return None
    return AgentViz(node, robot_id, frame_id, float(values['marker_rate']), landmarks)


__all__ = [
    'AgentViz',
    'GroundTruthPaths',
    'colour',
    'landmark_markers',
    'maybe_agent_viz',
    'path_msg',
]
