"""The console scripts of the nodes (``ros2 run dmv_sched agent|bag_player|evaluator``).

Each first takes SIGINT and SIGTERM (:data:`dmv_sched.ros.lifecycle.STOP`), then imports its
node module: loading rclpy, numpy and onnxruntime takes a second or two, and a Ctrl-C or a
launch shutdown in that time must be a clean stop (exit 0), not a ``KeyboardInterrupt``
traceback from an import. On the way out, once the node is destroyed, they ignore both
(:func:`dmv_sched.ros.lifecycle.ignore_stop_signals`): a second SIGINT (launch sends one
after the terminal's) during the interpreter's finalization killed a node that had
stopped cleanly (exit -2).
"""

from __future__ import annotations

from collections.abc import Callable

from dmv_sched.ros.lifecycle import STOP, ignore_stop_signals


def _run(load: Callable[[], Callable[[], int]]) -> int:
    """Take the stop signals, import the node module (``load``), run it, then ignore them."""
    STOP.install()
    try:
        return load()()
    finally:
        ignore_stop_signals()


def agent() -> int:
    """``ros2 run dmv_sched agent``."""

    def load():
        from dmv_sched.ros.agent_node import main

        return main

    return _run(load)


def bag_player() -> int:
    """``ros2 run dmv_sched bag_player``."""

    def load():
        from dmv_sched.ros.bag_player_node import main

        return main

    return _run(load)


def evaluator() -> int:
    """``ros2 run dmv_sched evaluator``."""

    def load():
        from dmv_sched.ros.evaluator_node import main

        return main

    return _run(load)
