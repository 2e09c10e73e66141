"""The agent's health over a recent window: rates, rejections, stale inputs; injected clock.

Owns the rules of the diagnostics level: what counts is what happened *lately*, not
since start-up (one rejected message must not latch WARN for the rest of a run), and an
input that stopped is a fault with its reason (an agent whose odometry stopped is not
"localizing"). :class:`CounterWindow` turns lifetime counters into counts and rates over
the last ``window_s`` seconds (snapshots, so every counter of the runtime is covered
without touching the places that count); :func:`assess` applies the rules. It must not
know ROS: the node maps :class:`Level` to ``diagnostic_msgs/DiagnosticStatus`` (same
numbers: OK 0, WARN 1, ERROR 2).

Times: the clock returns monotonic seconds (wall).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from enum import IntEnum


class Level(IntEnum):
    """Diagnostics level (the values of diagnostic_msgs/DiagnosticStatus)."""

    OK = 0
    WARN = 1
    ERROR = 2


class CounterWindow:
    """Lifetime counters seen through a sliding window of ``window_s`` seconds.

    :meth:`sample` stores a snapshot of the counters at time ``now``; :meth:`recent`
    returns, for each key, the increase since the newest snapshot at least
    ``window_s`` old (or the oldest one kept, early in a run), and the span it covers.
    Snapshots older than needed are dropped, so memory is bounded by how often it is
    sampled per window.
    """

    def __init__(self, window_s: float) -> None:
        """A window of ``window_s`` [s] (> 0)."""
        if not window_s > 0.0:
            raise ValueError(f'window_s must be > 0 s; got {window_s!r}')
        self.window_s = float(window_s)
        self._snaps: deque[tuple[float, dict[str, int]]] = deque()

    def sample(self, now: float, counters: Mapping[str, int]) -> None:
        """Store the counters as they are at ``now`` [s]."""
        self._snaps.append((float(now), dict(counters)))
        # keep the newest snapshot that is at least window_s old, drop the older ones
        while len(self._snaps) > 1 and self._snaps[1][0] <= now - self.window_s:
            self._snaps.popleft()

    def recent(self, now: float, counters: Mapping[str, int]) -> tuple[dict[str, int], float]:
        """(increase per key since the window's start, the span covered [s]).

        Keys that did not increase are left out. Before any sample the whole lifetime
        counts (span 0).
        """
        if not self._snaps:
            return {k: int(v) for k, v in counters.items() if v}, 0.0
        t0, base = self._snaps[0]
        for t, snap in self._snaps:  # the newest snapshot at least window_s old
            if t <= now - self.window_s:
                t0, base = t, snap
        out = {k: int(v) - int(base.get(k, 0)) for k, v in counters.items()}
        return {k: v for k, v in out.items() if v > 0}, max(0.0, float(now) - t0)


@dataclass(frozen=True)
class HealthInputs:
    """What :func:`assess` judges, at one moment.

    Attributes:
        now: the clock [s].
        started: the clock when the agent started [s].
        initialized: the estimator exists.
        waiting_for: what it waits for to initialize (words), when not initialized.
        last_odometry: clock of the last odometry input [s], None before the first.
        odometry_topic: its topic (for the message).
        last_metadata: per teammate id, clock of its last accepted metadata, or None.
        teammate_names: per teammate id, how to name it (e.g. '/fleet/tb3_1').
        recent: counter increases over the window (:meth:`CounterWindow.recent`).
        window_s: the window [s].
        odom_timeout_s: odometry older than this is an ERROR [s].
        metadata_timeout_s: a teammate without metadata for this long is a WARN [s].
        map_missing_s: the agent fuses landmarks (use_landmarks) and no landmark map has
            arrived after this much input [s, message time] (:class:`~.mapwatch.MapWatch`,
            once its wait is over); None when no map is wanted, it arrived, or it is
            not due yet.
    """

    now: float
    started: float
    initialized: bool
    waiting_for: str
    last_odometry: float | None
    odometry_topic: str
    last_metadata: Mapping[int, float | None]
    teammate_names: Mapping[int, str]
    recent: Mapping[str, int]
    window_s: float
    odom_timeout_s: float
    metadata_timeout_s: float
    map_missing_s: float | None


def assess(h: HealthInputs) -> tuple[Level, str]:
    """The level and the reasons (joined by '; '), worst first; OK 'localizing'."""
    problems: list[tuple[Level, str]] = []
    since_odom = h.now - (h.last_odometry if h.last_odometry is not None else h.started)
    if since_odom > h.odom_timeout_s:
        what = 'no odometry yet' if h.last_odometry is None else 'no odometry'
        problems.append(
            (
                Level.ERROR,
                f'{what} on {h.odometry_topic} for {since_odom:.1f} s (odom_timeout '
                f'{h.odom_timeout_s:g} s): the estimate is not propagated',
            )
        )
    if not h.initialized:
        problems.append((Level.WARN, f'not initialized: waiting for {h.waiting_for}'))
    if h.map_missing_s is not None:
        problems.append(
            (
                Level.WARN,
                f'no landmark map after {h.map_missing_s:.1f} s of input (use_landmarks is '
                'set): landmark sightings are dropped as unknown targets',
            )
        )
    silent = []
    for j, last in sorted(h.last_metadata.items()):
        age = h.now - (last if last is not None else h.started)
        if age > h.metadata_timeout_s:
            name = h.teammate_names.get(j, f'robot {j}')
            silent.append(f'robot {j} ({name}) {"never" if last is None else f"{age:.1f} s"}')
    if silent:
        problems.append((Level.WARN, 'no teammate metadata: ' + ', '.join(silent)))
    rejected = {k: v for k, v in h.recent.items() if 'rejected' in k}
    if rejected:
        detail = ', '.join(f'{k} {v}' for k, v in sorted(rejected.items()))
        n = sum(rejected.values())
        problems.append((Level.WARN, f'{n} rejected in the last {h.window_s:g} s ({detail})'))
    timeouts = h.recent.get('belief_timeouts', 0)
    if timeouts:
        problems.append(
            (Level.WARN, f'{timeouts} belief request timeouts in the last {h.window_s:g} s')
        )
    if not problems:
        return Level.OK, 'localizing'
    problems.sort(key=lambda p: -p[0])
    return problems[0][0], '; '.join(text for _, text in problems)


def rates(recent: Mapping[str, int], span_s: float, keys: Sequence[str]) -> dict[str, float]:
    """Events per second of ``keys`` over ``span_s`` [s] (0 when the span is 0)."""
    return {k: (recent.get(k, 0) / span_s if span_s > 0 else 0.0) for k in keys}
