"""Message conversion (dmv_sched.ros.convert) on the real message classes, in process (no DDS).

Write-then-read roundtrips, the validation verdicts (reason and message), and the
numbers shared between the .msg/.srv constants and the protocol's enums.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import Pose, PoseWithCovariance
from rclpy.serialization import serialize_message

from dmv_sched.core.agent import COMPACT, FULL, Metadata, MetadataVariant, StepReport
from dmv_sched.core.belief import Belief
from dmv_sched.core.scheduling import Candidate
from dmv_sched.protocol.answering import Answer, ResultCode
from dmv_sched.protocol.runtime import StepCost
from dmv_sched.ros import convert
from dmv_sched_interfaces.msg import (
    Belief as BeliefMsg,
)
from dmv_sched_interfaces.msg import (
    RelativeMeasurement as MeasMsg,
)
from dmv_sched_interfaces.msg import (
    RelativeMeasurementArray,
    ScheduleDecision,
    TraceMetadata,
)
from dmv_sched_interfaces.srv import GetBelief

T = 1_248_444_175_103_000_000  # a UTIAS stamp [ns]
P3 = np.array([[0.04, 0.001, 0.002], [0.001, 0.05, 0.003], [0.002, 0.003, 0.01]])


def test_stamps_roundtrip_to_the_nanosecond():
    stamp = BeliefMsg().stamp  # a builtin_interfaces/Time
    convert.set_stamp(stamp, T + 7)
    assert (stamp.sec, stamp.nanosec) == (1_248_444_175, 103_000_007)
    assert convert.stamp_ns(stamp) == T + 7


@pytest.mark.parametrize('yaw', [0.0, 0.5, -2.0, math.pi - 1e-9, -math.pi + 1e-9])
def test_yaw_roundtrips_through_a_quaternion(yaw):
    assert convert.quaternion_to_yaw(*convert.yaw_to_quaternion(yaw)) == pytest.approx(
        yaw, abs=1e-12
    )


def test_a_pose_with_covariance_places_x_y_yaw_at_0_1_5_and_reads_back():
    b = Belief(np.array([1.5, -2.25, 0.75]), P3, T)
    msg = PoseWithCovariance()
    convert.fill_pose_with_covariance(msg, b)
    cov = np.array(msg.covariance).reshape(6, 6)
    assert cov[5, 5] == 0.01 and cov[0, 5] == 0.002 and cov[1, 0] == 0.001
    # z, roll, pitch as AMCL writes them: 0, so rviz2 draws the 2D ellipse and the yaw cone
    assert np.all(cov[2:5, :] == 0.0) and np.all(cov[:, 2:5] == 0.0)
    back = convert.belief_from_pose_with_covariance(msg, T)
    np.testing.assert_allclose(back.x, b.x, atol=1e-15)
    np.testing.assert_array_equal(back.P, P3)
    np.testing.assert_allclose(convert.pose_to_array(msg.pose), b.x, atol=1e-15)
    msg.covariance[0] = -1.0
    with pytest.raises(convert.Rejected, match='is not valid') as err:
        convert.belief_from_pose_with_covariance(msg, T)
    assert err.value.reason == 'bad_pose'


def test_pose_to_array_keeps_nan_for_the_caller_to_reject():
    pose = Pose()
    pose.position.x = float('nan')
    assert np.isnan(convert.pose_to_array(pose)[0])


def _meas_array(observer, items):
    msg = RelativeMeasurementArray(observer_id=observer)
    convert.set_stamp(msg.header.stamp, T)
    for target, r, b, cov in items:
        msg.measurements.append(
            MeasMsg(observer_id=observer, target_id=target, range=r, bearing=b, covariance=cov)
        )
    return msg


def test_measurements_keep_the_good_ones_and_count_the_bad():
    R_default = np.diag([0.147**2, 0.1**2])
    own = [0.04, 0.0, 0.0, 0.02]
    msg = _meas_array(
        1,
        [
            (2, 3.0, 4.0, [0.0] * 4),  # bearing wrapped into [-pi, pi)
            (3, -1.0, 0.0, [0.0] * 4),  # negative range
            (4, 2.0, float('nan'), [0.0] * 4),
            (5, 2.0, 0.1, [1.0, 2.0, 2.0, 1.0]),  # covariance not PD
            (6, 2.0, 0.1, own),
        ],
    )
    msg.measurements[2].observer_id = 9
    t, meas, bad = convert.measurements_from_msg(msg, 1, lambda j: R_default, True)
    assert t == T
    assert [m.target_id for m in meas] == [2, 6]
    assert meas[0].z[1] == pytest.approx(4.0 - 2 * math.pi)
    np.testing.assert_array_equal(meas[0].R, R_default)  # all zeros: the default R
    np.testing.assert_array_equal(meas[1].R, np.array(own).reshape(2, 2))
    assert bad == {'bad_measurement': 1, 'wrong_observer': 1, 'bad_measurement_covariance': 1}
    # without use_message_covariance the message's covariance is ignored
    _, meas, bad = convert.measurements_from_msg(msg, 1, lambda j: R_default, False)
    assert [m.target_id for m in meas] == [2, 5, 6] and 'bad_measurement_covariance' not in bad
    with pytest.raises(convert.Rejected, match="observer 1 on robot 2's topic") as err:
        convert.measurements_from_msg(msg, 2, lambda j: R_default)
    assert err.value.reason == 'wrong_observer'


@pytest.mark.parametrize('variant', list(MetadataVariant))
def test_metadata_roundtrips_in_both_variants(variant):
    md = Metadata(3, T, 0.0625, (0.02, -0.001, 0.03))
    msg = TraceMetadata()
    convert.metadata_to_msg(msg, md, variant, 'map')
    assert msg.variant == str(variant) and msg.header.frame_id == 'map'
    assert len(msg.position_cov) == (3 if variant == MetadataVariant.POSITION_COV else 0)
    back = convert.metadata_from_msg(msg, (1, 2, 3), 1, variant)
    pc = md.position_cov if variant == MetadataVariant.POSITION_COV else None
    assert back == Metadata(3, T, 0.0625, pc)


@pytest.mark.parametrize(
    ('change', 'reason'),
    [
        ({'agent_id': 1}, 'metadata_self'),
        ({'agent_id': 7}, 'metadata_foreign_id'),
        ({'trace': 0.0}, 'metadata_bad_trace'),
        ({'trace': float('inf')}, 'metadata_bad_trace'),
        ({'variant': 'trace'}, 'metadata_wrong_variant'),
        ({'position_cov': [0.02, 0.5, 0.03]}, 'metadata_bad_position_cov'),
    ],
)
def test_bad_metadata_is_rejected_with_its_reason(change, reason):
    msg = TraceMetadata()
    convert.metadata_to_msg(
        msg, Metadata(3, T, 0.0625, (0.02, -0.001, 0.03)), 'position_cov', 'map'
    )
    for k, v in change.items():
        setattr(msg, k, v)
    with pytest.raises(convert.Rejected) as err:
        convert.metadata_from_msg(msg, (1, 2, 3), 1, MetadataVariant.POSITION_COV)
    assert err.value.reason == reason


def test_beliefs_roundtrip_full_and_compact():
    b = Belief(np.array([1.5, -2.25, 0.75]), P3, T)
    full = BeliefMsg()
    convert.belief_to_msg(full, 3, b, FULL)
    assert full.form == BeliefMsg.FULL and len(full.state) == 3 and len(full.covariance) == 9
    back = convert.belief_from_msg(full, 3, T, FULL)
    np.testing.assert_array_equal(back.x, b.x)
    np.testing.assert_array_equal(back.P, P3)
    compact = BeliefMsg()
    convert.belief_to_msg(compact, 3, b, COMPACT)
    assert compact.form == BeliefMsg.COMPACT and list(compact.covariance) == [0.04, 0.001, 0.05]
    back = convert.belief_from_msg(compact, 3, T, COMPACT)
    np.testing.assert_array_equal(back.x, [1.5, -2.25, 0.0])  # placeholder heading
    np.testing.assert_array_equal(back.P[:2, :2], P3[:2, :2])
    assert back.P[2, 2] == 1.0 and back.P[0, 2] == 0.0


@pytest.mark.parametrize(
    ('expect', 'reason'),
    [
        ({'id': 2}, 'belief_wrong_id'),
        ({'stamp': T + 1}, 'belief_wrong_stamp'),
        ({'form': COMPACT}, 'belief_bad_shape'),
        ({'nan': True}, 'belief_not_finite'),
        ({'not_pd': True}, 'belief_not_pd'),
    ],
)
def test_bad_beliefs_are_rejected_with_their_reason(expect, reason):
    msg = BeliefMsg()
    convert.belief_to_msg(msg, 3, Belief(np.array([1.5, -2.25, 0.75]), P3, T), FULL)
    if expect.get('nan'):
        msg.state[0] = float('nan')
    if expect.get('not_pd'):
        msg.covariance[0] = -0.04
    with pytest.raises(convert.Rejected) as err:
        convert.belief_from_msg(
            msg, expect.get('id', 3), expect.get('stamp', T), expect.get('form', FULL)
        )
    assert err.value.reason == reason


def test_the_enums_have_the_numbers_of_the_interface_constants():
    assert convert.FORM_CODE == {FULL: BeliefMsg.FULL, COMPACT: BeliefMsg.COMPACT}
    srv = GetBelief.Response
    sent = [c for c in ResultCode if c is not ResultCode.UNKNOWN]
    assert [getattr(srv, c.name) for c in sent] == [int(c) for c in sent] == [0, 1, 2, 3, 4, 5]
    assert not hasattr(srv, 'UNKNOWN')  # numbers no server sends read as UNKNOWN


@pytest.mark.parametrize(
    ('success', 'code', 'expected'),
    [
        (True, 0, ResultCode.OK),
        (False, 3, ResultCode.NOT_READY),
        (False, 5, ResultCode.OLD_STAMP),
        (False, 0, ResultCode.UNKNOWN),  # a refusal without its code
        (False, 200, ResultCode.UNKNOWN),
    ],
)
def test_the_result_code_is_read_from_the_code_field(success, code, expected):
    res = GetBelief.Response(success=success, code=code, message='old_stamp: ignored text')
    assert convert.result_code(res) is expected


def test_a_belief_request_and_its_answers():
    req = convert.belief_request(GetBelief.Request(), 2, T, COMPACT, True)
    assert (req.requester_id, convert.stamp_ns(req.stamp), req.form) == (2, T, BeliefMsg.COMPACT)
    assert req.allow_prediction is True
    b = Belief(np.array([1.5, -2.25, 0.75]), P3, T)
    ok = convert.belief_response(GetBelief.Response(), 3, Answer(ResultCode.OK, belief=b), 0)
    assert (ok.success, ok.code, ok.message) == (True, GetBelief.Response.OK, '')
    assert convert.result_code(ok) is ResultCode.OK
    assert convert.belief_from_msg(ok.belief, 3, T, FULL).P[2, 2] == 0.01
    no = convert.belief_response(
        GetBelief.Response(), 3, Answer(ResultCode.NOT_READY, 'robot 3 has processed up to 5 ns'), 0
    )
    assert (no.success, no.code) == (False, GetBelief.Response.NOT_READY)
    assert convert.result_code(no) is ResultCode.NOT_READY
    assert no.message == 'not_ready: robot 3 has processed up to 5 ns'


def test_a_decision_message_carries_the_report_and_the_cost():
    own = Belief(np.zeros(3), np.eye(3) * 0.5, T)
    rep = StepReport(T, own.trace, pre_update=own)
    R = np.eye(2)
    rep.candidates = [2, 3]
    rep.candidate_objs = [Candidate(2, np.ones(2), R, 0.2), Candidate(3, np.ones(2), R, 0.4)]
    rep.merits = [1.1, 1.3]
    rep.requested, rep.chosen, rep.traces = [2, 3], [2], [1.4, 1.2]
    rep.failed = {3: 'timeout'}
    rep.sched_ns = 2500
    msg = ScheduleDecision()
    convert.decision_to_msg(msg, rep, StepCost(14, 330, 60, 3.5), 1, 'sg', 'map')
    assert convert.stamp_ns(msg.header.stamp) == T and msg.scheduler == 'sg'
    assert list(msg.candidates) == [2, 3] and list(msg.candidate_trace) == [0.2, 0.4]
    assert list(msg.chosen) == [2] and list(msg.achieved_trace) == [1.2]
    assert list(msg.failed) == [3] and list(msg.failed_reasons) == ['timeout']
    assert msg.prior_trace == 1.5
    assert (msg.payload_floats, msg.payload_bytes, msg.overhead_bytes) == (14, 330, 60)
    assert (msg.sched_cpu_us, msg.step_wall_ms) == (2.5, 3.5)


def _initial_pose(frame='map', x=(1.0, 2.0, 0.5), cov_xyyaw=(0.25, 0.25, 0.07), pxy=0.0):
    from geometry_msgs.msg import PoseWithCovarianceStamped

    m = PoseWithCovarianceStamped()
    m.header.frame_id = frame
    convert.set_stamp(m.header.stamp, T)
    m.pose.pose.position.x, m.pose.pose.position.y = x[0], x[1]
    o = m.pose.pose.orientation
    o.x, o.y, o.z, o.w = convert.yaw_to_quaternion(x[2])
    cov = [0.0] * 36
    cov[0], cov[7], cov[35] = cov_xyyaw
    cov[1] = cov[6] = pxy
    m.pose.covariance = cov
    return m


def test_an_initial_pose_is_read_with_its_xy_yaw_covariance():
    x, P, t = convert.initial_pose_from_msg(_initial_pose(), 'map', (0.1, 0.1, 0.1))
    np.testing.assert_allclose(x, [1.0, 2.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(P, np.diag([0.25, 0.25, 0.07]))
    assert t == T
    # all zeros (a hand-made message): initial_covariance
    _, P0, _ = convert.initial_pose_from_msg(_initial_pose(cov_xyyaw=(0, 0, 0)), 'map', (1, 2, 3))
    np.testing.assert_array_equal(P0, np.diag([1.0, 2.0, 3.0]))


@pytest.mark.parametrize(
    ('msg', 'reason', 'match'),
    [
        (
            _initial_pose(frame='odom'),
            'initial_pose_wrong_frame',
            "initial pose in frame 'odom', expected 'map' \\(map_frame\\)",
        ),
        (_initial_pose(frame=''), 'initial_pose_wrong_frame', "frame '', expected 'map'"),
        (
            _initial_pose(x=(math.nan, 0.0, 0.0)),
            'initial_pose_not_finite',
            'is not a finite pose',
        ),
        (
            _initial_pose(pxy=1.0),
            'initial_pose_not_pd',
            'is not symmetric positive definite; give variances > 0 at indices 0, 7, 35',
        ),
        (
            _initial_pose(cov_xyyaw=(0.25, -0.25, 0.07)),
            'initial_pose_not_pd',
            'not symmetric positive definite',
        ),
    ],
)
def test_a_malformed_initial_pose_is_rejected_with_its_reason(msg, reason, match):
    with pytest.raises(convert.Rejected, match=match) as err:
        convert.initial_pose_from_msg(msg, 'map', (0.1, 0.1, 0.1))
    assert err.value.reason == reason


def test_odometry_twist_and_its_covariance():
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.twist.twist.linear.x, m.twist.twist.angular.z = 0.2, -0.1
    cov = [0.0] * 36
    cov[0], cov[35] = 0.0004, 0.0025
    m.twist.covariance = cov
    assert convert.odometry_twist(m, True) == (0.2, -0.1, (0.0004, 0.0025))
    assert convert.odometry_twist(m, False) == (0.2, -0.1, None)
    m.twist.covariance = [0.0] * 36  # no covariance: the motion model
    assert convert.odometry_twist(m, True) == (0.2, -0.1, None)
    cov[0] = -1.0
    m.twist.covariance = cov
    assert convert.odometry_twist(m, True)[2] is None
    m.twist.twist.linear.x = math.inf
    with pytest.raises(convert.Rejected, match='is not finite') as err:
        convert.odometry_twist(m, True)
    assert err.value.reason == 'bad_odometry'


def test_the_odometry_output_carries_the_estimate_and_the_last_twist():
    from nav_msgs.msg import Odometry

    m = Odometry()
    convert.fill_odometry(m, Belief(np.array([1.5, -2.25, 0.75]), P3, T), 0.3, 0.1, (0.01, 0.02))
    cov = np.array(m.pose.covariance).reshape(6, 6)
    np.testing.assert_array_equal(cov[np.ix_((0, 1, 5), (0, 1, 5))], P3)
    assert np.all(cov[2:5] == 0.0)
    tc = np.array(m.twist.covariance).reshape(6, 6)
    assert (tc[0, 0], tc[5, 5], np.count_nonzero(tc)) == (0.01, 0.02, 2)
    assert (m.twist.twist.linear.x, m.twist.twist.angular.z) == (0.3, 0.1)


@pytest.mark.parametrize('frame_id', ['', 'a', 'abc', 'odom', 'base_link', 'x' * 13])
def test_twist_stamped_fields_read_from_cdr_match_the_deserialized_message(frame_id):
    from geometry_msgs.msg import TwistStamped
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(len(frame_id))
    m = TwistStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = 1248444825, 99_000_001
    m.twist.linear.x, m.twist.linear.y, m.twist.linear.z = rng.normal(size=3).tolist()
    m.twist.angular.x, m.twist.angular.y, m.twist.angular.z = rng.normal(size=3).tolist()
    t_ns, v, w = convert.twist_stamped_from_cdr(serialize_message(m))
    assert t_ns == convert.stamp_ns(m.header.stamp)
    assert (v, w) == (m.twist.linear.x, m.twist.angular.z)


@pytest.mark.parametrize('raw', [b'', b'\x00\x01\x00\x00\x01', b'\x00\x07\x00\x00' + bytes(60)])
def test_bytes_that_are_not_a_twist_stamped_are_rejected_as_bad_odometry(raw):
    with pytest.raises(convert.Rejected, match='not a CDR TwistStamped') as err:
        convert.twist_stamped_from_cdr(raw)
    assert err.value.reason == 'bad_odometry'


@pytest.mark.parametrize('frame_id', ['', 'a', 'map', 'world', 'x' * 13])
def test_pose_stamped_fields_read_from_cdr_match_the_deserialized_message(frame_id):
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message

    rng = np.random.default_rng(len(frame_id))
    m = PoseStamped()
    m.header.frame_id = frame_id
    m.header.stamp.sec, m.header.stamp.nanosec = 1248444825, 99_000_001
    m.pose.position.x, m.pose.position.y, m.pose.position.z = rng.normal(size=3).tolist()
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    o = m.pose.orientation
    o.x, o.y, o.z, o.w = q.tolist()
    t_ns, frame, x, y, yaw = convert.pose_stamped_from_cdr(serialize_message(m))
    assert (t_ns, frame) == (convert.stamp_ns(m.header.stamp), frame_id)
    assert (x, y) == (m.pose.position.x, m.pose.position.y)
    assert yaw == convert.quaternion_to_yaw(o.x, o.y, o.z, o.w)


@pytest.mark.parametrize('raw', [b'', b'\x00\x01\x00\x00\x01', b'\x00\x07\x00\x00' + bytes(80)])
def test_bytes_that_are_not_a_pose_stamped_are_rejected_as_bad_ground_truth(raw):
    with pytest.raises(convert.Rejected, match='not a CDR PoseStamped') as err:
        convert.pose_stamped_from_cdr(raw)
    assert err.value.reason == 'bad_ground_truth'


def test_clock_cdr_is_what_rclpy_serializes():
    from rosgraph_msgs.msg import Clock

    m = Clock()
    m.clock.sec, m.clock.nanosec = 1248444825, 99_000_001
    assert convert.clock_cdr(convert.stamp_ns(m.clock)) == serialize_message(m)


@pytest.mark.parametrize('frame', ['', 'map', 'map_abcd'])
@pytest.mark.parametrize('variant', list(MetadataVariant))
@pytest.mark.parametrize(
    'change',
    [
        {},
        {'agent_id': 1},
        {'agent_id': 7},
        {'trace': 0.0},
        {'variant': 'trace'},
        {'position_cov': []},
    ],
)
def test_metadata_from_cdr_gives_the_verdict_of_metadata_from_msg(frame, variant, change):
    """The agent's raw metadata path: the same Metadata, or the same rejection, as the message."""
    msg = TraceMetadata()
    convert.metadata_to_msg(msg, Metadata(3, T, 0.0625, (0.02, -0.001, 0.03)), variant, frame)
    for k, v in change.items():
        setattr(msg, k, v)
    raw = serialize_message(msg)

    def verdict(read, data):
        try:
            return read(data, (1, 2, 3), 1, variant)
        except convert.Rejected as err:
            return err.reason, str(err)

    assert verdict(convert.metadata_from_cdr, raw) == verdict(convert.metadata_from_msg, msg)


@pytest.mark.parametrize(
    'raw', [b'', b'\x00\x01\x00\x00' + bytes(9), b'\x00\x09\x00\x00' + bytes(60)]
)
def test_bytes_that_are_not_trace_metadata_are_rejected(raw):
    with pytest.raises(convert.Rejected, match='not a CDR TraceMetadata') as err:
        convert.metadata_from_cdr(raw, (1, 2, 3), 1, MetadataVariant.TRACE)
    assert err.value.reason == 'metadata_bad_bytes'
