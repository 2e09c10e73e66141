"""The agent runtime in process: steps over the request machine, next best, time jumps, answers."""

from __future__ import annotations

import numpy as np
import pytest

from dmv_sched.core.agent import (
    AgentConfig,
    BeliefForm,
    MapPoint,
    Metadata,
    MetadataVariant,
    RelativeMeasurement,
)
from dmv_sched.core.belief import Belief
from dmv_sched.core.scheduling import MetadataHeuristic
from dmv_sched.protocol.answering import ResultCode
from dmv_sched.protocol.health import Level
from dmv_sched.protocol.reorder import InputKind
from dmv_sched.protocol.runtime import AgentRuntime, RuntimeSettings

S = 1_000_000_000
MS = 1_000_000
T0 = 100 * S


class Ports:
    """Outputs and transport recording what the runtime sends."""

    def __init__(self) -> None:
        self.sent: list[tuple[int, int, bool]] = []
        self.cancelled: list[int] = []
        self.decisions: list = []
        self.metadata: list[Metadata] = []
        self.poses: list[Belief] = []
        self.logs: list[str] = []
        self.gt_wanted: list[bool] = []
        self.down: set[int] = set()  # teammates whose agent is not running

    def running(self, j):
        return j not in self.down

    def send(self, j, stamp_ns, allow_prediction):
        self.sent.append((j, stamp_ns, allow_prediction))
        return len(self.sent), 20

    def cancel(self, j, handle):
        self.cancelled.append(handle)

    def publish_metadata(self, md):
        self.metadata.append(md)

    def publish_pose(self, belief):
        self.poses.append(belief)

    def publish_decision(self, report, cost):
        self.decisions.append((report, cost))

    def log(self, warning, text):
        self.logs.append(text)

    def ground_truth_wanted(self, wanted):
        self.gt_wanted.append(wanted)


def runtime(clock, q=1, **config_kw):
    settings = RuntimeSettings(
        robot_id=1,
        team=(1, 2, 3),
        form=BeliefForm.FULL,
        variant=MetadataVariant.TRACE,
        reorder_ns=100 * MS,
        jump_ns=2 * S,
        idle_flush_s=1.0,
        max_future_ns=10 * S,
        metadata_wait_s=0.5,
        belief_wait_s=0.3,
        belief_resend_s=0.4,
        belief_timeout_s=1.0,
        start_time_ns=0,
        pose_period_ns=0,
        init_from_ground_truth=True,
        initial_pose=(0.0, 0.0, 0.0),
        initial_covariance=(0.01, 0.01, 0.01),
    )
    ports = Ports()
    config = AgentConfig(robot_id=1, team=(1, 2, 3), q=q, **config_kw)
    rt = AgentRuntime(settings, config, MetadataHeuristic(), ports, ports, clock=clock)
    return rt, ports


def start(rt, clock):
    """Initialized at T0 from ground truth, odometry to T0 + 0.5 s, teammates' metadata."""
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(6):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    # teammate 2 is the more certain one (smaller trace): the metadata heuristic's first
    # choice; metadata after the step's stamp settles the choice
    for stamp in (T0 + 400 * MS, T0 + 600 * MS):
        rt.on_metadata(Metadata(2, stamp, 0.05), 80)
        rt.on_metadata(Metadata(3, stamp, 0.20), 80)


def step_at(rt, t):
    """A measurement at t, released by odometry 100 ms past it."""
    rt.push(t, InputKind.MEASUREMENTS, sightings(t))
    assert rt.step is None  # waits for odometry
    rt.push(t + 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))


def sightings(t):
    R = np.diag([0.147**2, 0.1**2])
    return [
        RelativeMeasurement(2, np.array([2.0, 0.1]), R),
        RelativeMeasurement(3, np.array([3.0, -0.2]), R),
    ]


def teammate_belief(x, t):
    return Belief(np.array(x), np.diag([0.02, 0.02, 0.01]), t)


def test_a_timed_out_teammate_is_replaced_by_the_next_best(clock):
    rt, ports = runtime(clock)
    start(rt, clock)
    t = T0 + 500 * MS
    step_at(rt, t)
    assert rt.step is not None and ports.sent == [(2, t, False)]
    for dt in (0.401, 0.401, 0.2):  # two resends, then the timeout at 1.002 s
        clock.advance(dt)
        rt.tick()
    assert [s[0] for s in ports.sent] == [2, 2, 2, 3]  # then the next best, teammate 3
    rt.requests.answered(3, 4, ResultCode.OK, 150, teammate_belief([3.19, -0.6, 0.0], t))
    rep, cost = ports.decisions[-1]
    assert rep.candidates == [2, 3] and rep.chosen == [3]
    assert rep.failed == {2: 'timeout'}
    assert rt.counters['belief_timeouts'] == 1 and rt.counters['belief_resends'] == 2
    # metadata of 2 candidates (80 B each) and the one exchange that delivered (20 + 150 B)
    assert (cost.payload_floats, cost.payload_bytes, cost.overhead_bytes) == (2 + 12, 330, 60)
    assert rt.step is None


def test_answers_are_not_ready_while_a_step_before_the_stamp_is_open(clock):
    rt, ports = runtime(clock)
    start(rt, clock)
    t = T0 + 500 * MS
    step_at(rt, t)
    assert rt.answer(2, t, False).code == ResultCode.OK  # bel^-(t): the step is at t
    assert rt.answer(2, t + 1, False).code == ResultCode.NOT_READY
    assert rt.answer(2, t + 1, True).predicted
    assert rt.answer(4, t, False).code == ResultCode.FOREIGN_REQUESTER
    assert rt.counters['refused_not_ready'] == 1
    assert rt.counters['belief_requests_served'] == 4


def test_a_time_jump_back_resets_the_runtime(clock):
    rt, ports = runtime(clock)
    start(rt, clock)
    t = T0 + 500 * MS
    step_at(rt, t)
    assert rt.initialized and rt.requests.pending
    rt.push(10 * S, InputKind.ODOMETRY, (0.1, 0.0))  # 91 s back: the bag restarted
    assert not rt.initialized and rt.step is None and not rt.requests.pending
    assert ports.cancelled == [1] and len(rt.board) == 0
    assert ports.gt_wanted == [False, True]  # wanted again to re-initialize
    assert rt.counters['time_jump_resets'] == 1
    rt.push(10 * S, InputKind.GROUND_TRUTH, np.array([1.0, 2.0, 0.0]))
    rt.push(10 * S + 200 * MS, InputKind.ODOMETRY, (0.1, 0.0))
    assert rt.initialized and rt.counters['initializations'] == 2
    assert ports.gt_wanted == [False, True, False]
    # ground truth, then the odometry at the same stamp; the one at 10.2 s waits (window)
    assert rt.core.belief.stamp_ns == 10 * S and len(rt.buffer) == 1


def test_a_loop_seen_first_on_measurements_resets_once_after_the_old_epoch(clock):
    # the two-loop replay on a loaded machine (the ROS team test's double reset): the first
    # measurement of loop 2 arrives while odometry still delivers the end of loop 1. That
    # end is processed first, then one reset when odometry loops too; the odometry backlog
    # must neither be dropped (loop 1 would end unestimated) nor leak into loop 2
    rt, ports = runtime(clock)
    odom = InputKind.ODOMETRY
    landmark = [RelativeMeasurement(99, np.array([2.0, 0.1]), np.diag([0.02, 0.01]))]
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(11):  # loop 1's odometry up to T0 + 1 s ...
        rt.push(T0 + k * 100 * MS, odom, (0.5, 0.0))
    rt.push(T0 + 3 * S, InputKind.MEASUREMENTS, landmark)  # ... its measurements to 3 s
    rt.push(T0 + 500 * MS, InputKind.MEASUREMENTS, landmark)  # loop 2's first one
    assert rt.counters['time_jump_resets'] == 0 and rt.initialized
    assert 'time jumped back on measurements' in ports.logs[-1]
    assert ports.gt_wanted == [False, True]  # asked for again at once, for loop 2's start
    rt.push(T0 + 200 * MS, InputKind.GROUND_TRUTH, np.array([0.1, 0.0, 0.0]))  # loop 2's
    assert ports.gt_wanted == [False, True, False]  # one sample initializes: enough
    for k in range(11, 32):  # the rest of loop 1's odometry: still loop 1
        rt.push(T0 + k * 100 * MS, odom, (0.5, 0.0))
    assert rt.core.stamp_ns == T0 + 3 * S and rt.counters['time_jump_resets'] == 0
    assert rt.counters['dropped_after_time_jump'] == 0
    assert rt.counters['parked_after_time_jump'] == 2
    rt.push(T0, odom, (0.5, 0.0))  # odometry loops too: the reset
    assert rt.counters['time_jump_resets'] == 1 and not rt.initialized
    assert ports.gt_wanted == [False, True, False]  # the parked sample initializes
    for k in range(1, 32):  # loop 2's odometry
        rt.push(T0 + k * 100 * MS, odom, (0.5, 0.0))
    assert rt.counters['time_jump_resets'] == 1
    assert rt.counters['initializations'] == 2
    # loop 2 from its ground truth on, the parked measurement (0.5 s) in it
    assert rt.core.stamp_ns == T0 + 3 * S
    assert rt.counters['measurement_steps'] == 2


def test_landmark_aided_agent_without_a_map_says_so_once_and_in_diagnostics(clock):
    rt, ports = runtime(clock, use_landmarks=True)
    assert rt.map_watch.wanted and not runtime(clock)[0].map_watch.wanted
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(80):  # 8 s of odometry, no map
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    said = [t for t in ports.logs if 'no landmark map has arrived' in t]
    assert len(said) == 1 and 'after 5.0 s of input' in said[0]
    # in the diagnostics through health.assess, ranked like every other condition
    # processed to 7.8 s (the odometry at 7.9 s waits out the reorder window)
    assert rt.map_watch.missing_s == pytest.approx(7.8)
    level, message, values = rt.status()
    assert (level, message) == (
        Level.WARN,
        'no landmark map after 7.8 s of input (use_landmarks is set): landmark sightings are '
        'dropped as unknown targets',
    )
    assert values['landmark_map'] == 'missing'
    # the map arrives: OK again, nothing more said
    rt.set_landmarks({6: MapPoint(np.array([1.0, 2.0]), np.diag([1e-4, 1e-4]))})
    rt.push(T0 + 81 * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    level, message, values = rt.status()
    assert level == Level.OK and message == 'localizing' and values['landmark_map'] == 'received'
    assert len([t for t in ports.logs if 'no landmark map' in t]) == 1


def test_the_map_warning_waits_five_seconds_of_input(clock):
    rt, ports = runtime(clock, use_landmarks=True)
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(50):  # 4.9 s: not yet
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    assert rt.status()[0] == Level.OK and not any('landmark map' in t for t in ports.logs)
    assert rt.status()[2]['landmark_map'] == 'missing'


# -- start-up semantics (issue 15, item 7): the same rule as the offline engine -----------


def test_odometry_before_a_late_ground_truth_waits_for_it(clock):
    """A ground-truth backlog: odometry after the initialization stamp is held, not skipped.

    The engine starts the robot at its first ground truth at or after the start and uses
    every input from that stamp on; the topics are separate streams, so here 2 s of
    odometry arrive before the ground truth that initializes.
    """
    rt, ports = runtime(clock)
    for k in range(21):  # odometry at T0 - 0.5 s ... T0 + 1.5 s, 10 Hz
        rt.push(T0 - 500 * MS + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    assert not rt.initialized and len(rt.buffer) == 21  # held: nothing skipped yet
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    assert rt.initialized
    # the 5 readouts stamped before the ground truth are skipped (the engine's start too);
    # the 15 up to the watermark less the reorder window are used: 0.5 m/s for 1.4 s
    assert rt.counters['skipped_before_ground_truth'] == 5
    assert rt.core.counters['propagations'] == 15
    assert rt.core.belief.stamp_ns == T0 + 1400 * MS
    assert abs(rt.core.belief.x[0] - 0.7) < 1e-12


def test_held_inputs_before_initialization_are_bounded(clock, monkeypatch):
    """A source without ground truth: the oldest held inputs are skipped beyond the bound."""
    import dmv_sched.protocol.runtime as runtime_module

    monkeypatch.setattr(runtime_module, 'INIT_HOLD_MAX', 50)
    rt, _ = runtime(clock)
    for k in range(80):
        rt.push(T0 + k * 10 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    assert len(rt.buffer) == 50 and rt.counters['skipped_before_ground_truth'] == 30
    assert not rt.initialized


def start_without(rt, silent):
    """Initialized at T0; odometry to T0 + 0.5 s; metadata of the teammates not ``silent``."""
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(6):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    for j, trace in ((2, 0.05), (3, 0.20)):
        if j not in silent:
            for stamp in (T0 + 400 * MS, T0 + 600 * MS):
                rt.on_metadata(Metadata(j, stamp, trace), 80)


def test_a_step_waits_for_a_teammate_never_heard_from(clock):
    """Its first metadata (stamped at its initialization, before t) makes it a candidate."""
    rt, ports = runtime(clock, q=2)
    start_without(rt, silent={3})
    t = T0 + 500 * MS
    step_at(rt, t)
    assert rt.step is None and rt.deferred is not None  # waits for teammate 3
    clock.advance(0.2)
    rt.tick()
    rt.on_metadata(Metadata(3, T0 + 50 * MS, 0.20), 80)  # initialized at T0 + 50 ms
    assert rt.deferred is not None  # its view at t may still change
    rt.on_metadata(Metadata(3, t + 100 * MS, 0.21), 80)  # now final: the first one
    assert rt.step is not None and [s[0] for s in ports.sent] == [2]
    assert rt.counters['metadata_wait_timeouts'] == 0
    assert sorted(rt.step.report.candidates) == [2, 3]


def test_a_teammate_that_initializes_after_the_step_is_no_candidate(clock):
    rt, ports = runtime(clock, q=2)
    start_without(rt, silent={3})
    t = T0 + 500 * MS
    step_at(rt, t)
    rt.on_metadata(Metadata(3, t + 300 * MS, 0.20), 80)  # its first metadata: after t
    assert rt.step is not None
    assert rt.step.report.candidates == [2]


def test_a_teammate_whose_agent_is_not_running_is_not_waited_for(clock):
    rt, ports = runtime(clock, q=2)
    ports.down = {3}
    start_without(rt, silent={3})
    step_at(rt, T0 + 500 * MS)
    assert rt.step is not None and rt.step.report.candidates == [2]
    assert rt.counters['metadata_wait_timeouts'] == 0


def test_a_running_teammate_that_stays_silent_is_waited_for_once_up_to_startup_wait(clock):
    """Its agent runs but never initializes: the first step measuring it waits startup_wait
    (not metadata_wait: an initializing teammate may be seconds late at the start of a bag),
    says so once and goes on; later steps do not wait for it until it is heard from."""
    rt, ports = runtime(clock, q=2)
    start_without(rt, silent={3})
    t = T0 + 500 * MS
    step_at(rt, t)
    clock.advance(0.51)  # past metadata_wait (0.5 s): still waiting for the first metadata
    rt.tick()
    assert rt.step is None and rt.counters['metadata_wait_timeouts'] == 0
    clock.advance(19.48)  # 19.99 s in all: startup_wait (20 s) has not run out
    rt.tick()
    assert rt.step is None
    clock.advance(0.02)
    rt.tick()
    assert rt.counters['startup_wait_timeouts'] == 1
    assert rt.counters['metadata_wait_timeouts'] == 1
    assert sum('startup wait #1: robot 3 runs but sent no metadata' in x for x in ports.logs) == 1
    assert rt.step.report.candidates == [2]
    rt.requests.answered(2, 1, ResultCode.OK, 150, teammate_belief([2.0, 0.2, 0.0], t))
    assert rt.step is None
    # given up: the next step measuring it (teammate 2 settled) does not wait at all
    rt.on_metadata(Metadata(2, T0 + 1500 * MS, 0.05), 80)
    for k in range(1, 5):
        rt.push(T0 + 500 * MS + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    step_at(rt, T0 + 1 * S)
    assert rt.step is not None and rt.step.report.candidates == [2]
    rt.requests.answered(2, 2, ResultCode.OK, 150, teammate_belief([2.0, 0.2, 0.0], T0 + S))
    # once it sends metadata (stamped before the next step) it is a candidate again
    rt.on_metadata(Metadata(3, T0 + 1200 * MS, 0.2), 80)
    rt.on_metadata(Metadata(2, T0 + 2500 * MS, 0.05), 80)
    rt.on_metadata(Metadata(3, T0 + 2500 * MS, 0.2), 80)
    for k in range(1, 5):
        rt.push(T0 + 1 * S + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    step_at(rt, T0 + 1500 * MS)
    assert rt.step is not None and rt.step.report.candidates == [2, 3]
    assert rt.counters['startup_wait_timeouts'] == 1


def test_a_teammate_heard_from_before_is_waited_for_metadata_wait_only(clock):
    """The start-up wait is for teammates never heard from: a late one costs metadata_wait."""
    rt, ports = runtime(clock, q=2)
    start(rt, clock)  # both teammates heard from, metadata up to T0 + 600 ms
    t = T0 + 700 * MS
    for k in range(6, 8):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    rt.on_metadata(Metadata(2, t + 100 * MS, 0.05), 80)  # 3's view at t is not final
    step_at(rt, t)
    assert rt.step is None
    clock.advance(0.51)
    rt.tick()
    assert rt.step is not None and rt.counters['metadata_wait_timeouts'] == 1
    assert rt.counters['startup_wait_timeouts'] == 0


def live_runtime(clock, **changes):
    """Robot 1 of (1, 2, 3) with no ground truth and no initial_pose parameter (a live robot)."""
    import dataclasses

    base, _ = runtime(clock)
    settings = dataclasses.replace(
        base.settings,
        init_from_ground_truth=False,
        init_from_parameter=False,
        odometry_topic='/fleet/tb3_0/odom',
        teammate_names={2: '/fleet/tb3_1', 3: '/fleet/tb3_2'},
        **changes,
    )
    ports = Ports()
    rt = AgentRuntime(settings, base.core_config, MetadataHeuristic(), ports, ports, clock=clock)
    return rt, ports


def test_without_an_initialization_source_the_agent_says_so_once(clock):
    rt, ports = live_runtime(clock)
    for k in range(50):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    assert rt.core is None
    said = [m for m in ports.logs if 'not initialized' in m]
    assert len(said) == 1
    assert said[0].startswith(
        'robot 1: inputs are arriving but the estimator is not initialized; waiting for a pose '
        'on initialpose or set_pose (rviz2: 2D Pose Estimate)'
    )
    assert rt.counters['skipped_before_initial_pose'] == 49  # the last waits for the window
    level, message, _ = rt.status()
    assert (int(level), message) == (
        1,
        'not initialized: waiting for a pose on initialpose or set_pose (rviz2: 2D Pose Estimate)',
    )


def test_set_pose_initializes_and_reinitializes_without_rewinding(clock):
    rt, ports = live_runtime(clock)
    P = np.diag([0.04, 0.04, 0.01])
    rt.set_pose(np.array([1.0, 2.0, 0.5]), P, T0, 'initialpose')
    assert rt.core.stamp_ns == T0 and rt.counters['initial_poses'] == 1
    assert np.allclose(rt.core.belief.x, [1.0, 2.0, 0.5]) and np.allclose(rt.core.belief.P, P)
    for k in range(1, 11):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (1.0, 0.0))
    t_now = rt.core.stamp_ns
    assert t_now == T0 + 900 * MS  # the last odometry waits for the reorder window
    # a pose stamped in the past (or 0) holds from the estimator's time on
    rt.set_pose(np.array([5.0, 5.0, 0.0]), P, 0, 'set_pose')
    assert rt.core.stamp_ns == t_now
    assert np.allclose(rt.core.belief.x, [5.0, 5.0, 0.0])
    assert rt.counters['initializations'] == 2
    assert rt.core.counters['reset_initial_pose'] == 1
    assert any('pose set from set_pose at 100.900 s' in m for m in ports.logs)


def test_odometry_with_its_own_noise_propagates_with_it(clock):
    from dmv_sched.core.motion import MotionNoise

    rt, _ = live_runtime(clock)
    P = np.diag([0.01, 0.01, 0.01])
    rt.set_pose(np.zeros(3), P, T0, 'initialpose')
    noise = MotionNoise(alpha_v=0.0, sigma_w=0.1, sigma_v_min=0.2)
    rt.push(T0, InputKind.ODOMETRY, (1.0, 0.0, noise))
    rt.push(T0 + S, InputKind.ODOMETRY, (1.0, 0.0, noise))
    rt.push(T0 + 2 * S, InputKind.ODOMETRY, (1.0, 0.0, noise))
    b = rt.core.belief
    assert b.stamp_ns == T0 + S
    # 1 s with sigma_v 0.2, sigma_w 0.1 at yaw 0: Pxx += 0.04, Pyy += v^2 P_yaw-ish terms
    assert b.P[0, 0] == pytest.approx(0.01 + 0.04)
    assert b.P[2, 2] == pytest.approx(0.01 + 0.01)


def test_diagnostics_judge_the_recent_window_and_stale_odometry(clock):
    rt, _ = live_runtime(clock, window_s=5.0, odom_timeout_s=1.0, metadata_timeout_s=100.0)
    rt.set_pose(np.zeros(3), np.diag([0.01, 0.01, 0.01]), T0, 'initialpose')
    rt.reject('bad_odometry', 'odometry v=nan')
    level, message, values = rt.status()
    assert (int(level), message) == (1, '1 rejected in the last 5 s (rejected_bad_odometry 1)')
    for k in range(60):  # 6 s at 10 Hz, status every second
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
        clock.advance(0.1)
        if k % 10 == 9:
            level, message, values = rt.status()
    assert (int(level), message) == (0, 'localizing')  # the rejection left the window
    assert values['rejected_bad_odometry'] == '1'  # the lifetime count stays beside it
    assert float(values['recent_input_odometry_per_s']) == pytest.approx(10.0)
    clock.advance(1.5)  # odometry stopped
    level, message, _ = rt.status()
    assert int(level) == 2
    assert message.startswith('no odometry on /fleet/tb3_0/odom for 1.6 s')


def test_initial_pose_without_ground_truth_releases_the_held_inputs(clock):
    # init_from_ground_truth (the default) and no ground truth: inputs are held, the agent
    # says so after odom_timeout of input, and a pose on initialpose starts it
    rt, ports = runtime(clock)
    for k in range(30):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
        clock.advance(0.1)
    said = [m for m in ports.logs if 'not initialized' in m]
    assert len(said) == 1 and 'waiting for the first ground_truth message or a pose on' in said[0]
    rt.set_pose(np.zeros(3), np.diag([0.01, 0.01, 0.01]), T0 + 1500 * MS, 'initialpose')
    assert rt.counters['skipped_before_initial_pose'] == 15  # before the pose: superseded
    for k in range(30, 40):
        rt.push(T0 + k * 100 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    assert rt.core.stamp_ns == T0 + 3800 * MS
    assert rt.core.counters['propagations'] >= 20


def test_latency_samples_are_bounded_and_all_counted(clock, monkeypatch):
    """A long run keeps only the latest latencies (memory), while n counts every one."""
    import dmv_sched.protocol.runtime as runtime_module

    monkeypatch.setattr(runtime_module, 'LATENCY_SAMPLES', 20)
    rt, _ = runtime(clock)
    rt.push(T0, InputKind.GROUND_TRUTH, np.array([0.0, 0.0, 0.0]))
    for k in range(1, 60):
        rt.push(T0 + k * 10 * MS, InputKind.ODOMETRY, (0.5, 0.0))
    done = rt.counters['input_odometry'] - len(rt.buffer)  # the rest wait in the window
    assert done > 20
    assert len(rt.latency_ms['propagation']) == 20
    assert rt.latency_summary()['propagation']['n'] == done
