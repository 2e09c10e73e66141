"""The metadata a robot may use at a measurement step (MetadataBoard, step_metadata)."""

import numpy as np
import pytest

from dmv_sched.core.agent import AgentConfig, AgentCore, Metadata, MetadataBoard
from dmv_sched.core.belief import Belief
from dmv_sched.core.errors import CoreError


def md(j, t, trace=1.0):
    return Metadata(j, t, trace, (0.1, 0.0, 0.1))


def test_view_is_the_latest_strictly_before_the_stamp():
    board = MetadataBoard(depth=8)
    for t, tr in ((100, 1.0), (200, 2.0), (300, 3.0)):
        assert board.add(md(2, t, tr))
    assert board.add(md(3, 250, 7.0))
    v = board.view(300)
    assert v[2].stamp_ns == 200 and v[2].trace == 2.0  # 300 itself is not before 300
    assert v[3].stamp_ns == 250
    assert board.view(301)[2].trace == 3.0
    assert 2 not in board.view(100)  # nothing before 100
    assert set(board.view(301, exclude=2)) == {3}


def test_settled_once_a_sample_at_or_after_the_stamp_arrived():
    board = MetadataBoard()
    board.add(md(2, 100))
    assert not board.settled(2, 150)
    assert not board.settled(4, 150)  # never heard of
    board.add(md(2, 150))
    assert board.settled(2, 150)
    assert board.view(150)[2].stamp_ns == 100


def test_older_samples_are_refused_and_equal_stamps_replace():
    board = MetadataBoard()
    board.add(md(2, 200, 2.0))
    assert not board.add(md(2, 100, 1.0))
    assert board.add(md(2, 200, 5.0))
    assert board.newest(2).trace == 5.0
    assert len(board) == 1


def test_memory_is_bounded_per_teammate():
    board = MetadataBoard(depth=4)
    for t in range(1, 1001):
        board.add(md(2, t))
    assert len(board._md[2]) == 4
    assert board.view(10**6)[2].stamp_ns == 1000
    assert 2 not in board.view(996)  # the older samples are gone
    board.drop(2)
    assert len(board) == 0
    with pytest.raises(CoreError):
        MetadataBoard(depth=1)


def test_step_metadata_describes_the_prior_at_the_step_and_resets_the_period():
    cfg = AgentConfig(robot_id=1, team=(1, 2), q=1, metadata_period_ns=100_000_000)
    core = AgentCore(cfg, Belief(np.zeros(3), np.eye(3) * 0.01, 1_000_000_000))
    core.on_odometry(1_000_000_000, 0.5, 0.1)
    first = core.take_metadata()
    assert first is not None and first.stamp_ns == 1_000_000_000
    s = core.step_metadata(1_050_000_000)
    assert s.stamp_ns == 1_050_000_000
    assert s.trace == pytest.approx(core.predict(1_050_000_000).trace, rel=1e-15)
    assert s.trace > first.trace  # propagated over 50 ms
    core.on_odometry(1_120_000_000, 0.5, 0.1)
    assert core.take_metadata() is None  # within the period of the step's broadcast
    core.on_odometry(1_160_000_000, 0.5, 0.1)
    assert core.take_metadata().stamp_ns == 1_160_000_000


# -- AgentCore and MeasurementStep: the estimator's own rules, by hand ----------------

S = 1_000_000_000  # 1 s in ns


def _agent(**kw):
    from dmv_sched.core.motion import MotionNoise

    kw.setdefault('motion_noise', MotionNoise(alpha_v=0.5, sigma_w=0.1))
    cfg = AgentConfig(robot_id=1, team=(1, 2, 3, 4), **kw)
    return AgentCore(cfg, Belief(np.array([1.0, 2.0, 0.3]), np.diag([0.01, 0.02, 0.003]), S))


def test_odometry_is_a_zero_order_hold_and_belief_at_answers_the_prior():
    from dmv_sched.core.motion import propagate_to

    core = _agent()
    noise = core.config.motion_noise
    b0 = core.belief
    b1 = core.on_odometry(2 * S, 0.5, 0.1)  # [1 s, 2 s] at the held (0, 0)
    assert b1 == propagate_to(b0, 0.0, 0.0, 2 * S, noise)
    b2 = core.on_odometry(3 * S, -0.2, 0.0)  # [2 s, 3 s] at (0.5, 0.1)
    assert b2 == propagate_to(b1, 0.5, 0.1, 3 * S, noise)
    assert core.predict(4 * S) == propagate_to(b2, -0.2, 0.0, 4 * S, noise)
    assert core.counters['propagations'] == 2
    # belief_at(t): the latest belief strictly before t, propagated with the readout then
    assert core.belief_at(3 * S) == propagate_to(b1, 0.5, 0.1, 3 * S, noise)
    assert core.belief_at(2 * S + S // 2) == propagate_to(b1, 0.5, 0.1, 2 * S + S // 2, noise)
    assert core.belief_at(S) == b0  # the first entry itself
    assert core.belief_at(S - 1) is None  # older than the history
    m = core.metadata()
    P = b2.P
    assert (m.agent_id, m.stamp_ns, m.trace) == (1, 3 * S, b2.trace)
    assert m.position_cov == (P[0, 0], P[0, 1], P[1, 1])


def test_history_is_bounded_by_history_ns():
    core = _agent(history_ns=2 * S)
    for k in range(2, 8):
        core.on_odometry(k * S, 0.1, 0.0)
    assert core.belief_at(5 * S) is not None  # 7 s - 2 s: kept
    assert core.belief_at(4 * S) is None  # older than the horizon
    assert core.belief_at(5 * S + 1) is not None


def test_late_odometry_is_held_within_the_tolerance_and_refused_beyond():
    core = _agent(late_tolerance_ns=200_000_000)
    core.on_odometry(2 * S, 0.5, 0.0)
    before = core.belief
    assert core.on_odometry(2 * S - 100_000_000, 0.7, 0.2) is before  # held from now on
    assert core.counters['late_odometry'] == 1
    assert core.predict(3 * S).x[0] > before.x[0] + 0.7 * np.cos(0.3) * 0.99
    with pytest.raises(CoreError, match='earlier than the belief'):
        core.on_odometry(2 * S - 300_000_000, 0.1, 0.0)
    with pytest.raises(CoreError, match='not finite'):
        core.on_odometry(3 * S, float('nan'), 0.0)


def _md(j, t, trace, pc=(0.1, 0.0, 0.1)):
    return Metadata(j, t, trace, pc)


def _measure(truth_i, truth_j, j):
    from dmv_sched.core.agent import RelativeMeasurement
    from dmv_sched.core.measurement import MeasurementNoise, range_bearing

    return RelativeMeasurement(j, range_bearing(truth_i, truth_j), MeasurementNoise().R)


def test_measurement_step_rejects_by_reason_and_counts():
    from dmv_sched.core.agent import MapPoint as Landmark
    from dmv_sched.core.scheduling import make_scheduler

    lm = {9: Landmark(np.array([4.0, 2.0]), np.eye(2) * 1e-4)}
    core = _agent(landmarks=lm, metadata_max_age_ns=S // 2)
    xi = core.belief.x
    meas = [
        _measure(xi, np.array([3.0, 5.0, 0.0]), 2),
        _measure(xi, np.array([3.0, 5.0, 0.0]), 2),  # duplicate target
        _measure(xi, np.array([0.0, 0.0, 0.0]), 1),  # itself
        _measure(xi, np.array([5.0, 5.0, 0.0]), 7),  # not in the team
        _measure(xi, np.array([4.0, 2.0]), 9),  # landmark, not used
        _measure(xi, np.array([-3.0, 1.0, 0.0]), 3),  # no metadata
        _measure(xi, np.array([-3.0, 4.0, 0.0]), 4),  # stale metadata
    ]
    meta = {2: _md(2, S - 1, 0.2), 4: _md(4, S // 2 - 1, 0.2)}
    step = core.begin_step(S, meas, meta, make_scheduler('metadata'))
    assert step.take_requests() == [2] and step.take_requests() == []
    step.provide(2, Belief(np.array([3.0, 5.0, 0.0]), np.eye(3) * 0.01, S))
    rep = step.finish()
    assert rep.candidates == [2] and rep.chosen == [2]
    assert dict(rep.rejected) == {
        'duplicate_target': 1,
        'self_measurement': 1,
        'unknown_target': 1,
        'landmark_unused': 1,
        'no_metadata': 1,
        'stale_metadata': 1,
    }
    assert rep.metadata_floats == 1 and rep.landmarks_applied == []
    c = core.counters
    assert c['measurement_steps'] == 1 and c['updates'] == 1
    assert c['rejected_stale_metadata'] == 1 and c['rejected_duplicate_target'] == 1
    assert core.belief.trace == rep.traces[-1] < rep.prior_trace


def test_landmarks_are_fused_first_and_late_steps_are_refused():
    from dmv_sched.core.agent import MapPoint as Landmark
    from dmv_sched.core.dmv import dmv_update
    from dmv_sched.core.scheduling import make_scheduler

    lm = {9: Landmark(np.array([4.0, 2.0]), np.eye(2) * 1e-4)}
    core = _agent(landmarks=lm, use_landmarks=True, late_tolerance_ns=100_000_000)
    b0 = core.belief
    m9 = _measure(b0.x + [0.05, -0.02, 0.01], np.array([4.0, 2.0]), 9)
    rep = core.begin_step(S, [m9], {}, make_scheduler('sg')).finish()
    want = dmv_update(b0.x, b0.P, lm[9].position, lm[9].P, m9.z, m9.R, gate=core.config.gate)
    assert rep.landmarks_applied == [9] and rep.candidates == []
    np.testing.assert_array_equal(core.belief.x, want.x)
    np.testing.assert_array_equal(core.belief.P, want.P)
    assert rep.traces == [want.trace] and core.counters['landmark_updates'] == 1
    core.on_odometry(2 * S, 0.0, 0.0)
    late = core.begin_step(2 * S - 50_000_000, [m9], {}, make_scheduler('sg')).finish()
    assert late.landmarks_applied == [9] and core.counters['late_measurement_steps'] == 1
    refused = core.begin_step(2 * S - 150_000_000, [m9], {}, make_scheduler('sg')).finish()
    assert refused.rejected['too_late'] == 1 and refused.landmarks_applied == []


def test_a_failed_belief_request_drops_the_candidate_and_the_step_goes_on():
    from dmv_sched.core.scheduling import make_scheduler

    core = _agent(q=1)
    xi = core.belief.x
    meas = [_measure(xi, np.array([3.0, 5.0, 0.0]), 2), _measure(xi, np.array([-2, 4, 0.0]), 3)]
    meta = {2: _md(2, S - 1, 0.1), 3: _md(3, S - 1, 0.5)}
    step = core.begin_step(S, meas, meta, make_scheduler('metadata'))
    assert step.take_requests() == [2]  # the smaller teammate trace first
    step.provide(2, None, reason='timeout')
    assert not step.done and step.take_requests() == [3]
    step.provide(4, Belief(np.zeros(3), np.eye(3), S))  # nobody asked: counted, ignored
    step.provide(3, Belief(np.array([-2.0, 4.0, 0.0]), np.eye(3) * 0.02, S))
    rep = step.finish()
    assert rep.failed == {2: 'timeout'} and rep.chosen == [3] and rep.requested == [2, 3]
    assert core.counters['belief_timeout'] == 1 and core.counters['unexpected_belief'] == 1
    pending = core.begin_step(2 * S, meas, {2: _md(2, 2 * S - 1, 0.1)}, make_scheduler('sg'))
    with pytest.raises(CoreError, match='still waits for'):
        pending.finish()


def test_awaited_is_the_start_up_rule():
    """Wait for a live teammate or a running one never heard from; not for a stopped one."""
    s = 1_000_000_000
    board = MetadataBoard()
    t, age = 10 * s, 2 * s
    assert board.awaited(2, t, age)  # never heard from, running: its first one may come
    assert not board.awaited(2, t, age, running=False)  # not running: nothing will come
    board.add(Metadata(2, 9 * s, 0.1))
    assert board.awaited(2, t, age, running=False)  # live: a later one may precede t
    board.add(Metadata(2, t, 0.1))
    assert not board.awaited(2, t, age)  # settled: view(t) is final
    board.add(Metadata(3, 7 * s, 0.1))
    assert not board.awaited(3, t, age)  # heard from, silent for 3 s > 2 s: stopped
    board.clear()
    assert board.awaited(3, t, age) and not board.awaited(3, t, age, running=False)


def test_reset_forgets_history_and_restarts_from_the_prior():
    core = AgentCore(AgentConfig(1, (1, 2, 3)), Belief(np.zeros(3), np.eye(3) * 0.01, 10**9))
    core.on_odometry(2 * 10**9, 1.0, 0.0)
    core.on_odometry(3 * 10**9, 1.0, 0.0)  # 1 m along x from 2 s to 3 s
    assert core.belief.x[0] == pytest.approx(1.0)
    prior = Belief(np.array([5.0, 6.0, 0.5]), np.eye(3) * 0.2, 1 * 10**9)
    core.reset(prior, 'time_jump')
    assert core.counters['reset_time_jump'] == 1
    assert core.belief is prior and core.stamp_ns == 10**9
    assert core.belief_at(3 * 10**9).x[0] == pytest.approx(5.0)  # no readout held any more
    core.reset(prior, 'time_jump')
    assert core.counters['reset_time_jump'] == 2


def test_a_prior_without_a_stamp_starts_at_the_first_event_and_holds_from_there():
    core = AgentCore(AgentConfig(1, (1, 2, 3)), Belief(np.zeros(3), np.eye(3) * 0.01, 0))
    core.on_odometry(4 * 10**9, 1.0, 0.0)  # the start: stamped here, readout held from here
    assert core.stamp_ns == 4 * 10**9 and core.belief.x[0] == 0.0
    core.on_odometry(6 * 10**9, 0.0, 0.0)  # 2 s at 1 m/s
    assert core.belief.x[0] == pytest.approx(2.0)


def test_metadata_board_clear_forgets_every_teammate():
    board = MetadataBoard()
    board.add(md(2, 100))
    board.add(md(3, 100))
    board.clear()
    assert len(board) == 0 and board.view(200) == {}
    assert board.add(md(2, 50))  # an older stamp than before is new again


def test_final_trace_is_the_last_update_or_the_prior():
    from dmv_sched.core.agent import StepReport

    rep = StepReport(10, 3.0)
    assert rep.final_trace == 3.0
    rep.traces += [2.5, 2.0]
    assert rep.final_trace == 2.0
