"""The input reorder buffer: inputs of several topics processed in stamp order.

Owns the order in which one agent processes its inputs (odometry, measurements,
ground truth): a heap by (stamp, kind, arrival), released only once odometry has
reached an input's stamp plus the reorder window (the odometry *watermark*), or all
at once when input has stopped for ``idle_flush_s`` (wall, confirmed at two ticks:
:class:`~dmv_sched.protocol.idle.IdleWatch`). It also owns time-jump detection (an
input much older than the newest of its topic: the bag restarted or looped) and the
change of *epoch* a jump brings:

- A jump seen first on another topic than odometry does not end the epoch at once: the
  topics are separate streams, and on a loaded machine odometry (the busiest) can still
  deliver seconds of the epoch before the jump. That topic's inputs from the jump on are
  *parked*, and the epoch before it goes on being processed until odometry jumps too (or
  input stops: the idle rule; or :data:`PARK_MAX` inputs are parked).
- Then the buffer begins the new epoch: it forgets the inputs of the old one, takes the
  parked ones, and reports the jump (:attr:`Pushed.jumped_from`, :meth:`end_epoch`) to
  the caller, which resets the rest (estimator, metadata board, belief requests).
- Each topic that had not jumped yet is taken to still deliver its backlog from before
  the jump. Its inputs are dropped until its stream steps back (its first input of the
  new epoch is older than its newest one), or, for a topic that delivered no backlog at
  all (a quiet or sparse one), until an input is not later than the threshold after the
  newest input of the new epoch. The rule reads the order of each topic's stream and
  counts messages, not wall time: a backlog, however long or late, cannot leak into the
  new epoch and cause a second reset.

It must not touch the estimator, the metadata board or the belief requests.

Times: stamps are int nanoseconds of message time; the clock returns monotonic
seconds (wall).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, NamedTuple

from dmv_sched.protocol.idle import IdleWatch

#: A monotonic clock [s]: time.monotonic in the node, a fake clock in tests.
Clock = Callable[[], float]

#: Most inputs parked after a jump while odometry still delivers the epoch before it; one
#: more begins the new epoch at once (the depth of the agent's input streams)
PARK_MAX = 20000


class InputKind(IntEnum):
    """What an input is; the value orders inputs of equal stamps (ground truth first)."""

    GROUND_TRUTH = 0
    ODOMETRY = 1
    MEASUREMENTS = 2

    @property
    def label(self) -> str:
        """Human-readable name, for log lines."""
        return self.name.lower().replace('_', ' ')


class Input(NamedTuple):
    """One input released by the buffer."""

    t_ns: int
    kind: InputKind
    payload: Any


@dataclass(frozen=True)
class Pushed:
    """What :meth:`ReorderBuffer.push` did with one input.

    Attributes:
        queued: the input waits in the buffer.
        reason: counter key when not queued (``rejected_zero_stamp``,
            ``dropped_after_time_jump``), else ''.
        jumped_from: the newest stamp of the input's topic when this input began a new
            epoch after a time jump back (the buffer has reset itself and taken the
            inputs parked since the jump; the caller resets the rest), else None.
        late: the input is stamped before inputs already released (it will be
            processed out of order).
        parked: the input belongs to the epoch after a jump that odometry has not shown
            yet; it waits outside the buffer until the epoch before it is done.
        seen_from: this input is the first to show a time jump back: the newest stamp
            of its topic before it (the epoch goes on until odometry jumps too), else None.
    """

    queued: bool
    reason: str = ''
    jumped_from: int | None = None
    late: bool = False
    parked: bool = False
    seen_from: int | None = None


@dataclass
class _Jump:
    """A time jump back seen on some topics but not yet on odometry."""

    from_ns: int  # newest stamp of the topic that showed it first [ns]
    to_ns: int  # the stamp of its input that showed it [ns]
    moved: set[InputKind] = field(default_factory=set)  # topics already past the jump
    parked: list[tuple[int, InputKind, Any]] = field(default_factory=list)  # arrival order


@dataclass
class _Backlog:
    """A topic still delivering inputs from before the jump (after the new epoch began)."""

    newest_ns: int  # its newest stamp: from before the jump, then of its dropped backlog
    dropped: int = 0  # inputs of its backlog dropped so far


class ReorderBuffer:
    """Inputs in stamp order, released by the odometry watermark (see the module docstring).

    Attributes:
        newest_ns: newest stamp pushed (any topic) since the last jump [ns].
        watermark: newest odometry stamp pushed since the last jump [ns].
        processed_ns: newest stamp released since the last jump [ns].
    """

    def __init__(
        self,
        clock: Clock,
        *,
        reorder_ns: int,
        jump_ns: int,
        idle_flush_s: float,
    ) -> None:
        """Hold inputs until odometry is ``reorder_ns`` past them.

        Args:
            clock: monotonic clock [s].
            reorder_ns: margin of the watermark [ns of message time] (>= 0).
            jump_ns: an input this much older than the newest of its topic is a time
                jump back [ns].
            idle_flush_s: with no input for this long [s, wall], confirmed at the next
                check, :meth:`idle` is true.
        """
        self.clock = clock
        self.reorder_ns = int(reorder_ns)
        self.jump_ns = int(jump_ns)
        self._queue: list[tuple[int, int, int, Any]] = []
        self._seq = itertools.count()
        self._stream_newest: dict[InputKind, int] = {}
        self._pending: dict[InputKind, _Backlog] = {}  # topics still before the last jump
        self._jump: _Jump | None = None  # a jump seen, the epoch before it not done yet
        self.newest_ns = 0
        self.watermark = 0
        self.processed_ns = 0
        #: when input last arrived, and whether it has stopped (the idle flush's rule)
        self.watch = IdleWatch(float(idle_flush_s), clock())

    def push(self, t_ns: int, kind: InputKind, payload: Any) -> Pushed:
        """Queue (or park) one input; detect a time jump back on its topic (:class:`Pushed`)."""
        if t_ns <= 0:
            return Pushed(False, 'rejected_zero_stamp')
        now = self.clock()
        backlog = self._pending.get(kind)
        if backlog is not None:
            if self._before_jump(t_ns, backlog):
                backlog.newest_ns = max(backlog.newest_ns, t_ns)
                backlog.dropped += 1
                return Pushed(False, 'dropped_after_time_jump')
            del self._pending[kind]  # its first input of the new epoch
        jump = self._jump
        if jump is not None and kind in jump.moved:
            return self._park(t_ns, kind, payload, now)
        newest = self._stream_newest.get(kind)
        if newest is None or t_ns >= newest - self.jump_ns:
            self.watch.heard(now)
            return Pushed(True, late=self._queue_input(t_ns, kind, payload))
        # a time jump back on this topic
        seen = None
        if jump is None:
            seen = newest
            jump = self._jump = _Jump(newest, t_ns)
        jump.moved.add(kind)
        if kind != InputKind.ODOMETRY and InputKind.ODOMETRY in self._stream_newest:
            return dataclasses.replace(self._park(t_ns, kind, payload, now), seen_from=seen)
        # odometry has jumped (or there is none to wait for): the new epoch begins
        jump.parked.append((t_ns, kind, payload))
        self.watch.heard(now)
        self._begin_epoch()
        return Pushed(True, jumped_from=newest)

    def _park(self, t_ns: int, kind: InputKind, payload: Any, now: float) -> Pushed:
        """Keep an input of the epoch after the jump until odometry jumps too."""
        jump = self._jump
        jump.parked.append((t_ns, kind, payload))
        self.watch.heard(now)
        if len(jump.parked) > PARK_MAX:
            self._begin_epoch()  # the epoch before the jump takes too long: leave it
            return Pushed(True, jumped_from=jump.from_ns)
        return Pushed(True, parked=True)

    def _before_jump(self, t_ns: int, backlog: _Backlog) -> bool:
        """True if an input of a pending topic belongs to the epoch before the last jump.

        Its stream steps back: the new epoch. Otherwise it continues the old stream: old
        if that topic has delivered backlog already (its new epoch begins with a step
        back), or if it is stamped more than the threshold after the newest input of the
        new epoch.
        """
        if t_ns < backlog.newest_ns:
            return False
        return backlog.dropped > 0 or t_ns > self.newest_ns + self.jump_ns

    def _queue_input(self, t_ns: int, kind: InputKind, payload: Any) -> bool:
        """Put one input of the current epoch in the heap; True if it is late."""
        self._stream_newest[kind] = max(self._stream_newest.get(kind, 0), t_ns)
        if kind == InputKind.ODOMETRY:
            self.watermark = max(self.watermark, t_ns)
        late = t_ns < self.processed_ns
        self.newest_ns = max(self.newest_ns, t_ns)
        heapq.heappush(self._queue, (t_ns, int(kind), next(self._seq), payload))
        return late

    def _begin_epoch(self) -> None:
        """Forget the epoch before the jump; take the parked inputs; the others pend."""
        jump = self._jump
        self._jump = None
        self._pending = {
            k: _Backlog(n) for k, n in self._stream_newest.items() if k not in jump.moved
        }
        self._queue.clear()
        self._stream_newest.clear()
        self.newest_ns = self.watermark = self.processed_ns = 0
        for t_ns, kind, payload in jump.parked:
            self._queue_input(t_ns, kind, payload)

    def end_epoch(self) -> tuple[int, int] | None:
        """Begin the new epoch now (input stopped before odometry jumped); the jump, or None.

        Returns (newest stamp before it, first stamp after it) of the topic that showed
        the jump; None if no jump waits.
        """
        jump = self._jump
        if jump is None:
            return None
        self._begin_epoch()
        return jump.from_ns, jump.to_ns

    def move(self, kind: InputKind) -> None:
        """While a jump waits: every later input of ``kind`` belongs to the epoch after it.

        For a topic the caller subscribes to again because of the jump: a fresh
        subscription delivers no backlog, and its stream need not step back.
        """
        if self._jump is not None:
            self._jump.moved.add(kind)

    @property
    def jump_waiting(self) -> bool:
        """A jump was seen and the epoch before it is still being processed."""
        return self._jump is not None

    @property
    def parked(self) -> int:
        """Inputs of the epoch after a waiting jump, held outside the buffer."""
        return 0 if self._jump is None else len(self._jump.parked)

    def holds(self, kind: InputKind, from_ns: int) -> bool:
        """True if an input of ``kind`` stamped at or after ``from_ns`` waits in the buffer."""
        return any(k == kind and t >= from_ns for t, k, _, _ in self._queue)

    def pop_due(self, flush: bool = False) -> Input | None:
        """The oldest input odometry has passed (any oldest one with ``flush``), or None.

        An input at t is due once ``watermark - reorder_ns >= t``: one topic's messages
        arrive in order, but a newer measurement may be taken before an odometry
        backlog.
        """
        if not self._queue:
            return None
        t, kind, _, payload = self._queue[0]
        if not flush and t > self.watermark - self.reorder_ns:
            return None
        heapq.heappop(self._queue)
        self.processed_ns = max(self.processed_ns, t)
        return Input(t, InputKind(kind), payload)

    def waiting_before(self, t_ns: int) -> bool:
        """True if an input stamped before ``t_ns`` waits in the buffer."""
        return bool(self._queue) and self._queue[0][0] < t_ns

    def idle(self, now: float) -> bool:
        """Check once per tick: True if inputs wait (or are parked) and input has stopped.

        Input has stopped when none arrived for longer than ``idle_flush_s`` at this check
        and at the one before (:class:`~dmv_sched.protocol.idle.IdleWatch`): a process
        that was not scheduled for a while takes its backlog before it flushes.
        """
        stopped = self.watch.idle(now)
        return stopped and (bool(self._queue) or self._jump is not None)

    def __len__(self) -> int:
        """Number of inputs waiting."""
        return len(self._queue)
