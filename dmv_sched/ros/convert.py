"""Conversions between ROS messages and the core's plain types, with validation.

Everything that arrives from the network is checked here before it reaches the
core: a bad message raises :class:`Rejected` with a short machine-readable
``reason`` (the diagnostics counter key) and a human-readable detail naming the
field and value. Nodes count and log rejections; they never crash on them.

Frames and units (REP-103/105): poses in ``map``, metres and radians; the 3x3
(x, y, yaw) covariance maps into the 6x6 (x, y, z, roll, pitch, yaw) covariance
of ``geometry_msgs/PoseWithCovariance`` at rows/columns 0, 1, 5; z, roll and
pitch are not estimated by a planar filter and get variance 0, as AMCL writes them
(rviz2 draws a pose's covariance as the 2D ellipse and the yaw cone only when those
are <= 0; a large value drew a ~2 km ellipsoid that hid them). Twists: v at index 0
and w at index 35 of the 6x6 (linear x, angular z).
"""

from __future__ import annotations

import math
import struct

import numpy as np

from dmv_sched.core.agent import (
    COMPACT,
    FULL,
    BeliefForm,
    Metadata,
    MetadataVariant,
    RelativeMeasurement,
    StepReport,
)
from dmv_sched.core.belief import Belief
from dmv_sched.errors import DmvSchedError
from dmv_sched.protocol.answering import Answer, ResultCode
from dmv_sched.protocol.runtime import StepCost

#: 6x6 indices of x, y, yaw in a PoseWithCovariance covariance.
POSE6_INDEX = (0, 1, 5)
#: Variance reported for the unestimated z [m^2], roll and pitch [rad^2]: 0, as AMCL
#: (rviz2 then shows the planar ellipse and yaw cone).
UNKNOWN_VARIANCE = 0.0
#: 6x6 indices of v (linear x) and w (angular z) in a TwistWithCovariance covariance.
TWIST6_INDEX = (0, 5)
#: Belief form -> the Belief.msg constant (FULL=0, COMPACT=1).
FORM_CODE = {BeliefForm.FULL: 0, BeliefForm.COMPACT: 1}


class Rejected(DmvSchedError):  # noqa: N818 - it is a verdict, not only an error
    """A message that must not reach the estimator; ``reason`` is the counter key."""

    def __init__(self, reason: str, detail: str) -> None:
        """Store the counter key and the detail."""
        super().__init__(detail)
        self.reason = reason


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> int nanoseconds."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp, t_ns: int) -> None:
    """Write int nanoseconds into a builtin_interfaces/Time."""
    stamp.sec, stamp.nanosec = divmod(int(t_ns), 1_000_000_000)


_CDR_ORDER = {0: '>', 1: '<'}  # encapsulation kind -> byte order (plain CDR, big / little)


def _cdr_header(raw: bytes) -> tuple[str, int, int]:
    """(byte order, stamp [ns], end) of CDR bytes whose message starts with a std_msgs/Header.

    After the 4-byte encapsulation header: stamp sec int32 and nanosec uint32 at 0 and 4,
    frame_id uint32 length L (with its NUL) at 8, then its L bytes; ``end`` = 12 + L is the
    offset after them, from the payload's start (CDR aligns from there). IndexError,
    KeyError or struct.error for bytes that are not that (the callers reject them).
    """
    order = _CDR_ORDER[raw[1]]
    sec, nsec, n = struct.unpack_from(order + 'iII', raw, 4)
    return order, sec * 1_000_000_000 + nsec, 12 + n


def twist_stamped_from_cdr(raw: bytes) -> tuple[int, float, float]:
    """(stamp [ns], twist.linear.x [m/s], twist.angular.z [rad/s]) of a serialized TwistStamped.

    Reads the three fields straight from the CDR bytes (what a ``raw=True`` subscription
    gets) without building the six Python message objects of a deserialization. Layout
    (XCDR1, offsets from the 4-byte encapsulation header): header.stamp sec int32 and
    nanosec uint32 at 0 and 4; frame_id uint32 length L (with its NUL) at 8, then L bytes;
    the twist's six doubles (linear x y z, angular x y z) from the next multiple of 8.
    Raises :class:`Rejected` (reason ``bad_odometry``) for bytes that are not that.
    """
    try:
        order, t_ns, end = _cdr_header(raw)
        v, w = struct.unpack_from(order + 'd32xd', raw, 4 + ((end + 7) & ~7))
    except (IndexError, KeyError, struct.error) as err:
        raise Rejected(
            'bad_odometry', f'odometry of {len(raw)} bytes is not a CDR TwistStamped ({err})'
        ) from err
    return t_ns, v, w


def clock_cdr(t_ns: int) -> bytes:
    """A rosgraph_msgs/Clock at ``t_ns`` [ns] as CDR bytes (little endian), to publish raw.

    Layout: the encapsulation header (CDR_LE), then clock.sec int32 and clock.nanosec uint32.
    """
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    return struct.pack('<4siI', b'\x00\x01\x00\x00', sec, nsec)


def pose_stamped_from_cdr(raw: bytes) -> tuple[int, str, float, float, float]:
    """(stamp [ns], frame_id, x [m], y [m], yaw [rad]) of a serialized PoseStamped.

    Like :func:`twist_stamped_from_cdr`, straight from the CDR bytes of a ``raw=True``
    subscription: header as there, then the pose's seven doubles (position x y z,
    orientation x y z w) from the next multiple of 8. Raises :class:`Rejected` (reason
    ``bad_ground_truth``) for bytes that are not that.
    """
    try:
        order, t_ns, end = _cdr_header(raw)
        frame = raw[16 : max(4 + end - 1, 16)].decode()  # without its NUL
        x, y, _, qx, qy, qz, qw = struct.unpack_from(order + '7d', raw, 4 + ((end + 7) & ~7))
    except (IndexError, KeyError, struct.error, UnicodeDecodeError) as err:
        raise Rejected(
            'bad_ground_truth', f'ground truth of {len(raw)} bytes is not a CDR PoseStamped ({err})'
        ) from err
    return t_ns, frame, x, y, quaternion_to_yaw(qx, qy, qz, qw)


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """Rotation about z by ``yaw`` as (x, y, z, w)."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] of a quaternion (rotation about z; roll and pitch ignored)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_to_array(pose) -> np.ndarray:
    """geometry_msgs/Pose -> [x m, y m, yaw rad] (not validated: may hold NaN)."""
    q = pose.orientation
    return np.array([pose.position.x, pose.position.y, quaternion_to_yaw(q.x, q.y, q.z, q.w)])


def _spd(P: np.ndarray) -> bool:
    if not np.all(np.isfinite(P)) or not np.allclose(P, P.T, rtol=1e-9, atol=1e-12):
        return False
    try:
        np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return False
    return True


# -- poses ----------------------------------------------------------------------------
def fill_pose_with_covariance(msg, belief: Belief) -> None:
    """Write a belief into a PoseWithCovariance (pose + 6x6 covariance)."""
    x, y, yaw = (float(v) for v in belief.x)
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = x, y, 0.0
    qx, qy, qz, qw = yaw_to_quaternion(yaw)
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = qx, qy, qz, qw
    cov = np.zeros((6, 6))
    cov[2, 2] = cov[3, 3] = cov[4, 4] = UNKNOWN_VARIANCE
    idx = POSE6_INDEX
    cov[np.ix_(idx, idx)] = belief.P
    msg.covariance = cov.ravel().tolist()


def belief_from_pose_with_covariance(msg, t_ns: int) -> Belief:
    """Read a PoseWithCovariance back into a Belief (validated)."""
    p, o = msg.pose.position, msg.pose.orientation
    cov = np.asarray(msg.covariance, dtype=float).reshape(6, 6)
    P = cov[np.ix_(POSE6_INDEX, POSE6_INDEX)]
    x = np.array([p.x, p.y, quaternion_to_yaw(o.x, o.y, o.z, o.w)])
    if not np.all(np.isfinite(x)) or not _spd(P):
        raise Rejected('bad_pose', f'pose {x.tolist()} / covariance {P.tolist()} is not valid')
    return Belief(x, P, int(t_ns))


def initial_pose_from_msg(msg, map_frame: str, default_cov) -> tuple[np.ndarray, np.ndarray, int]:
    """PoseWithCovarianceStamped (initialpose, set_pose) -> (x, P 3x3, stamp ns), validated.

    The frame must be ``map_frame``; the pose finite; the (x, y, yaw) block of the
    covariance (rows/columns 0, 1, 5) symmetric positive definite, or all zeros (then
    ``default_cov``, the initial_covariance diagonal, is used). Raises Rejected with
    reason ``initial_pose_wrong_frame``, ``initial_pose_not_finite`` or
    ``initial_pose_not_pd``.
    """
    frame = msg.header.frame_id
    if frame != map_frame:
        raise Rejected(
            'initial_pose_wrong_frame',
            f'initial pose in frame {frame!r}, expected {map_frame!r} (map_frame); set '
            'header.frame_id (rviz2: Fixed Frame) to the map frame',
        )
    x = pose_to_array(msg.pose.pose)
    q = msg.pose.pose.orientation
    quat = np.array([q.x, q.y, q.z, q.w], dtype=float)
    if not np.all(np.isfinite(x)) or not np.all(np.isfinite(quat)) or not np.any(quat):
        raise Rejected(
            'initial_pose_not_finite',
            f'initial pose {x.tolist()} (quaternion {quat.tolist()}) is not a finite pose',
        )
    cov = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    P = cov[np.ix_(POSE6_INDEX, POSE6_INDEX)]
    if np.all(np.isfinite(P)) and not np.any(P):
        P = np.diag(np.asarray(default_cov, dtype=float))
    elif not _spd(P):
        raise Rejected(
            'initial_pose_not_pd',
            f'initial pose covariance (x, y, yaw block) {P.tolist()} is not symmetric '
            'positive definite; give variances > 0 at indices 0, 7, 35 (or all zeros for '
            'initial_covariance)',
        )
    return x, P, stamp_ns(msg.header.stamp)


def odometry_twist(msg, use_covariance: bool) -> tuple[float, float, tuple[float, float] | None]:
    """nav_msgs/Odometry -> (v [m/s], w [rad/s], (var_v, var_w) or None).

    The twist is in the child (body) frame: v = twist.linear.x, w = twist.angular.z.
    With ``use_covariance`` the variances at indices 0 and 35 are returned when both
    are finite, >= 0 and not both 0; else None (the motion model's noise is used).
    Raises Rejected('bad_odometry') for a non-finite twist.
    """
    v, w = float(msg.twist.twist.linear.x), float(msg.twist.twist.angular.z)
    if not (math.isfinite(v) and math.isfinite(w)):
        raise Rejected('bad_odometry', f'odometry v={v!r} w={w!r} is not finite')
    if not use_covariance:
        return v, w, None
    cov = msg.twist.covariance
    var_v, var_w = float(cov[0]), float(cov[35])
    ok = math.isfinite(var_v) and math.isfinite(var_w) and var_v >= 0 and var_w >= 0
    if not ok or (var_v == 0.0 and var_w == 0.0):
        return v, w, None
    return v, w, (var_v, var_w)


def fill_odometry(msg, belief: Belief, v: float, w: float, twist_var: tuple[float, float]) -> None:
    """Write the estimate and the last twist into a nav_msgs/Odometry (frames set by the caller)."""
    fill_pose_with_covariance(msg.pose, belief)
    msg.twist.twist.linear.x = float(v)
    msg.twist.twist.angular.z = float(w)
    cov = [0.0] * 36
    cov[0], cov[35] = float(twist_var[0]), float(twist_var[1])
    msg.twist.covariance = cov


# -- measurements --------------------------------------------------------------------
def measurements_from_msg(
    msg, robot_id: int, default_R, use_message_covariance: bool = False
) -> tuple[int, list, dict]:
    """RelativeMeasurementArray -> (stamp ns, [RelativeMeasurement], rejected counts).

    The array's observer must be this robot. An element with a non-finite or
    non-positive range, a non-finite bearing or a different observer is dropped and
    counted. R is ``default_R(target_id)`` unless ``use_message_covariance`` and the
    element carries a covariance (not all zeros), which must then be symmetric
    positive definite or the element is dropped.
    """
    if msg.observer_id != robot_id:
        raise Rejected(
            'wrong_observer',
            f"measurements of observer {msg.observer_id} on robot {robot_id}'s topic",
        )
    t = stamp_ns(msg.header.stamp)
    out = []
    bad: dict[str, int] = {}
    for m in msg.measurements:
        r, b = float(m.range), float(m.bearing)
        if m.observer_id != robot_id:
            bad['wrong_observer'] = bad.get('wrong_observer', 0) + 1
            continue
        if not (math.isfinite(r) and r > 0.0 and math.isfinite(b)):
            bad['bad_measurement'] = bad.get('bad_measurement', 0) + 1
            continue
        R = np.asarray(m.covariance, dtype=float).reshape(2, 2)
        if not use_message_covariance or not np.any(R):
            R = default_R(int(m.target_id))
        elif not _spd(R):
            bad['bad_measurement_covariance'] = bad.get('bad_measurement_covariance', 0) + 1
            continue
        b = math.remainder(b, 2.0 * math.pi)
        out.append(RelativeMeasurement(int(m.target_id), np.array([r, b]), R))
    return t, out, bad


# -- metadata -------------------------------------------------------------------------
def metadata_to_msg(msg, md: Metadata, variant: str, frame_id: str) -> None:
    """Fill a TraceMetadata message from core metadata in ``variant``."""
    set_stamp(msg.header.stamp, md.stamp_ns)
    msg.header.frame_id = frame_id
    msg.agent_id = md.agent_id
    msg.trace = float(md.trace)
    msg.variant = str(variant)
    msg.position_cov = list(md.position_cov) if variant == MetadataVariant.POSITION_COV else []


def metadata_from_msg(msg, team: tuple[int, ...], self_id: int, variant: str) -> Metadata:
    """Validate a teammate's TraceMetadata; Rejected names what is wrong."""
    return _metadata(
        int(msg.agent_id),
        stamp_ns(msg.header.stamp),
        float(msg.trace),
        msg.variant,
        [float(v) for v in msg.position_cov],
        team,
        self_id,
        variant,
    )


def metadata_from_cdr(raw: bytes, team: tuple[int, ...], self_id: int, variant: str) -> Metadata:
    """:func:`metadata_from_msg` of a serialized TraceMetadata (a ``raw=True`` subscription).

    Layout (XCDR1, aligned from the 4-byte encapsulation header): header.stamp (int32,
    uint32), frame_id (uint32 length L with its NUL, L bytes), agent_id uint16 (2-aligned),
    trace float64 (8-aligned), variant string (4-aligned length, bytes), position_cov
    (4-aligned uint32 count, float64s 8-aligned). Bytes that are not that are Rejected
    (``metadata_bad_bytes``).
    """
    try:
        order, t_ns, at = _cdr_header(raw)  # offsets from the payload start (CDR aligns there)
        at += at & 1
        (j,) = struct.unpack_from(order + 'H', raw, 4 + at)
        at = (at + 2 + 7) & ~7
        (tr,) = struct.unpack_from(order + 'd', raw, 4 + at)
        at += 8
        (m,) = struct.unpack_from(order + 'I', raw, 4 + at)
        kind = raw[8 + at : 8 + at + m - 1].decode() if m > 0 else ''
        at = (at + 4 + m + 3) & ~3
        (k,) = struct.unpack_from(order + 'I', raw, 4 + at)
        at += 4
        if k:
            at = (at + 7) & ~7
        cov = list(struct.unpack_from(order + f'{k}d', raw, 4 + at))
    except (IndexError, KeyError, struct.error, UnicodeDecodeError) as err:
        raise Rejected(
            'metadata_bad_bytes', f'metadata of {len(raw)} bytes is not a CDR TraceMetadata ({err})'
        ) from err
    return _metadata(j, t_ns, tr, kind, cov, team, self_id, variant)


def _metadata(
    j: int,
    t_ns: int,
    tr: float,
    kind: str,
    vals: list[float],
    team: tuple[int, ...],
    self_id: int,
    variant: str,
) -> Metadata:
    """Validate a teammate's metadata fields (see :func:`metadata_from_msg`)."""
    if j == self_id:
        raise Rejected('metadata_self', f'metadata with our own id {j}')
    if j not in team:
        raise Rejected('metadata_foreign_id', f'metadata from id {j}, not in team {list(team)}')
    if not math.isfinite(tr) or tr <= 0.0 or tr > 1e6:
        raise Rejected('metadata_bad_trace', f'robot {j}: trace {tr!r} is not in (0, 1e6]')
    if kind != variant:
        raise Rejected(
            'metadata_wrong_variant',
            f'robot {j} sends metadata variant {kind!r}; this team uses {str(variant)!r}',
        )
    pc = None
    if variant == MetadataVariant.POSITION_COV:
        if len(vals) != 3 or not _spd(np.array([[vals[0], vals[1]], [vals[1], vals[2]]])):
            raise Rejected(
                'metadata_bad_position_cov',
                f'robot {j}: position_cov {vals!r} is not an SPD [Pxx, Pxy, Pyy]',
            )
        pc = (vals[0], vals[1], vals[2])
    return Metadata(j, t_ns, tr, pc)


# -- beliefs -------------------------------------------------------------------------------
def belief_to_msg(msg, agent_id: int, belief: Belief, form: str) -> None:
    """Fill a Belief message in ``form`` ('full': 3 + 9 numbers; 'compact': 2 + 3)."""
    msg.agent_id = agent_id
    set_stamp(msg.stamp, belief.stamp_ns)
    msg.form = FORM_CODE[BeliefForm(form)]
    if form == FULL:
        msg.state = [float(v) for v in belief.x]
        msg.covariance = [float(v) for v in belief.P.ravel()]
    else:
        msg.state = [float(belief.x[0]), float(belief.x[1])]
        P = belief.P
        msg.covariance = [float(P[0, 0]), float(P[0, 1]), float(P[1, 1])]


def belief_from_msg(msg, expected_id: int, expected_stamp_ns: int, form: str) -> Belief:
    """Validate a teammate's Belief and rebuild it (compact: placeholder heading).

    The compact form carries only what a range-bearing DMV update reads, so the
    placeholder heading (0 rad, variance 1 rad^2) changes no estimate.
    """
    if int(msg.agent_id) != expected_id:
        raise Rejected('belief_wrong_id', f'belief of id {msg.agent_id}, asked {expected_id}')
    t = stamp_ns(msg.stamp)
    if t != expected_stamp_ns:
        raise Rejected(
            'belief_wrong_stamp',
            f'robot {expected_id}: belief at {t} ns, asked for {expected_stamp_ns} ns',
        )
    state = np.asarray(msg.state, dtype=float)
    cov = np.asarray(msg.covariance, dtype=float)
    if form == FULL:
        if msg.form != FORM_CODE[FULL] or state.shape != (3,) or cov.shape != (9,):
            raise Rejected(
                'belief_bad_shape',
                f'robot {expected_id}: not a full belief '
                f'(form {msg.form}, {state.size} + {cov.size} numbers)',
            )
        P = cov.reshape(3, 3)
        x = state
    else:
        if msg.form != FORM_CODE[COMPACT] or state.shape != (2,) or cov.shape != (3,):
            raise Rejected(
                'belief_bad_shape',
                f'robot {expected_id}: not a compact belief '
                f'(form {msg.form}, {state.size} + {cov.size} numbers)',
            )
        P = np.array([[cov[0], cov[1], 0.0], [cov[1], cov[2], 0.0], [0.0, 0.0, 1.0]])
        x = np.array([state[0], state[1], 0.0])
    if not np.all(np.isfinite(x)):
        raise Rejected('belief_not_finite', f'robot {expected_id}: state {state.tolist()}')
    if not _spd(P):
        raise Rejected(
            'belief_not_pd',
            f'robot {expected_id}: covariance {cov.tolist()} is not symmetric positive definite',
        )
    return Belief(x, P, t)


# -- GetBelief ---------------------------------------------------------------------------
def belief_request(req, requester_id: int, t_ns: int, form: str, allow_prediction: bool):
    """Fill a GetBelief request: ``requester_id`` asks for the ``form`` belief at ``t_ns``."""
    req.requester_id = int(requester_id)
    set_stamp(req.stamp, t_ns)
    req.form = FORM_CODE[BeliefForm(form)]
    req.allow_prediction = bool(allow_prediction)
    return req


def belief_response(response, agent_id: int, answer: Answer, form_code: int):
    """Fill a GetBelief response from a ruling; the belief in the form asked (Belief.FULL/COMPACT).

    ``code`` carries the :class:`~dmv_sched.protocol.answering.ResultCode` (the .srv
    constants); ``message`` is empty on success, else ``"<code>: <detail>"`` for people
    reading logs (no client parses it).
    """
    response.code = int(answer.code)
    if answer.code != ResultCode.OK:
        response.success = False
        response.message = f'{answer.code.key}: {answer.detail}'
        return response
    form = FULL if form_code == FORM_CODE[FULL] else COMPACT
    belief_to_msg(response.belief, agent_id, answer.belief, form)
    response.success = True
    response.message = ''
    return response


def result_code(response) -> ResultCode:
    """The :class:`~dmv_sched.protocol.answering.ResultCode` of a GetBelief response.

    A refusal (``success`` false) without a refusal code reads as UNKNOWN.
    """
    if response.success:
        return ResultCode.OK
    code = ResultCode.of(response.code)
    return ResultCode.UNKNOWN if code == ResultCode.OK else code


# -- schedule decisions --------------------------------------------------------------------
def decision_to_msg(
    msg, rep: StepReport, cost: StepCost, agent_id: int, scheduler: str, frame_id: str
) -> None:
    """Fill a ScheduleDecision from a step's report and what it exchanged."""
    set_stamp(msg.header.stamp, rep.stamp_ns)
    msg.header.frame_id = frame_id
    msg.agent_id = agent_id
    msg.scheduler = scheduler
    msg.candidates = [int(c) for c in rep.candidates]
    msg.candidate_trace = [float(c.trace) for c in rep.candidate_objs]
    msg.merit = [float(v) for v in rep.merits] if rep.merits else []
    msg.requested = [int(j) for j in rep.requested]
    msg.chosen = [int(j) for j in rep.chosen]
    msg.achieved_trace = [float(v) for v in rep.traces[-len(rep.chosen) :]] if rep.chosen else []
    msg.prior_trace = float(rep.pre_update.trace)
    msg.failed = [int(j) for j in rep.failed]
    msg.failed_reasons = [str(v) for v in rep.failed.values()]
    msg.gated = [int(j) for j in rep.gated]
    msg.payload_floats = int(cost.payload_floats)
    msg.payload_bytes = int(cost.payload_bytes)
    msg.overhead_bytes = int(cost.overhead_bytes)
    msg.sched_cpu_us = rep.sched_ns / 1e3
    msg.step_wall_ms = cost.wall_ms


__all__ = ['COMPACT', 'FULL', 'Rejected']
