"""The ``agent`` executable: one DMV cooperative-localization agent per robot."""

from __future__ import annotations

import sys

from dmv_sched.ros.params import AGENT_PARAMS, format_help, wants_help

SUMMARY = (
    'DMV cooperative-localization agent: propagates odometry, broadcasts trace metadata, '
    'answers GetBelief, schedules teammate measurements (q of m) and publishes pose.'
)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ros2 run dmv_sched agent``."""
    argv = list(sys.argv if argv is None else argv)
    if wants_help(argv):
        print(format_help('agent', SUMMARY, AGENT_PARAMS))
        return 0
    print('ERROR: the agent node is not built yet in this revision', file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main())
