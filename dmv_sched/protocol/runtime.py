"""One agent's run time: inputs in, steps driven, outputs through ports, on an injected clock.

Owns what the ``agent`` node does between receiving a message and sending one: the
estimator (:class:`~dmv_sched.core.agent.AgentCore`, created at the first usable
input), the :class:`~.reorder.ReorderBuffer` and the time-jump reset, the metadata
board (acceptance of teammates' metadata, the wait for settled metadata before a
step starts), the measurement step in progress and its
:class:`~.requests.BeliefRequests`, the GetBelief answers (:mod:`.answering`), the
pose grid (pose_rate), counters, latencies and the diagnostics summary. It must not
touch ROS: messages arrive converted (core types) and leave through the
:class:`Outputs` and :class:`~.requests.Transport` ports the node implements; time
comes from the clock it is given.

Times: stamps int nanoseconds of message time; ``clock`` monotonic seconds (wall).
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter, deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import numpy as np

from dmv_sched.core.agent import (
    BELIEF_FLOATS,
    METADATA_FLOATS,
    AgentConfig,
    AgentCore,
    BeliefForm,
    MapPoint,
    MeasurementStep,
    Metadata,
    MetadataBoard,
    MetadataVariant,
    RelativeMeasurement,
    StepReport,
)
from dmv_sched.core.belief import Belief
from dmv_sched.core.errors import CoreError
from dmv_sched.core.scheduling import Scheduler
from dmv_sched.protocol.answering import Answer, AnswerView, ResultCode, answer
from dmv_sched.protocol.health import CounterWindow, HealthInputs, Level, assess, rates
from dmv_sched.protocol.idle import INPUT_IDLE
from dmv_sched.protocol.mapwatch import MapWatch
from dmv_sched.protocol.reorder import Clock, InputKind, ReorderBuffer
from dmv_sched.protocol.requests import BeliefRequests, Transport


@dataclass(frozen=True)
class RuntimeSettings:
    """The agent's protocol settings, units converted once.

    Attributes:
        robot_id, team: this robot and its team (ids >= 1).
        form: belief form asked of teammates.
        variant: metadata variant broadcast and accepted.
        reorder_ns: reorder window [ns]; jump_ns: time-jump threshold [ns].
        idle_flush_s: flush the buffer after this long without input [s, wall].
        max_future_ns: metadata or requests this far ahead of our time are refused [ns].
        metadata_wait_s: longest wait for settled metadata before a step [s, wall].
        startup_wait_s: longest wait for the first metadata of a running teammate never
            heard from [s, wall; at least metadata_wait_s], once per teammate.
        belief_wait_s, belief_resend_s, belief_timeout_s: request policy [s, wall]
            (:class:`~.requests.BeliefRequests`).
        start_time_ns: inputs before it are skipped [ns]; origin of the pose grid.
        pose_period_ns: pose grid period [ns]; 0: a pose after every input.
        init_from_ground_truth: initialize at the first ground truth, else at the
            first input from ``initial_pose``.
        initial_pose: [x m, y m, yaw rad]; initial_covariance: its diagonal.
        init_from_parameter: without ground truth, initialize from ``initial_pose`` at
            the first input; False: wait for :meth:`AgentRuntime.set_pose` (initialpose).
        window_s: the diagnostics window [s, wall] (:mod:`.health`).
        odom_timeout_s: no odometry for this long is an ERROR [s, wall].
        metadata_timeout_s: a teammate without metadata for this long is a WARN [s, wall].
        odometry_topic, teammate_names: how diagnostics name the odometry input and each
            teammate (id -> e.g. its namespace).
    """

    robot_id: int
    team: tuple[int, ...]
    form: BeliefForm
    variant: MetadataVariant
    reorder_ns: int
    jump_ns: int
    idle_flush_s: float
    max_future_ns: int
    metadata_wait_s: float
    belief_wait_s: float
    belief_resend_s: float
    belief_timeout_s: float
    start_time_ns: int
    pose_period_ns: int
    init_from_ground_truth: bool
    initial_pose: tuple[float, float, float]
    initial_covariance: tuple[float, float, float]
    init_from_parameter: bool = True
    startup_wait_s: float = 20.0
    window_s: float = 10.0
    odom_timeout_s: float = 2.0
    metadata_timeout_s: float = 5.0
    odometry_topic: str = 'odometry'
    teammate_names: Mapping[int, str] = dataclasses.field(default_factory=dict)


#: Latencies kept per kind for the p50/p99 figures (the latest; older ones are dropped)
LATENCY_SAMPLES = 5000

#: Most inputs held before the initializing ground truth (20000: the stream readers' depth)
INIT_HOLD_MAX = 20000


@dataclass(frozen=True)
class StepCost:
    """What one measurement step exchanged, for its ScheduleDecision.

    payload_floats / payload_bytes: metadata read and beliefs delivered (as the offline
    engine counts them); overhead_bytes: resends, refusals, rejections and timeouts;
    wall_ms: wall time from the step's input to its end.
    """

    payload_floats: int
    payload_bytes: int
    overhead_bytes: int
    wall_ms: float


class Outputs(Protocol):
    """What the runtime sends out (the node: publishers, the logger, subscriptions)."""

    def publish_metadata(self, md: Metadata) -> None:
        """Broadcast own metadata."""
        ...

    def publish_pose(self, belief: Belief) -> None:
        """Publish the estimate."""
        ...

    def publish_decision(self, report: StepReport, cost: StepCost) -> None:
        """Publish one measurement step's decision."""
        ...

    def log(self, warning: bool, text: str) -> None:
        """Log a line (info, or a warning)."""
        ...

    def ground_truth_wanted(self, wanted: bool) -> None:
        """Ground truth is needed (again, after a reset) or not any more (initialized)."""
        ...


class _Deferred(NamedTuple):
    """A measurement step waiting for teammates' metadata."""

    t_ns: int
    measurements: Sequence[RelativeMeasurement]
    begun: float  # clock [s] when it began waiting (metadata_wait, startup_wait from there)
    wall0: float  # perf counter [s] at its input


class AgentRuntime:
    """One agent's protocol (see the module docstring)."""

    def __init__(
        self,
        settings: RuntimeSettings,
        core_config: AgentConfig,
        scheduler: Scheduler,
        outputs: Outputs,
        transport: Transport,
        clock: Clock = time.monotonic,
        perf: Clock = time.perf_counter,
    ) -> None:
        """Wire the parts; the estimator starts at the first usable input."""
        s = self.settings = settings
        self.core_config = core_config
        self.scheduler = scheduler
        self.out = outputs
        self.transport = transport
        self.clock = clock
        self.perf = perf
        self.counters: Counter[str] = Counter()
        self.core: AgentCore | None = None
        self.board = MetadataBoard()
        #: running teammates never heard from whose start-up wait ran out: not awaited
        #: again until heard from (or dropped: restart, time jump)
        self.given_up: set[int] = set()
        self.board_bytes: dict[int, int] = {}
        self.buffer = ReorderBuffer(
            clock, reorder_ns=s.reorder_ns, jump_ns=s.jump_ns, idle_flush_s=s.idle_flush_s
        )
        self.requests = BeliefRequests(
            clock,
            transport,
            self._provide,
            self.counters,
            wait_s=s.belief_wait_s,
            resend_s=s.belief_resend_s,
            timeout_s=s.belief_timeout_s,
        )
        self.step: MeasurementStep | None = None
        self.deferred: _Deferred | None = None
        #: the input that initializes (ground truth at or after start_time_ns) has arrived
        self._init_input_seen = not settings.init_from_ground_truth
        #: ground truth asked of the node (it subscribes at start when it initializes)
        self.wants_ground_truth = settings.init_from_ground_truth
        self._wall0 = 0.0
        self.next_pose_ns: int | None = None
        #: the latest LATENCY_SAMPLES wall latencies [ms] of each kind (bounded: a long run
        #: must not grow them), and how many were measured in all
        self.latency_ms: dict[str, deque[float]] = {
            k: deque(maxlen=LATENCY_SAMPLES) for k in ('propagation', 'measurement_step')
        }
        self.latency_n: Counter[str] = Counter()
        self.map_watch = MapWatch(core_config.use_landmarks)
        # health (diagnostics over a recent window, stale inputs)
        self.started = clock()
        self.window = CounterWindow(s.window_s)
        self.last_odometry: float | None = None
        self.last_metadata: dict[int, float | None] = {j: None for j in s.team if j != s.robot_id}
        self._said_uninitialized = False
        self._uninitialized_since: float | None = None

    # -- inputs --------------------------------------------------------------------------
    def push(self, t_ns: int, kind: InputKind, payload: Any) -> None:
        """Queue an input (odometry (v, w), measurements, or a ground-truth pose x)."""
        self.counters[f'input_{kind.name.lower()}'] += 1
        if kind == InputKind.ODOMETRY:
            self.last_odometry = self.clock()
        r = self.buffer.push(t_ns, kind, payload)
        if not r.queued:
            self.counters[r.reason] += 1
            return
        if r.seen_from is not None:
            self.out.log(
                True,
                f'time jumped back on {kind.label} from {r.seen_from * 1e-9:.3f} s to '
                f'{t_ns * 1e-9:.3f} s: the inputs from before the jump are processed first; '
                'the estimator resets when odometry jumps back too',
            )
            if self.settings.init_from_ground_truth and not self.wants_ground_truth:
                # asked for again now, until a sample of the new epoch is parked to
                # initialize it (a fresh subscription delivers only the new epoch's)
                self.buffer.move(InputKind.GROUND_TRUTH)
                self._want_ground_truth(True)
        if r.parked:
            self.counters['parked_after_time_jump'] += 1
            if kind == InputKind.GROUND_TRUTH and t_ns >= self.settings.start_time_ns:
                self._want_ground_truth(False)  # it initializes the new epoch: enough
            return
        if r.jumped_from is not None:
            self._time_jump(r.jumped_from, t_ns)
        if kind == InputKind.GROUND_TRUTH and t_ns >= self.settings.start_time_ns:
            self._init_input_seen = True
        if self.core is None:  # inputs for longer than odom_timeout, nothing initializes
            now = self.clock()
            if self._uninitialized_since is None:
                self._uninitialized_since = now
            elif now - self._uninitialized_since > self.settings.odom_timeout_s:
                self._say_uninitialized()
        if self.core is not None and r.late:
            n = self._count('late_inputs')
            if n:
                b = self.buffer
                self.out.log(
                    True,
                    f'late input #{n} ({kind.label} at {t_ns * 1e-9:.3f} s): inputs up to '
                    f'{b.processed_ns * 1e-9:.3f} s were processed already (odometry at '
                    f'{b.watermark * 1e-9:.3f} s); raise reorder_window if this recurs',
                )
        self._drain(flush=False)

    def set_landmarks(self, landmarks: Mapping[int, MapPoint]) -> None:
        """The landmark map (tells landmark measurements from unknown targets)."""
        self.core_config = dataclasses.replace(self.core_config, landmarks=dict(landmarks))
        if self.core is not None:
            self.core.config = self.core_config
        self.map_watch.map_arrived()
        self.out.log(False, f'landmark map: {len(landmarks)} landmarks')

    def on_metadata(self, md: Metadata, nbytes: int) -> None:
        """A teammate's validated metadata (``nbytes`` on the wire): kept if newest."""
        s = self.settings
        old = self.board.newest(md.agent_id)
        if old is not None and md.stamp_ns < old.stamp_ns:
            if old.stamp_ns - md.stamp_ns > s.jump_ns:
                self.board.drop(md.agent_id)  # the teammate restarted or time jumped
                self.board.add(md)
                self.counters['metadata_time_jump'] += 1
            else:
                self.counters['rejected_metadata_out_of_order'] += 1
            return
        newest = self.buffer.newest_ns
        if newest and md.stamp_ns > newest + s.max_future_ns:
            self.reject(
                'metadata_future_stamp',
                f'robot {md.agent_id}: metadata at {md.stamp_ns} ns is ahead of '
                f'our time {newest} ns',
            )
            return
        self.board.add(md)
        self.given_up.discard(md.agent_id)
        self.last_metadata[md.agent_id] = self.clock()
        self.board_bytes[md.agent_id] = int(nbytes)
        self.counters['metadata_received'] += 1
        if self.deferred is not None and self._metadata_settled():
            self._start_deferred()

    def answer(self, requester: int, stamp_ns: int, allow_prediction: bool) -> Answer:
        """Answer a teammate's GetBelief request (:func:`~.answering.answer`), counted."""
        self.counters['belief_requests_served'] += 1
        s = self.settings
        view = AnswerView(
            s.robot_id,
            s.team,
            self.buffer.processed_ns,
            self.buffer.watermark,
            s.max_future_ns,
            self._has_unprocessed_before,
            None if self.core is None else self.core.belief_at,
        )
        a = answer(requester, stamp_ns, allow_prediction, view)
        if a.predicted:
            self.counters['belief_answered_by_prediction'] += 1
        if a.code != ResultCode.OK:
            self.counters[f'refused_{a.code.key}'] += 1
        return a

    def tick(self) -> None:
        """Steady-clock tick: request deadlines, the metadata wait, the idle flush, retries."""
        now = self.clock()
        self.requests.check_timeouts(now)
        d = self.deferred
        if (
            d is not None
            and now >= d.begun + self.settings.metadata_wait_s
            and not self._starting_up(d, now)
        ):
            self._wait_ran_out(d)
            self._start_deferred()
        if self.buffer.idle(now) and self.step is None and self.deferred is None:
            self._drain(flush=True)
            if not self.buffer and self.step is None and self.deferred is None:
                # input stopped before odometry jumped back: the new epoch begins now
                jump = self.buffer.end_epoch()
                if jump is not None:
                    self._time_jump(*jump)
                    self._drain(flush=True)
        if (
            not self.buffer
            and self.step is None
            and self.deferred is None
            and self.buffer.watch.say_once()
        ):
            # once per stop: the end of a replay or a source that went quiet (the team
            # runner waits for this line before it stops the agents)
            self.out.log(
                False,
                f'{INPUT_IDLE}: no input for {self.settings.idle_flush_s:g} s; every input '
                f'up to {self.buffer.processed_ns * 1e-9:.3f} s is processed',
            )
        self.requests.send_retries(now)

    def reject(self, reason: str, detail: str) -> None:
        """Count a rejected input under ``rejected_<reason>``; log the first and every 1000th."""
        n = self._count(f'rejected_{reason}')
        if n:
            self.out.log(True, f'rejected ({reason}, #{n}): {detail}')

    @property
    def initialized(self) -> bool:
        """True once the estimator exists."""
        return self.core is not None

    # -- processing ----------------------------------------------------------------------
    def _drain(self, flush: bool) -> None:
        """Process due inputs in stamp order while no step is under way.

        Before initialization from ground truth, inputs are held until a ground truth at
        or after ``start_time_ns`` is in the buffer: the topics are separate streams, and
        a ground-truth backlog must not let odometry after the initialization stamp go
        by unused (the offline engine starts each robot at that sample and uses every
        input from it on). At most :data:`INIT_HOLD_MAX` inputs are held; beyond that
        the oldest are skipped (a source without ground truth).
        """
        while not self._init_input_seen and len(self.buffer) > INIT_HOLD_MAX:
            self.buffer.pop_due(flush=True)
            self.counters['skipped_before_ground_truth'] += 1
        while self.step is None and self.deferred is None:
            if not self._init_input_seen:
                return
            item = self.buffer.pop_due(flush)
            if item is None:
                return
            self._process(*item)

    def _process(self, t: int, kind: InputKind, payload: Any) -> None:
        self._sample_pose(t)
        if self.core is None and not self._initialize(t, kind, payload):
            return
        core = self.core
        assert core is not None
        if kind == InputKind.GROUND_TRUTH:
            return
        if kind == InputKind.ODOMETRY:
            w0 = self.perf()
            try:
                core.on_odometry(t, *payload)  # (v, w) or (v, w, its MotionNoise)
            except CoreError as err:
                self.reject('odometry_out_of_order', str(err))
                return
            self._latency('propagation', (self.perf() - w0) * 1e3)
            self._after_event(propagated=True)
            warning = self.map_watch.check(t)
            if warning:
                self.out.log(True, warning)
            return
        self._begin_step(t, payload)

    def _initialize(self, t: int, kind: InputKind, payload: Any) -> bool:
        """Create the core at the first usable input (prior from GT or initial_pose)."""
        s = self.settings
        if t < s.start_time_ns:
            self.counters['skipped_before_start'] += 1
            return False
        if s.init_from_ground_truth:
            if kind != InputKind.GROUND_TRUTH:
                self.counters['skipped_before_ground_truth'] += 1
                self._say_uninitialized()
                return False
            x = payload
            source = 'ground truth'
        elif not s.init_from_parameter:
            self.counters['skipped_before_initial_pose'] += 1
            self._say_uninitialized()
            return False
        else:
            x = np.array(s.initial_pose, dtype=float)
            source = 'initial_pose'
        prior = Belief(x, np.diag(np.array(s.initial_covariance, dtype=float)), int(t))
        self.core = AgentCore(self.core_config, prior)
        self.counters['initializations'] += 1
        self._want_ground_truth(False)
        self.out.log(
            False,
            f'initialized at {t * 1e-9:.3f} s from {source}: x={x.tolist()}, '
            f'P=diag({list(s.initial_covariance)})',
        )
        self._after_event(propagated=True)
        return True

    def waiting_for(self) -> str:
        """What initializes this agent, in words (for the log and diagnostics)."""
        s = self.settings
        sources = ['a pose on initialpose or set_pose (rviz2: 2D Pose Estimate)']
        if s.init_from_ground_truth:
            sources.insert(0, 'the first ground_truth message')
        return ' or '.join(sources)

    def _say_uninitialized(self) -> None:
        """Once: inputs arrive, but nothing has initialized the estimator yet."""
        if self._said_uninitialized:
            return
        self._said_uninitialized = True
        self.out.log(
            True,
            f'robot {self.settings.robot_id}: inputs are arriving but the estimator is not '
            f'initialized; waiting for {self.waiting_for()} (or set '
            'init_from_ground_truth:=false init_from_parameter:=true initial_pose:=[x,y,yaw])',
        )

    def set_pose(self, x: np.ndarray, P: np.ndarray, t_ns: int, source: str) -> None:
        """(Re-)initialize at pose ``x`` with covariance ``P`` (3x3, validated by the caller).

        Applied at ``max(t_ns, the estimator's time, the inputs processed)``: the
        estimator does not rewind, so a pose stamped in the past (or 0, as a hand-made
        message may be) holds from now on. A measurement step in progress is given up
        (its teammates' answers would update a belief that no longer exists).
        """
        t = max(int(t_ns), self.buffer.processed_ns)
        if self.core is not None:
            t = max(t, self.core.stamp_ns)
        prior = Belief(np.asarray(x, dtype=float), np.asarray(P, dtype=float), int(t))
        if self.step is not None or self.deferred is not None:
            self.counters['steps_abandoned_for_initial_pose'] += 1
            self.requests.clear()
            self.step = None
            self.deferred = None
        while self.buffer.waiting_before(t):  # inputs before the pose: superseded by it
            self.buffer.pop_due(flush=True)
            self.counters['skipped_before_initial_pose'] += 1
        self._init_input_seen = True  # no ground truth to wait for any more
        if self.core is None:
            self.core = AgentCore(self.core_config, prior)
        else:
            self.core.reset(prior, 'initial_pose')
        self.next_pose_ns = None
        self.counters['initializations'] += 1
        self.counters['initial_poses'] += 1
        self._want_ground_truth(False)
        self.out.log(
            False,
            f'robot {self.settings.robot_id}: pose set from {source} at {t * 1e-9:.3f} s: '
            f'x={prior.x.round(4).tolist()}, P diag={np.diag(prior.P).round(6).tolist()}',
        )
        if t > 0:
            self._after_event(propagated=True)
        self._drain(flush=False)

    def _time_jump(self, newest: int, t_ns: int) -> None:
        """Time went backwards (bag restarted or looped): reset cleanly and say so.

        Called when the buffer begins the new epoch (odometry jumped too, or input
        stopped): the epoch before it has been processed; the inputs parked since the
        jump wait in the buffer.
        """
        self.out.log(
            True,
            f'time jumped back from {newest * 1e-9:.3f} s to {t_ns * 1e-9:.3f} s: '
            'resetting the estimator to the prior',
        )
        self.counters['time_jump_resets'] += 1
        self.requests.clear()
        self.step = None
        self.deferred = None
        self.board.clear()
        self.given_up.clear()
        self.core = None
        s = self.settings
        self._init_input_seen = not s.init_from_ground_truth or self.buffer.holds(
            InputKind.GROUND_TRUTH, s.start_time_ns
        )
        self.next_pose_ns = None
        if not self._init_input_seen:  # no sample parked to initialize the new epoch
            self._want_ground_truth(True)

    def _want_ground_truth(self, wanted: bool) -> None:
        """Ask the node to (un)subscribe ground truth, when that changes."""
        if wanted != self.wants_ground_truth:
            self.wants_ground_truth = wanted
            self.out.ground_truth_wanted(wanted)

    def _after_event(self, propagated: bool) -> None:
        core = self.core
        if propagated:
            md = core.take_metadata()  # metadata follows propagations, at metadata_rate
            if md is not None:
                self.out.publish_metadata(md)
        if self.settings.pose_period_ns == 0:
            self.out.publish_pose(core.belief)

    def _sample_pose(self, t: int) -> None:
        """With pose_rate: before an input at t, publish the estimate held at each grid time < t.

        Grid times are start_time_ns + k / pose_rate; the pose published for grid time g
        is the latest estimate stamped at or before g, the sample a subscriber would
        hold at g (and exactly what the offline engine's metrics sample).
        """
        period = self.settings.pose_period_ns
        if period == 0 or self.core is None:
            return
        if self.next_pose_ns is None:
            origin = self.settings.start_time_ns
            k = -(-(self.core.stamp_ns - origin) // period)  # ceil
            self.next_pose_ns = origin + max(k, 0) * period
        if t > self.next_pose_ns:
            self.out.publish_pose(self.core.belief)
            while self.next_pose_ns < t:
                self.next_pose_ns += period

    # -- measurement steps ---------------------------------------------------------------
    def _begin_step(self, t: int, meas: Sequence[RelativeMeasurement]) -> None:
        """Announce the step (metadata of bel^-(t)), then start it once metadata is settled."""
        self.out.publish_metadata(self.core.step_metadata(t))
        self.deferred = _Deferred(t, meas, self.clock(), self.perf())
        if self._metadata_settled():
            self._start_deferred()

    def _awaited(self, d: _Deferred) -> list[int]:
        """Measured teammates whose metadata the deferred step waits for (the board's rule).

        :meth:`~dmv_sched.core.agent.MetadataBoard.awaited`: live teammates (heard from
        within ``metadata_max_age``) and running ones never heard from (at start-up:
        their first metadata is on the way), until their view at the stamp is final.
        """
        max_age = self.core_config.metadata_max_age_ns
        me, team = self.settings.robot_id, self.settings.team
        ids = sorted({m.target_id for m in d.measurements} & set(team) - {me})
        running, given_up = self.transport.running, self.given_up
        return [
            j
            for j in ids
            if self.board.awaited(j, d.t_ns, max_age, running(j) and j not in given_up)
        ]

    def _starting_up(self, d: _Deferred, now: float) -> bool:
        """``d`` waits on past metadata_wait: a running teammate never heard from is awaited.

        A teammate whose agent runs but has sent no metadata yet is initializing (the start
        of a bag: its agent may still be skipping the inputs before the start time); the
        offline engine has it as a candidate from its initialization on, so the step waits
        up to startup_wait for its first metadata. Once that ran out, the teammate is given
        up (counted, said once) and no step waits for it until it is heard from.
        """
        silent = [j for j in self._awaited(d) if self.board.newest(j) is None]
        if not silent:
            return False
        s = self.settings
        if now < d.begun + max(s.startup_wait_s, s.metadata_wait_s):
            return True
        for j in silent:
            self.given_up.add(j)
            n = self._count('startup_wait_timeouts')
            if n:
                self.out.log(
                    True,
                    f'startup wait #{n}: robot {j} runs but sent no metadata within '
                    f'startup_wait ({self.settings.startup_wait_s:g} s); steps go on without '
                    'it until it is heard from (is it initialized? its agent logs say)',
                )
        return False

    def _metadata_settled(self) -> bool:
        """The deferred step's view of its measured, present teammates can no longer change."""
        return not self._awaited(self.deferred)

    def _wait_ran_out(self, d: _Deferred) -> None:
        """The metadata wait of ``d`` ran out: counted, and said (first 3, every 1000th)."""
        late = self._awaited(d)
        n = self._count('metadata_wait_timeouts')
        if n:
            self.out.log(
                True,
                f'metadata wait #{n}: the step at {d.t_ns * 1e-9:.3f} s goes on after '
                f'metadata_wait ({self.settings.metadata_wait_s:g} s) without the final '
                f'metadata of robots {late} (never heard from: '
                f'{[j for j in late if self.board.newest(j) is None]})',
            )

    def _start_deferred(self) -> None:
        d = self.deferred
        self.deferred = None
        self.step = self.core.begin_step(
            d.t_ns,
            d.measurements,
            self.board.view(d.t_ns, exclude=self.settings.robot_id),
            self.scheduler,
        )
        self._wall0 = d.wall0
        self.requests.begin(self.step.stamp_ns)
        self._send_requests()

    def _send_requests(self) -> None:
        """Send the requests the step needs now; finish the step when it needs none."""
        step = self.step
        if step is None:
            return
        while not step.done:
            new = step.take_requests()
            if not new:
                return  # waiting for answers
            for j in new:
                if not self.requests.send(j):
                    self.counters['belief_unavailable'] += 1
                    step.provide(j, None, 'unavailable')
        if self.step is step:
            self._finish_step()

    def _provide(self, j: int, belief: Belief | None, reason: str) -> None:
        """An outcome of the request machine, given to the step."""
        if self.step is None:
            return
        floats = BELIEF_FLOATS[self.settings.form] if belief is not None else 0
        self.step.provide(j, belief, reason, floats=floats)
        self._send_requests()

    def _finish_step(self) -> None:
        rep = self.step.finish()
        self.step = None
        self.requests.end()
        wall_ms = (self.perf() - self._wall0) * 1e3
        self._latency('measurement_step', wall_ms)
        self.counters['measurement_steps'] += 1
        if rep.candidates:
            self.out.publish_decision(rep, self._cost(rep, wall_ms))
        self._after_event(propagated=False)
        self._drain(flush=False)

    def _cost(self, rep: StepReport, wall_ms: float) -> StepCost:
        floats = meta_bytes = 0
        if self.scheduler.metadata is not None:
            meta_bytes = sum(self.board_bytes.get(j, 0) for j in rep.candidates)
            floats = len(rep.candidates) * METADATA_FLOATS[self.scheduler.metadata]
        return StepCost(
            floats + rep.belief_floats,
            meta_bytes + self.requests.payload_bytes,
            self.requests.overhead_bytes,
            wall_ms,
        )

    def _has_unprocessed_before(self, t: int) -> bool:
        """True if inputs stamped before ``t`` wait in the buffer or in a step."""
        if self.step is not None and self.step.stamp_ns < t:
            return True
        if self.deferred is not None and self.deferred.t_ns < t:
            return True
        return self.buffer.waiting_before(t)

    # -- reports -------------------------------------------------------------------------
    def _count(self, key: str) -> int:
        """Count one ``key`` event; its number if worth a log line (the first 3, every 1000th)."""
        self.counters[key] += 1
        n = self.counters[key]
        return n if n <= 3 or n % 1000 == 0 else 0

    def final_belief(self) -> dict | None:
        """The latest belief (JSON-ready), or None before initialization."""
        if self.core is None:
            return None
        b = self.core.belief
        return {'stamp_ns': b.stamp_ns, 'x': b.x.tolist(), 'P': b.P.tolist()}

    def _latency(self, key: str, ms: float) -> None:
        """One wall latency [ms] of ``key`` (the window keeps the latest)."""
        self.latency_ms[key].append(ms)
        self.latency_n[key] += 1

    def latency_summary(self) -> dict[str, dict[str, float]]:
        """p50/p99 wall latency [ms] of propagation and of measurement steps.

        Over the latest :data:`LATENCY_SAMPLES` of each; ``n`` counts all measured.
        """
        out = {}
        for key, samples in self.latency_ms.items():
            if samples:
                a = np.fromiter(samples, dtype=float, count=len(samples))
                out[key] = {
                    'p50': float(np.percentile(a, 50)),
                    'p99': float(np.percentile(a, 99)),
                    'n': self.latency_n[key],
                }
        return out

    def all_counters(self) -> dict[str, int]:
        """Runtime, core and scheduler counters together (e.g. the dnn guard's)."""
        out = dict(self.counters)
        if self.core is not None:
            for k, v in self.core.counters.items():
                out[f'core_{k}'] = int(v)
        for k, v in getattr(self.scheduler, 'counters', {}).items():
            out[f'scheduler_{k}'] = int(v)
        return out

    def status(self) -> tuple[Level, str, dict[str, str]]:
        """(level, message, values) of the diagnostics (:func:`~.health.assess`).

        The level judges the last ``window_s`` (rejections, timeouts) and the inputs'
        ages (odometry, each teammate's metadata); the values hold the lifetime
        counters, the window's rates [1/s] and counts, latencies and state.
        """
        s = self.settings
        now = self.clock()
        counters = self.all_counters()
        recent, span = self.window.recent(now, counters)
        self.window.sample(now, counters)
        level, message = assess(
            HealthInputs(
                now=now,
                started=self.started,
                initialized=self.core is not None,
                waiting_for=self.waiting_for(),
                last_odometry=self.last_odometry,
                odometry_topic=s.odometry_topic,
                last_metadata=self.last_metadata,
                teammate_names=s.teammate_names,
                recent=recent,
                window_s=s.window_s,
                odom_timeout_s=s.odom_timeout_s,
                metadata_timeout_s=s.metadata_timeout_s,
                map_missing_s=self.map_watch.missing_s,
            )
        )
        values = {k: str(v) for k, v in sorted(counters.items())}
        if self.map_watch.wanted:
            values['landmark_map'] = 'received' if self.map_watch.arrived else 'missing'
        keys = ('input_odometry', 'input_measurements', 'metadata_received', 'measurement_steps')
        for k, v in rates(recent, span, keys).items():
            values[f'recent_{k}_per_s'] = f'{v:.3f}'
        values['recent_window_s'] = f'{span:.1f}'
        values['recent_rejected'] = str(sum(v for k, v in recent.items() if 'rejected' in k))
        if self.last_odometry is not None:
            values['odometry_age_s'] = f'{now - self.last_odometry:.2f}'
        for key, lat in self.latency_summary().items():
            values[f'{key}_latency_p50_ms'] = f'{lat["p50"]:.4f}'
            values[f'{key}_latency_p99_ms'] = f'{lat["p99"]:.4f}'
        if self.core is not None:
            values['trace'] = f'{self.core.belief.trace:.6g}'
            values['stamp_s'] = f'{self.core.stamp_ns * 1e-9:.3f}'
        values['teammates_with_metadata'] = str(len(self.board))
        return level, message, values
