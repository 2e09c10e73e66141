"""One robot's cooperative-localization agent, without middleware.

:class:`AgentCore` is the state machine that both the offline team engine
(:mod:`dmv_sched.sim.engine`) and the ROS 2 ``agent`` node drive, so the
two run the very same estimation and scheduling code. It

- propagates the belief with odometry readouts held constant between readouts
  (zero-order hold: a readout (v, w) at t_k acts on [t_k, t_k+1));
- produces the metadata teammates schedule with (trace(P_i-) and/or the 2x2
  position covariance);
- answers belief requests for a past or present stamp from a bounded history
  (propagating the stored belief to the stamp asked);
- runs a measurement step (:class:`MeasurementStep`): landmark updates
  (absolute aiding, when enabled) and then the scheduler-driven greedy loop of
  Algorithm 1 over the teammate candidates, asking the caller for the beliefs
  it needs and applying DMV updates (Eq. 4-7) in order, with chi-square gating.

Times are int nanoseconds; angles radians; positions metres, frame ``map``.
"""

from __future__ import annotations

import bisect
import math
import time
from collections import Counter, deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from dmv_sched.core.belief import Belief
from dmv_sched.core.dmv import dmv_update
from dmv_sched.core.errors import CoreError
from dmv_sched.core.gating import Gate
from dmv_sched.core.measurement import MeasurementNoise
from dmv_sched.core.motion import MotionNoise, propagate_to
from dmv_sched.core.scheduling import Candidate, Scheduler


class BeliefForm(StrEnum):
    """Belief forms of the GetBelief protocol (the parameter ``belief_form``)."""

    FULL = 'full'  # (x, y, yaw) and the 3x3 covariance
    COMPACT = 'compact'  # (x, y) and the 2x2 position covariance


class MetadataVariant(StrEnum):
    """What teammates broadcast for scheduling (the parameter ``metadata_variant``)."""

    TRACE = 'trace'  # trace(P-), one number
    POSITION_COV = 'position_cov'  # trace(P-) and [Pxx, Pxy, Pyy]


FULL = BeliefForm.FULL
COMPACT = BeliefForm.COMPACT
#: Floats in a belief transfer: state + covariance entries of the message.
BELIEF_FLOATS = {FULL: 3 + 9, COMPACT: 2 + 3}
#: Floats of metadata per teammate.
METADATA_FLOATS = {MetadataVariant.TRACE: 1, MetadataVariant.POSITION_COV: 3}


@dataclass(frozen=True)
class Metadata:
    """What a teammate broadcasts for scheduling.

    Attributes:
        agent_id: the sender.
        stamp_ns: time of the belief it describes.
        trace: trace(P-) [m^2 + rad^2].
        position_cov: [Pxx, Pxy, Pyy] of the position block [m^2], or None.
    """

    agent_id: int
    stamp_ns: int
    trace: float
    position_cov: tuple[float, float, float] | None = None


def _stamp(md: Metadata) -> int:
    return md.stamp_ns


class MetadataBoard:
    """The teammates' metadata a robot has received, and what it may use at a stamp.

    A measurement step at ``t`` uses, of each teammate, the latest metadata stamped
    strictly before ``t`` (:meth:`view`), the same rule as belief requests
    (:meth:`AgentCore.belief_at` answers bel^-(t) from history before ``t``). The
    choice is final once a teammate's metadata stamped at or after ``t`` has arrived
    (:meth:`settled`): metadata arrives in stamp order, so nothing older can still
    come. This makes what a robot sees independent of message timing: the offline
    engine and the ROS node, driving this same class, see the same metadata.

    Start-up (the same rule from the first message of a bag): a teammate is a candidate
    at ``t`` only through metadata stamped before ``t``, so a teammate that initializes
    at or after ``t`` is not one, and a teammate that initialized before ``t`` is one
    (its first metadata is stamped at its initialization). A step therefore waits for a
    teammate it has *never* heard from as for a live one (:meth:`awaited`), as long as
    that teammate's agent is known to run (discovered): its first metadata may be on
    the way, and the step cannot know whether that stamp is before ``t``. A teammate
    that is not running is not waited for, nor one heard from but silent for longer than
    the metadata age limit (it stopped). The offline engine meets the rule by
    construction: every robot runs from its initialization, its first metadata (at its
    initialization stamp) is on the board before any step, and events run in stamp
    order, so every view is final when a step reads it. The ROS agent
    (:mod:`dmv_sched.protocol.runtime`) meets it by waiting while :meth:`awaited`.

    Keeps the last ``depth`` messages per teammate (bounded memory).
    """

    def __init__(self, depth: int = 64) -> None:
        """Keep up to ``depth`` messages per teammate."""
        if depth < 2:
            raise CoreError(f'MetadataBoard depth must be >= 2; got {depth}')
        self.depth = int(depth)
        self._md: dict[int, deque[Metadata]] = {}

    def add(self, md: Metadata) -> bool:
        """Keep ``md``; False (and not kept) if older than the newest of its sender."""
        mds = self._md.setdefault(md.agent_id, deque(maxlen=self.depth))
        if mds and md.stamp_ns < mds[-1].stamp_ns:
            return False
        if mds and md.stamp_ns == mds[-1].stamp_ns:
            mds[-1] = md
        else:
            mds.append(md)
        return True

    def newest(self, agent_id: int) -> Metadata | None:
        """The newest metadata of ``agent_id``, or None."""
        mds = self._md.get(agent_id)
        return mds[-1] if mds else None

    def view(self, t_ns: int, exclude: int | None = None) -> dict[int, Metadata]:
        """Per teammate, the latest metadata stamped strictly before ``t_ns``."""
        out: dict[int, Metadata] = {}
        for j, mds in self._md.items():
            if j == exclude:
                continue
            k = bisect.bisect_left(mds, t_ns, key=_stamp) - 1
            if k >= 0:
                out[j] = mds[k]
        return out

    def settled(self, agent_id: int, t_ns: int) -> bool:
        """True if ``view(t_ns)`` of ``agent_id`` can no longer change."""
        newest = self.newest(agent_id)
        return newest is not None and newest.stamp_ns >= t_ns

    def awaited(self, agent_id: int, t_ns: int, max_age_ns: int, running: bool = True) -> bool:
        """True if a step at ``t_ns`` must wait for ``agent_id``'s metadata (start-up rule).

        Its ``view(t_ns)`` may still change (not :meth:`settled`) and it is present:
        heard from within ``max_age_ns`` before ``t_ns``, or never heard from and
        ``running`` (its agent is known to run: discovered, in the ROS agent).
        """
        if self.settled(agent_id, t_ns):
            return False
        newest = self.newest(agent_id)
        if newest is None:
            return bool(running)
        return newest.stamp_ns >= t_ns - max_age_ns

    def drop(self, agent_id: int) -> None:
        """Forget ``agent_id`` (it restarted, or time jumped): awaited again from scratch."""
        self._md.pop(agent_id, None)

    def clear(self) -> None:
        """Forget everything (a time jump: the team starts again)."""
        self._md.clear()

    def __len__(self) -> int:
        """Number of teammates with metadata."""
        return sum(1 for mds in self._md.values() if mds)


@dataclass(frozen=True)
class RelativeMeasurement:
    """A range-bearing measurement of ``target_id`` by the agent at ``stamp_ns``.

    Attributes:
        target_id: robot id or landmark subject id.
        z: [range m, bearing rad].
        R: 2x2 noise covariance [m^2, rad^2].
    """

    target_id: int
    z: NDArray[np.float64]
    R: NDArray[np.float64]


@dataclass(frozen=True)
class MapPoint:
    """A landmark as the filter fuses it: position [m] and its 2x2 covariance [m^2].

    Not to be confused with :class:`dmv_sched.io.utias.Landmark`, the survey record of the
    dataset (x, y and their standard deviations); :func:`landmark_map` turns those into
    map points.
    """

    position: NDArray[np.float64]
    P: NDArray[np.float64]


def landmark_map(survey: Mapping[int, object]) -> dict[int, MapPoint]:
    """The landmark map the filter uses, from surveyed landmarks (the one conversion).

    ``survey`` maps subject id -> a record with ``x``, ``y`` [m] and ``sigma_x``,
    ``sigma_y`` [m] (a :class:`dmv_sched.io.utias.Landmark`, e.g. of a dataset or decoded
    from the ``/landmarks`` message): position [x, y], covariance diag(sigma_x^2, sigma_y^2).
    Both the offline engine and the agent node build their map here.
    """
    return {
        int(lid): MapPoint(
            np.array([float(lm.x), float(lm.y)]),  # type: ignore[attr-defined]
            np.diag([float(lm.sigma_x) ** 2, float(lm.sigma_y) ** 2]),  # type: ignore[attr-defined]
        )
        for lid, lm in survey.items()
    }


@dataclass(frozen=True)
class AgentConfig:
    """Configuration of one agent.

    Attributes:
        robot_id: this robot's id.
        team: ids of every robot of the team (this one included).
        q: measurement budget per step (teammate measurements processed).
        motion_noise: odometry noise model.
        meas_noise: range-bearing noise used when a measurement has no R.
        gate: chi-square (2 dof) innovation gate (:class:`~dmv_sched.core.gating.Gate`);
            None disables gating.
        use_landmarks: fuse landmark measurements (absolute aiding).
        landmarks: the landmark map, subject id -> MapPoint (:func:`landmark_map`).
        history_ns: span of own beliefs kept to answer requests [ns].
        metadata_max_age_ns: teammates whose metadata is older are not candidates.
        late_tolerance_ns: a measurement older than the belief by more is rejected.
        metadata_period_ns: least time between two metadata broadcasts (0: every event).
    """

    robot_id: int
    team: tuple[int, ...]
    q: int = 2
    motion_noise: MotionNoise = field(default_factory=MotionNoise)
    meas_noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    gate: Gate | None = field(default_factory=Gate)
    use_landmarks: bool = False
    landmarks: Mapping[int, MapPoint] = field(default_factory=dict)
    history_ns: int = 20_000_000_000
    metadata_max_age_ns: int = 2_000_000_000
    late_tolerance_ns: int = 200_000_000
    metadata_period_ns: int = 0

    def __post_init__(self) -> None:
        """Validate the fields that can be wrong."""
        if self.robot_id not in self.team:
            raise CoreError(f'robot_id {self.robot_id} is not in team {self.team}')
        if self.q < 1:
            raise CoreError(f'q (max measurements) must be >= 1; got {self.q}')
        if self.history_ns <= 0 or self.metadata_max_age_ns <= 0:
            raise CoreError(
                f'history_ns and metadata_max_age_ns must be > 0; got {self.history_ns}, '
                f'{self.metadata_max_age_ns}'
            )


@dataclass
class StepReport:
    """What one measurement step did, for introspection and accounting.

    Attributes:
        stamp_ns: time of the measurements.
        prior_trace: trace(P_i) before any update of this step.
        candidates: teammate ids that were candidates, in measurement order.
        merits: first ranking's merit per candidate (predicted or true trace(P_i+)),
            None where the scheduler has none.
        chosen: teammate ids applied, in order.
        traces: trace(P_i) after each applied update.
        requested: teammate ids whose beliefs were requested.
        failed: teammate id -> why its belief did not come (timeout, rejected, ...).
        gated: teammate ids whose measurement the innovation gate rejected.
        landmarks_applied: landmark ids fused; landmarks_gated likewise rejected.
        rejected: counts of measurements not even considered, by reason.
        metadata_floats: floats of metadata read (candidates x variant size).
        belief_floats: floats of the belief responses received.
        pre_update: the belief the teammate scheduling started from (after landmarks).
        candidate_objs: the candidates as the scheduler saw them.
        sched_ns: CPU time spent ranking candidates [ns] (the scheduler's cost).
    """

    stamp_ns: int
    prior_trace: float
    candidates: list[int] = field(default_factory=list)
    merits: list[float] | None = None
    chosen: list[int] = field(default_factory=list)
    traces: list[float] = field(default_factory=list)
    requested: list[int] = field(default_factory=list)
    failed: dict[int, str] = field(default_factory=dict)
    gated: list[int] = field(default_factory=list)
    landmarks_applied: list[int] = field(default_factory=list)
    landmarks_gated: list[int] = field(default_factory=list)
    rejected: Counter = field(default_factory=Counter)
    metadata_floats: int = 0
    belief_floats: int = 0
    pre_update: Belief | None = None
    candidate_objs: list[Candidate] = field(default_factory=list)
    sched_ns: int = 0

    @property
    def final_trace(self) -> float:
        """trace(P_i) at the end of the step."""
        return self.traces[-1] if self.traces else self.prior_trace


class AgentCore:
    """A robot's estimator: odometry propagation, belief history, measurement steps."""

    def __init__(self, config: AgentConfig, prior: Belief) -> None:
        """Start from ``prior`` (its stamp is the start time; 0: set by the first event)."""
        self.config = config
        self.counters: Counter = Counter()
        self._reset_state(prior)

    def _reset_state(self, prior: Belief) -> None:
        self._belief = prior
        self._u = (0.0, 0.0)
        self._noise = self.config.motion_noise  # noise of the held readout
        self._last_meta_ns: int | None = None
        self._started = prior.stamp_ns > 0
        # history: stamps and (belief, held readout) after each event, oldest first
        self._hist_t: deque[int] = deque()
        self._hist: deque[tuple[Belief, tuple[float, float], MotionNoise]] = deque()
        if self._started:
            self._remember()

    def reset(self, prior: Belief, reason: str) -> None:
        """Forget everything and restart from ``prior`` (e.g. after a time jump)."""
        self.counters[f'reset_{reason}'] += 1
        self._reset_state(prior)

    # -- state -------------------------------------------------------------------
    @property
    def belief(self) -> Belief:
        """The latest belief."""
        return self._belief

    @property
    def stamp_ns(self) -> int:
        """Time of the latest belief [ns]."""
        return self._belief.stamp_ns

    @property
    def started(self) -> bool:
        """True once the agent has a time reference (prior stamp or first event)."""
        return self._started

    def _remember(self) -> None:
        t = self._belief.stamp_ns
        if self._hist_t and self._hist_t[-1] == t:
            self._hist[-1] = (self._belief, self._u, self._noise)
        else:
            self._hist_t.append(t)
            self._hist.append((self._belief, self._u, self._noise))
        horizon = t - self.config.history_ns
        while len(self._hist_t) > 1 and self._hist_t[1] <= horizon:
            self._hist_t.popleft()
            self._hist.popleft()

    def _start_at(self, t_ns: int) -> None:
        if not self._started:
            b = self._belief
            self._belief = Belief.unchecked(b.x, b.P, int(t_ns))
            self._started = True

    def predict(self, t_ns: int) -> Belief:
        """The belief propagated to ``t_ns`` (>= its stamp) with the held readout; not stored."""
        return propagate_to(self._belief, self._u[0], self._u[1], int(t_ns), self._noise)

    # -- events ------------------------------------------------------------------
    def on_odometry(
        self, t_ns: int, v: float, w: float, noise: MotionNoise | None = None
    ) -> Belief:
        """Propagate to ``t_ns`` with the held readout, then hold (v, w). Returns the belief.

        ``noise`` is the readout's own noise (e.g. from a nav_msgs/Odometry twist
        covariance); None: the configured motion model (``config.motion_noise``).

        Raises CoreError if ``t_ns`` is earlier than the belief (time went backwards):
        the caller decides whether that is a reset.
        """
        if not (math.isfinite(v) and math.isfinite(w)):
            raise CoreError(
                f'robot {self.config.robot_id}: odometry (v={v!r}, w={w!r}) is not finite'
            )
        self._start_at(t_ns)
        if t_ns < self._belief.stamp_ns:
            if self._belief.stamp_ns - t_ns <= self.config.late_tolerance_ns:
                # a readout that arrived after a later measurement step: hold it from now
                self._u = (float(v), float(w))
                self._noise = noise or self.config.motion_noise
                self.counters['late_odometry'] += 1
                return self._belief
            raise CoreError(
                f'robot {self.config.robot_id}: odometry at {t_ns} ns is earlier than the '
                f'belief at {self._belief.stamp_ns} ns (time went backwards)'
            )
        self._belief = self.predict(t_ns)
        self._u = (float(v), float(w))
        self._noise = noise or self.config.motion_noise
        self._remember()
        self.counters['propagations'] += 1
        return self._belief

    def metadata(self, belief: Belief | None = None) -> Metadata:
        """Metadata (both variants' numbers) of ``belief``, default the latest belief."""
        b = self._belief if belief is None else belief
        P = b.P
        return Metadata(
            self.config.robot_id,
            b.stamp_ns,
            b.trace,
            (float(P[0, 0]), float(P[0, 1]), float(P[1, 1])),
        )

    def belief_at(self, t_ns: int) -> Belief | None:
        """Own *prior* belief at ``t_ns`` (bel^-(t) of the seed paper), from the history.

        The latest belief stamped strictly before ``t_ns`` is propagated to ``t_ns`` with
        the readout held then, so the answer does not depend on whether this agent has
        already processed its own measurements at ``t_ns``. None if ``t_ns`` is older
        than the history.
        """
        if not self._hist_t:
            return None
        k = bisect.bisect_left(self._hist_t, t_ns) - 1
        if k < 0:
            if self._hist_t[0] == t_ns:
                return self._hist[0][0]
            return None
        b, (v, w), noise = self._hist[k]
        return propagate_to(b, v, w, int(t_ns), noise)

    def take_metadata(self) -> Metadata | None:
        """Metadata to broadcast after a propagation, or None if within the period of the last."""
        t = self._belief.stamp_ns
        period = self.config.metadata_period_ns
        if self._last_meta_ns is not None and period > 0 and t - self._last_meta_ns < period:
            return None
        self._last_meta_ns = t
        return self.metadata()

    def step_metadata(self, t_ns: int) -> Metadata:
        """Metadata of the prior bel^-(t) at the start of a measurement step (always sent).

        Broadcast before the step waits for anything, it tells teammates stepping at
        the same time that this robot has reached ``t_ns`` (:meth:`MetadataBoard.settled`),
        so robots that measure each other at the same stamp never wait on each other.
        """
        self._start_at(t_ns)
        t = max(int(t_ns), self._belief.stamp_ns)
        self._last_meta_ns = t
        return self.metadata(self.predict(t))

    def begin_step(
        self,
        t_ns: int,
        measurements: Sequence[RelativeMeasurement],
        metadata: Mapping[int, Metadata],
        scheduler: Scheduler,
    ) -> MeasurementStep:
        """Start a measurement step at ``t_ns``; drive it, then call its ``finish()``."""
        return MeasurementStep(self, int(t_ns), measurements, metadata, scheduler)

    def _commit(self, belief: Belief) -> None:
        self._belief = belief
        self._remember()


class MeasurementStep:
    """One measurement step: landmarks, then the scheduled teammate updates.

    Drive it as: while not ``done``, request the belief (at ``stamp_ns``) of each id
    ``take_requests()`` names and ``provide()`` each answer (None with a reason when
    the request failed or the answer was rejected); then ``finish()`` commits the
    updated belief to the agent and returns the :class:`StepReport`. Requests named
    together (SG, optimal, all: every candidate) may be sent concurrently.
    """

    def __init__(
        self,
        core: AgentCore,
        t_ns: int,
        measurements: Sequence[RelativeMeasurement],
        metadata: Mapping[int, Metadata],
        scheduler: Scheduler,
    ) -> None:
        """Propagate to ``t_ns``, fuse landmarks, and set up the candidates."""
        self.core = core
        self.scheduler = scheduler
        cfg = core.config
        core._start_at(t_ns)
        late = core.stamp_ns - t_ns
        self.stamp_ns = max(t_ns, core.stamp_ns)
        own = core.predict(self.stamp_ns)
        self.report = StepReport(self.stamp_ns, own.trace, pre_update=own)
        rep = self.report
        self._own = own
        self._cands: list[Candidate] = []
        self._remaining = 0
        self._beliefs: dict[int, Belief] = {}
        self._pending: list[int] = []
        self._asked: set[int] = set()
        self._ranked_once = False
        self._gate = cfg.gate
        if late > cfg.late_tolerance_ns:
            rep.rejected['too_late'] += len(measurements)
            return
        if late > 0:
            core.counters['late_measurement_steps'] += 1
        # landmarks (absolute aiding): always fused when enabled, not scheduled
        seen: set[int] = set()
        cands: list[Candidate] = []
        for m in measurements:
            if m.target_id in seen:
                rep.rejected['duplicate_target'] += 1
                continue
            seen.add(m.target_id)
            if m.target_id in cfg.landmarks:
                if not cfg.use_landmarks:
                    rep.rejected['landmark_unused'] += 1
                    continue
                lm = cfg.landmarks[m.target_id]
                res = dmv_update(
                    own.x, own.P, lm.position, lm.P, m.z, m.R, gate=self._gate, check=False
                )
                if not res.accepted:
                    rep.landmarks_gated.append(m.target_id)
                    continue
                own = Belief.unchecked(res.x, res.P, self.stamp_ns)
                rep.landmarks_applied.append(m.target_id)
                continue
            if m.target_id == cfg.robot_id:
                rep.rejected['self_measurement'] += 1
                continue
            if m.target_id not in cfg.team:
                rep.rejected['unknown_target'] += 1
                continue
            meta = metadata.get(m.target_id)
            if meta is None:
                rep.rejected['no_metadata'] += 1
                continue
            if self.stamp_ns - meta.stamp_ns > cfg.metadata_max_age_ns:
                rep.rejected['stale_metadata'] += 1
                continue
            pc = None if meta.position_cov is None else np.asarray(meta.position_cov, dtype=float)
            cands.append(Candidate(m.target_id, m.z, m.R, meta.trace, pc))
        if rep.landmarks_applied:
            rep.traces.append(own.trace)
        rep.pre_update = own
        self._own = own
        self._cands = cands
        rep.candidates = [c.target_id for c in cands]
        rep.candidate_objs = list(cands)
        if scheduler.metadata is not None:
            rep.metadata_floats = len(cands) * METADATA_FLOATS[scheduler.metadata]
        self._remaining = scheduler.budget(cfg.q, len(cands))
        self._advance()

    # -- driving -------------------------------------------------------------------
    def take_requests(self) -> list[int]:
        """Teammate ids whose beliefs are needed now and not yet asked for (marks them asked)."""
        new = [j for j in self._pending if j not in self._asked]
        self._asked.update(new)
        return new

    @property
    def done(self) -> bool:
        """True when no more beliefs are needed."""
        return not self._pending

    def provide(self, j: int, belief: Belief | None, reason: str = '', floats: int = 0) -> None:
        """Give the belief of teammate ``j`` (None: the request failed, with ``reason``)."""
        if j not in self._pending:
            self.core.counters['unexpected_belief'] += 1
            return
        self._pending.remove(j)
        if belief is None:
            self.report.failed[j] = reason or 'failed'
            self._cands = [c for c in self._cands if c.target_id != j]
        else:
            self._beliefs[j] = belief
            self.report.belief_floats += floats
            if not self.scheduler.needs_beliefs:
                # j was requested as the best choice: apply it before ranking again
                self._apply(next(c for c in self._cands if c.target_id == j))
        if not self._pending:
            self._advance()

    def _advance(self) -> None:
        """Choose and apply updates until a belief is needed or the step is over."""
        sched = self.scheduler
        rep = self.report
        while self._remaining > 0 and self._cands:
            if sched.needs_beliefs:
                missing = [c.target_id for c in self._cands if c.target_id not in self._beliefs]
                if missing:
                    self._pending = missing
                    rep.requested.extend(j for j in missing if j not in rep.requested)
                    return
            t0 = time.thread_time_ns()
            order, merits = sched.rank(self._own, self._cands, self._beliefs, self._remaining)
            rep.sched_ns += time.thread_time_ns() - t0
            if not self._ranked_once:
                self._ranked_once = True
                rep.merits = None if merits is None else [float(v) for v in merits]
            if not order:
                break
            best = self._cands[order[0]]
            j = best.target_id
            if j not in self._beliefs:
                self._pending = [j]
                if j not in rep.requested:
                    rep.requested.append(j)
                return
            self._apply(best)
        self._pending = []

    def _apply(self, cand: Candidate) -> None:
        j = cand.target_id
        self._cands = [c for c in self._cands if c.target_id != j]
        b = self._beliefs[j]
        own = self._own
        res = dmv_update(own.x, own.P, b.x, b.P, cand.z, cand.R, gate=self._gate, check=False)
        if not res.accepted:
            self.report.gated.append(j)
            return
        self._own = Belief.unchecked(res.x, res.P, self.stamp_ns)
        self._remaining -= 1
        self.report.chosen.append(j)
        self.report.traces.append(self._own.trace)

    def finish(self) -> StepReport:
        """Commit the updated belief to the agent; returns the report."""
        if self._pending:
            raise CoreError(
                f'measurement step at {self.stamp_ns} ns still waits for {self._pending}'
            )
        self.core._commit(self._own)
        c = self.core.counters
        c['measurement_steps'] += 1
        c['updates'] += len(self.report.chosen)
        c['gated'] += len(self.report.gated) + len(self.report.landmarks_gated)
        c['landmark_updates'] += len(self.report.landmarks_applied)
        for k, n in self.report.rejected.items():
            c[f'rejected_{k}'] += n
        for reason in self.report.failed.values():
            c[f'belief_{reason}'] += 1
        return self.report
