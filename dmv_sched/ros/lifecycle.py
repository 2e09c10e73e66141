"""The lifecycle every dmv_sched executable shares: --help, init, run, report, shutdown.

Jazzy's form (``rclpy.init``; run; the node's final report and ``destroy_node`` in
``finally``; ``rclpy.try_shutdown()``), with one change to how a stop is asked for:
rclpy's own SIGINT/SIGTERM handlers shut the context down *from the signal*, while a
callback or the player's loop may still be publishing or building a wait set, which then
dies with ``RCLError: publisher's context is invalid`` (issue 15). Here the signals (SIGINT:
Ctrl-C, ``ros2 launch``'s shutdown; SIGTERM: its escalation, ``kill``) only set a flag
(:class:`StopSignal`); the run loop looks at it between callbacks, stops, the final report
runs and the node is destroyed while the context is still valid, and the process exits 0.
A :class:`~dmv_sched.errors.DmvSchedError` (bad configuration) is printed as
``ERROR: ...`` with exit status 1.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable, Sequence

from dmv_sched.errors import DmvSchedError

#: longest a run loop blocks before it looks at the stop flag again [s]
POLL_S = 0.1


class StopSignal:
    """SIGINT and SIGTERM as a flag: set by the signal, read by the run loops.

    The handler only records the signal (no exception is raised into whatever the main
    thread was doing, no lock is taken), so a stop is never half-way through a callback.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signum: int | None = None
        self.requested = False

    def install(self) -> StopSignal:
        """Take SIGINT and SIGTERM (main thread only; again is a no-op); returns self."""
        for sig in self.SIGNALS:
            if signal.getsignal(sig) != self._on_signal:
                signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, frame) -> None:  # noqa: ARG002 - signal handler signature
        self.signum = signum

    def request(self) -> None:
        """Stop from within (a node that has finished its job, e.g. the evaluator)."""
        self.requested = True

    def __bool__(self) -> bool:
        """True once a stop was asked for."""
        return self.signum is not None or self.requested

    def sleep(self, seconds: float) -> bool:
        """Sleep up to ``seconds``, less if a stop is asked for; True if it was."""
        deadline = time.monotonic() + max(0.0, seconds)
        while not self:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            time.sleep(min(left, 0.05))
        return bool(self)


def ignore_stop_signals() -> None:
    """From here to the process's exit SIGINT and SIGTERM do nothing (the stop is done).

    When the interpreter finalizes it puts the default action back for every signal that
    has a Python handler, so a SIGINT then kills the process (exit -2) after a clean stop.
    Under ``ros2 launch`` that is the common case, not a corner: a terminal's Ctrl-C reaches
    every process of the group, and launch then sends each of them its own SIGINT, which
    lands while a quick node is already exiting. An ignored signal stays ignored through
    finalization. Only for a process that is about to exit (the console scripts).
    """
    for sig in StopSignal.SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


#: the process's stop flag; the console scripts (:mod:`dmv_sched.ros.executables`) install
#: it before anything heavy is imported, so a signal during start-up is a stop as well
STOP = StopSignal()


#: the executors a node can run on (node parameter ``executor``)
EXECUTORS = ('events', 'single_threaded')
#: the default (see README, "Executors"): rclpy's EventsExecutor
DEFAULT_EXECUTOR = 'events'


class NodeExecutor:
    """The executor serving one node, chosen by its ``executor`` parameter.

    ``events``: ``rclpy.experimental.EventsExecutor`` (the middleware's on-new-data
    callbacks, timers in C++; no wait set is rebuilt per callback). It serves what the
    nodes use: subscriptions, timers (steady and ROS clocks), services, clients with
    ``call_async`` and done callbacks; not guard conditions (none here). In the Jazzy
    wheel (rclpy 7.1.6) its ``spin_once()`` and ``spin()`` *without* a timeout run a
    timer once and then block for good (``bench/repro_events_executor.py``): the first try
    of this executor hung every agent after the first tick of its discovery timer, before
    it could announce ``TEAM_READY``.
    So it is always given ``timeout_sec=POLL_S``; one call runs one ready handler (a
    subscription handler takes every sample its event counted) or returns after POLL_S,
    and the stop flag is read in between.

    ``single_threaded``: rclpy's ``SingleThreadedExecutor``; ``spin_once()`` without a
    timeout (a timeout makes rclpy create a timer for every wait) and a steady no-op
    timer that wakes it every ``POLL_S``.
    """

    def __init__(self, node, kind: str | None = None) -> None:
        """An executor of ``kind`` (default: the node's ``executor`` parameter) for ``node``."""
        self.node = node
        self.kind = kind or executor_kind(node)
        self.wake = None
        if self.kind == 'events':
            from rclpy.experimental import EventsExecutor

            self.executor = EventsExecutor(context=node.context)
        else:
            from rclpy.clock import Clock, ClockType
            from rclpy.executors import SingleThreadedExecutor

            self.executor = SingleThreadedExecutor(context=node.context)
            steady = Clock(clock_type=ClockType.STEADY_TIME)
            self.wake = node.create_timer(POLL_S, lambda: None, clock=steady)
        self.executor.add_node(node)

    def spin_once(self) -> None:
        """Run ready callbacks; return within about ``POLL_S`` when there are none."""
        if self.wake is None:
            self.executor.spin_once(timeout_sec=POLL_S)
        else:
            self.executor.spin_once()

    def close(self) -> None:
        """Detach the node and shut the executor down (the node stays usable)."""
        if self.wake is not None:
            self.node.destroy_timer(self.wake)
        self.executor.remove_node(self.node)
        self.executor.shutdown(timeout_sec=0)


def executor_kind(node) -> str:
    """The node's ``executor`` parameter, or :data:`DEFAULT_EXECUTOR` if it has none."""
    if node.has_parameter('executor'):
        return str(node.get_parameter('executor').value)
    return DEFAULT_EXECUTOR


def spin_until_stopped(node, stop: StopSignal) -> None:
    """Serve ``node``'s callbacks until a stop is asked for or the context ends."""
    executor = NodeExecutor(node)
    try:
        while not stop and node.context.ok():
            executor.spin_once()
    finally:
        executor.close()


def run_executable(
    prog: str,
    summary: str,
    params: Sequence,
    make_node: Callable[[], object],
    *,
    run: Callable[[object, StopSignal], None] = spin_until_stopped,
    on_exit: Callable[[object], None] | None = None,
    argv: list[str] | None = None,
) -> int:
    """Run ``make_node()`` with ``run(node, stop)``; ``on_exit(node)`` before it is destroyed."""
    stop = STOP.install()  # before rclpy loads: a signal at any moment is a stop
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    from dmv_sched.ros.params import format_help, wants_help

    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(format_help(prog, summary, params))
        return 0
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = make_node()
        if not stop:
            run(node, stop)
    except DmvSchedError as err:
        print(f'ERROR: {err}', file=sys.stderr)
        code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_exit is not None:
                on_exit(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def rss_mb() -> float | None:
    """Resident memory of this process [MiB] (Linux), for final reports."""
    try:
        with open('/proc/self/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None
