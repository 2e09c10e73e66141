"""The ``bag_player`` executable: replays a rosbag2 bag as ROS 2 topics.

Every record is published on its topic at its bag time scaled by ``rate``, as
the stored serialized (CDR) bytes: nothing is decoded on the hot path. /clock
carries bag time so nodes can run with ``use_sim_time``. The player exits when
the bag (or the requested window, ``loops`` times) has been played.

Topic names are played relative to the player's namespace (``/robot1/odom_input`` of the
bag is ``robot1/odom_input``; ``/clock`` stays absolute), so a namespace pushed by a parent
launch moves the whole team. Before playing it waits (``wait_timeout`` at most) until every
played topic has ``wait_subscribers`` readers and, with ``wait_ready``, until the agent of
every robot in the bag has announced on ``robotN/ready`` (transient local) that it sees all
its teammates, and until ``replay_end`` has ``wait_end_subscribers`` readers (the evaluator,
which reads the whole replay and reports after its end: started by hand beside the player it
can come up later, and then it missed the replay). The node spins while it plays (an
executor thread), so its parameter services answer during a replay, and so do ``~/pause``
and ``~/resume`` (std_srvs/Trigger, as rosbag2's player has). At the end it publishes
``replay_end`` (latched; the bag time of its last record), which the evaluator waits for.
SIGINT/SIGTERM stop it between two records: it stops publishing, then the context goes
away (exit 0).

Transient-local topics (the landmark map, recorded once at the bag's first stamp) are
state, not a stream: with ``start_offset`` > 0 the player first publishes, for each of them,
the latest record stamped before the window's start (once, before it waits for the team),
so a window that starts later still carries the map; the summary names what it latched.

Usage::

    ros2 run dmv_sched bag_player --ros-args -p bag:=/path/to/bag -p rate:=5.0
"""

from __future__ import annotations

import importlib
import json
import re
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from rclpy.qos import DurabilityPolicy
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from dmv_sched.errors import DmvSchedError
from dmv_sched.ros import convert
from dmv_sched.ros.declare import StartupParameterNode
from dmv_sched.ros.lifecycle import NodeExecutor, StopSignal, run_executable
from dmv_sched.ros.params import PLAYER_PARAMS, ParameterError
from dmv_sched.ros.qos import CLOCK_QOS, LATCHED_QOS, STREAM_QOS, qos_from_bag

SUMMARY = 'Replays a rosbag2 bag (MCAP or sqlite3) as ROS 2 topics with /clock, at a given rate.'


#: a record due within this much wall time is published without sleeping [s]
SLEEP_GRAIN_S = 0.002


class PlayerError(DmvSchedError):
    """The bag cannot be played (missing, unreadable, or a type that cannot be published)."""


def message_class(msgtype: str, topic: str):
    """The Python class of ``pkg/msg/Type``; PlayerError naming topic and type if absent."""
    parts = msgtype.split('/')
    if len(parts) != 3:
        raise PlayerError(
            f'topic {topic!r}: message type {msgtype!r} is not of the form pkg/msg/Type'
        )
    pkg, kind, name = parts
    try:
        return getattr(importlib.import_module(f'{pkg}.{kind}'), name)
    except (ImportError, AttributeError) as err:
        raise PlayerError(
            f'topic {topic!r}: message type {msgtype!r} is unknown here ({err}); build and '
            f'source the package that defines it, or leave the topic out with -p topics:=[...]'
        ) from err


class BagPlayer(StartupParameterNode):
    """Publishes a bag's records on their topics at scaled bag time."""

    def __init__(self) -> None:
        super().__init__('bag_player')
        values = self.declare_startup_parameters(PLAYER_PARAMS)  # read-only, typed, validated
        self.params = values
        path = Path(values['bag'])
        if not values['bag']:
            raise ParameterError('bag_player: parameter bag is empty; pass -p bag:=/path/to/bag')
        if not (path / 'metadata.yaml').is_file():
            raise PlayerError(f'bag_player: {path} is not a rosbag2 bag (no metadata.yaml there)')
        try:
            self.reader = Reader(path)
            self.reader.open()
        except Exception as err:  # rosbags raises several types; translate at the boundary
            raise PlayerError(f'bag_player: cannot open bag {path}: {err}') from err
        wanted = {t for t in values['topics'] if t}
        self.connections = [c for c in self.reader.connections if not wanted or c.topic in wanted]
        missing = wanted - {c.topic for c in self.connections}
        if missing:
            raise PlayerError(f'bag_player: topics {sorted(missing)} are not in {path}')
        self.pubs = {}
        self.latched_topics: set[str] = set()  # transient local: state, not a stream
        self.robots: set[int] = set()
        for conn in self.connections:
            cls = message_class(conn.msgtype, conn.topic)
            offered = getattr(conn.ext, 'offered_qos_profiles', [])
            qos = qos_from_bag(offered, default=STREAM_QOS)
            if conn.topic == '/landmarks':
                qos = qos_from_bag(offered, default=LATCHED_QOS)
            if conn.topic not in self.pubs:
                self.pubs[conn.topic] = self.create_publisher(cls, relative(conn.topic), qos)
                if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
                    self.latched_topics.add(conn.topic)
            m = re.match(r'/?robot(\d+)/', conn.topic)
            if m:
                self.robots.add(int(m.group(1)))
        self.ready: set[int] = set()
        if values['wait_ready']:
            for r in sorted(self.robots):
                self.create_subscription(
                    Bool, f'robot{r}/ready', lambda msg, r=r: self._on_ready(r, msg), LATCHED_QOS
                )
        self.clock_pub = (
            self.create_publisher(Clock, '/clock', CLOCK_QOS) if values['publish_clock'] else None
        )
        self.counts: Counter[str] = Counter()
        self.latched: dict[str, int] = {}  # topic -> stamp of the record latched before start
        # latched: the evaluator finishes once the replay has ended and the agents are quiet
        self.end_pub = self.create_publisher(Time, 'replay_end', LATCHED_QOS)
        self.last_ns = 0
        # like rosbag2's player: ~/pause and ~/resume (served by the executor thread)
        self.paused = False
        self.paused_s = 0.0
        self.create_service(Trigger, '~/pause', self._on_pause)
        self.create_service(Trigger, '~/resume', self._on_resume)

    def _on_pause(self, _request, response):
        response.success, response.message = True, 'was paused' if self.paused else 'paused'
        self.paused = True
        return response

    def _on_resume(self, _request, response):
        response.success, response.message = True, 'resumed' if self.paused else 'was playing'
        self.paused = False
        return response

    def _hold(self, stop: StopSignal) -> float:
        """While paused (and not stopped), wait; the wall time held [s]."""
        if not self.paused:
            return 0.0
        t0 = time.monotonic()
        self.get_logger().info('paused')
        while self.paused and not stop:
            stop.sleep(0.05)
        held = time.monotonic() - t0
        self.paused_s += held
        self.get_logger().info(f'resumed after {held:.1f} s')
        return held

    def _on_ready(self, robot: int, msg: Bool) -> None:
        if msg.data:
            self.ready.add(robot)

    def _missing(self) -> list[str]:
        """What the replay still waits for (empty: play)."""
        need = self.params['wait_subscribers']
        out = [t for t, p in self.pubs.items() if need > 0 and p.get_subscription_count() < need]
        if self.params['wait_ready']:
            out += [f'robot{r}/ready' for r in sorted(self.robots - self.ready)]
        need_end = self.params['wait_end_subscribers']
        if need_end > 0 and self.end_pub.get_subscription_count() < need_end:
            out.append(f'{need_end} subscriber(s) of replay_end (the evaluator)')
        return out

    def wait_for_team(self, stop: StopSignal) -> bool:
        """Wait for the readers and the agents' ready announcements; False if stopped."""
        deadline = time.monotonic() + self.params['wait_timeout']
        next_note = time.monotonic() + 5.0
        missing = self._missing()
        while missing and time.monotonic() < deadline:
            if stop.sleep(0.05):
                return False
            missing = self._missing()
            if missing and time.monotonic() >= next_note:
                next_note += 5.0
                self.get_logger().info(
                    f'waiting for {_brief(missing)} (at most {self.params["wait_timeout"]} s; '
                    '-p wait_ready:=false / wait_subscribers:=0 / wait_end_subscribers:=0 '
                    'play without)'
                )
        if missing:
            self.get_logger().warning(
                f'playing without {_brief(missing)} after {self.params["wait_timeout"]} s'
            )
        return not stop

    def _publish_clock(self, t_ns: int) -> None:
        if self.clock_pub is not None:
            # as CDR bytes: building a Clock message object for each tick was 15 % of the
            # player's CPU at 1x
            self.clock_pub.publish(convert.clock_cdr(t_ns))

    def play(self, stop: StopSignal) -> dict:
        """Play the bag ``loops`` times (until ``stop``); a summary (counts, wall time, rates)."""
        start_ns = self.reader.start_time + int(round(self.params['start_offset'] * 1e9))
        stop_ns = self.reader.end_time + 1
        if self.params['duration'] > 0:
            stop_ns = min(stop_ns, start_ns + int(round(self.params['duration'] * 1e9)))
        rate = float(self.params['rate'])
        tick_ns = int(1e9 / self.params['clock_rate'])
        wall0 = time.monotonic()
        lag_max = 0.0
        self.latch_before(start_ns)
        if not self.wait_for_team(stop) or stop.sleep(self.params['start_delay']):
            return self._summary(wall0, lag_max, stopped=True)
        print('PLAYING', flush=True)  # the team runner times fault injection from here
        wall0 = time.monotonic()
        for _ in range(self.params['loops']):
            loop_wall0 = time.monotonic()
            next_tick = start_ns
            self._publish_clock(start_ns)
            for conn, t_ns, raw in self.reader.messages(
                connections=self.connections, start=start_ns, stop=stop_ns
            ):
                if stop or not rclpy.ok():
                    return self._summary(wall0, lag_max, stopped=True)
                loop_wall0 += self._hold(stop)  # the schedule moves by the pause
                # /clock ticks up to this record's time, each at its own wall time
                while next_tick <= t_ns:
                    self._sleep_until(loop_wall0 + (next_tick - start_ns) / 1e9 / rate, stop)
                    if stop:
                        return self._summary(wall0, lag_max, stopped=True)
                    self._publish_clock(next_tick)
                    next_tick += tick_ns
                lag = self._sleep_until(loop_wall0 + (t_ns - start_ns) / 1e9 / rate, stop)
                if stop:
                    return self._summary(wall0, lag_max, stopped=True)
                lag_max = max(lag_max, lag)
                self.pubs[conn.topic].publish(raw)
                self.counts[conn.topic] += 1
                self.last_ns = t_ns
        end = Time()
        end.sec, end.nanosec = divmod(int(self.last_ns), 1_000_000_000)
        self.end_pub.publish(end)
        return self._summary(wall0, lag_max)

    def latch_before(self, start_ns: int) -> dict[str, int]:
        """Publish each transient-local topic's latest record stamped before ``start_ns``.

        A window that starts after a latched record (the landmark map is recorded once, at
        the bag's first stamp) would otherwise never carry it. Records at or after
        ``start_ns`` are played in the window as usual. Returns topic -> stamp published.
        """
        conns = [c for c in self.connections if c.topic in self.latched_topics]
        if not conns or start_ns <= self.reader.start_time:
            return {}
        last: dict[str, tuple[int, bytes]] = {}
        for conn, t_ns, raw in self.reader.messages(connections=conns, stop=start_ns):
            last[conn.topic] = (t_ns, raw)  # time order: the latest wins
        for topic, (t_ns, raw) in sorted(last.items()):
            self.pubs[topic].publish(raw)
            self.latched[topic] = t_ns
            self.get_logger().info(
                f'{topic}: latched its record of {t_ns * 1e-9:.3f} s (before the start '
                f'{start_ns * 1e-9:.3f} s; transient local, so late joiners get it too)'
            )
        return dict(self.latched)

    @staticmethod
    def _sleep_until(target: float, stop: StopSignal) -> float:
        """Sleep until monotonic ``target`` (or a stop); how late we already were [s].

        A record due within ``SLEEP_GRAIN_S`` goes out at once: one wake-up serves the
        records of a few ms (at 1x a wake-up per record was a quarter of the player's CPU).
        """
        now = time.monotonic()
        if now >= target:
            return now - target
        if target - now > SLEEP_GRAIN_S:
            stop.sleep(target - now)
        return 0.0

    def drain(self, stop: StopSignal) -> float:
        """Stay up until every reliable reader has all the records; returns the wait [s].

        At most ``drain_time``. A reader that fell behind (the evaluator reading five robots'
        ground truth of a fast replay on a loaded machine) still has records to get from the
        writers' histories; what it has not acknowledged when the player goes is lost.
        """
        from rclpy.duration import Duration

        t0 = time.monotonic()
        pending = list(self.pubs.values())
        while pending and not stop and time.monotonic() - t0 < self.params['drain_time']:
            pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.1))]
        return round(time.monotonic() - t0, 3)

    def _summary(self, wall0: float, lag_max: float, stopped: bool = False) -> dict:
        wall = time.monotonic() - wall0
        total = sum(self.counts.values())
        return {
            'stopped': stopped,
            'paused_s': round(self.paused_s, 3),
            'messages': total,
            'per_topic': dict(sorted(self.counts.items())),
            'wall_s': round(wall, 3),
            'messages_per_s': round(total / wall, 1) if wall > 0 else 0.0,
            'max_lag_s': round(lag_max, 4),
            'latched_before_start': dict(sorted(self.latched.items())),
        }


def relative(topic: str) -> str:
    """A bag topic's name in the player's namespace (``/clock`` stays absolute)."""
    return topic if topic == '/clock' else topic.lstrip('/')


def _brief(names: list[str]) -> str:
    return ', '.join(names[:6]) + (f' and {len(names) - 6} more' if len(names) > 6 else '')


def _play(node: BagPlayer, stop: StopSignal) -> None:
    """Play while an executor thread serves the node; let readers drain; print the summary."""
    executor = NodeExecutor(node)
    done = threading.Event()

    def serve() -> None:
        while not done.is_set() and node.context.ok():
            executor.spin_once()

    thread = threading.Thread(target=serve, name='bag_player_executor', daemon=True)
    thread.start()
    try:
        summary = node.play(stop)
        if not summary['stopped']:
            summary['drain_s'] = node.drain(stop)
    finally:
        done.set()
        thread.join()
        executor.close()
    node.get_logger().info(('stopped: ' if summary['stopped'] else 'done: ') + json.dumps(summary))
    print(json.dumps({'bag_player': summary}), flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dmv_sched bag_player``."""
    return run_executable(
        'bag_player',
        SUMMARY,
        PLAYER_PARAMS,
        BagPlayer,
        run=_play,
        on_exit=lambda node: node.reader.close(),
        argv=argv,
    )


if __name__ == '__main__':
    sys.exit(main())
