"""Why the first EventsExecutor try stalled before TEAM_READY: its spin without a timeout.

One node with a 50 Hz timer, spun for 1 s by ``rclpy.experimental.EventsExecutor`` in a
thread, in a child process per variant (killed after ``--limit`` s if it hangs). Prints how
many timer callbacks ran and how often the spin call returned. With rclpy 7.1.6 (the Jazzy
wheel) ``spin_once(timeout_sec=0.1)`` runs ~50 callbacks (39 at load 12); ``spin_once()``
and ``spin()`` without a timeout run the timer once and then block for good (the next
untimed call never returns), so an agent whose discovery timer found its teammates not yet
there at its first tick never announces TEAM_READY.
``dmv_sched.ros.lifecycle.NodeExecutor`` therefore always passes a timeout.

    .venv/bin/python bench/repro_events_executor.py
"""

import argparse
import subprocess
import sys

CHILD = r"""
import os, sys, threading, time
import rclpy
from rclpy.experimental import EventsExecutor

rclpy.init()
node = rclpy.create_node('repro_events_executor')
n = {'callbacks': 0, 'returns': 0}
node.create_timer(0.02, lambda: n.__setitem__('callbacks', n['callbacks'] + 1))
ex = EventsExecutor(context=node.context)
ex.add_node(node)
variant = sys.argv[1]


def spin():
    while True:
        if variant == 'spin_once(timeout_sec=0.1)':
            ex.spin_once(timeout_sec=0.1)
        elif variant == 'spin_once()':
            ex.spin_once()
        else:
            ex.spin()
        n['returns'] += 1


threading.Thread(target=spin, daemon=True).start()
time.sleep(1.0)
print(f"{variant:28s} timer callbacks in 1 s: {n['callbacks']:3d}, spin returned "
      f"{n['returns']} times", flush=True)
os._exit(0)
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--limit', type=float, default=60.0, help='kill a child after this [s]')
    args = ap.parse_args()
    for variant in ('spin_once(timeout_sec=0.1)', 'spin_once()', 'spin()'):
        try:
            res = subprocess.run(
                [sys.executable, '-c', CHILD, variant],
                capture_output=True,
                text=True,
                timeout=args.limit,
            )
            print(res.stdout.strip() or f'{variant:28s} no output: {res.stderr[-300:]}')
        except subprocess.TimeoutExpired:
            print(f'{variant:28s} hung: no output within {args.limit:g} s (killed)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
