"""Reproducer: a fast reliable writer, a slow reader, both with the project's STREAM_QOS.

Two processes (as in a team run: the bag player and the evaluator): the reader subscribes
to /repro_gt (geometry_msgs/PoseStamped) with STREAM_QOS and spends ``--delay-ms`` per
sample; the writer publishes ``--count`` samples at ``--rate`` per second with the QoS the
player uses (``qos_from_bag`` without offered profiles, i.e. STREAM_QOS). The reader stops
after 3 s without a sample and prints one JSON line {"sent", "received", "first", "last"}.

Usage: bench/repro_stream_loss.py [--count N] [--rate HZ] [--delay-ms MS] [--qos NAME]
(``--qos`` names a profile of dmv_sched.ros.qos; ``--raw`` reads CDR bytes; ``--linger S``:
the writer stays up until every sample is acknowledged, at most S; ``--hold``: the reader
reads only after the writer has gone, so it counts what its history kept).
Set ROS_DOMAIN_ID; the project's Fast DDS profile is used as a team run uses it.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time


def _qos(name: str):
    from dmv_sched.ros import qos

    return getattr(qos, name)


def reader(args) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped

    rclpy.init()
    node = rclpy.create_node('repro_reader')
    seen: list[int] = []

    def cb(msg) -> None:
        seen.append(1)
        if args.delay_ms:
            end = time.perf_counter() + args.delay_ms * 1e-3
            while time.perf_counter() < end:  # busy: CPU per sample, like a callback
                pass

    node.create_subscription(PoseStamped, '/repro_gt', cb, _qos(args.qos), raw=args.raw)
    print('READY', flush=True)
    if args.hold:  # read nothing until told (the writer has gone): what the reader kept
        sys.stdin.readline()
    last = time.monotonic() + 30.0
    n = 0
    while time.monotonic() - last < 3.0:
        rclpy.spin_once(node, timeout_sec=0.05)
        if len(seen) != n:
            n, last = len(seen), time.monotonic()
    print(json.dumps({'received': len(seen)}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def writer(args) -> int:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message

    from dmv_sched.ros.qos import qos_from_bag

    rclpy.init()
    node = rclpy.create_node('repro_writer')
    pub = node.create_publisher(PoseStamped, '/repro_gt', qos_from_bag([]))
    deadline = time.monotonic() + 10.0
    while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    msg = PoseStamped()
    t0 = time.perf_counter()
    for i in range(args.count):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(i, 1000)
        pub.publish(serialize_message(msg))  # raw, as the player publishes bag records
        wait = t0 + (i + 1) / args.rate - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
    # keep the writer (and its history) alive until the reader has acknowledged everything
    acked = pub.wait_for_all_acked(Duration(seconds=args.linger))
    print(json.dumps({'acked': bool(acked), 'publish_s': time.perf_counter() - t0}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def run(count, rate, delay_ms, qos='STREAM_QOS', raw=False, linger=60.0, hold=False) -> dict:
    """Start reader and writer; return {"sent", "received"}."""
    me = [sys.executable, __file__, '--count', str(count), '--rate', str(rate)]
    me += ['--delay-ms', str(delay_ms), '--qos', qos, '--linger', str(linger)]
    me += (['--raw'] if raw else []) + (['--hold'] if hold else [])
    from dmv_sched.ros.team.install import ros_env

    env = ros_env()
    rd = subprocess.Popen(
        [*me, '--role', 'reader'], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        assert rd.stdout.readline().strip() == 'READY'
        wr = subprocess.Popen([*me, '--role', 'writer'], env=env)
        if hold:
            wr.wait(timeout=60)
            rd.stdin.write('GO\n')
            rd.stdin.flush()
        out = rd.stdout.readline()
        wr.wait(timeout=60)
        rd.wait(timeout=60)
    finally:
        for p in (rd,):
            if p.poll() is None:
                p.kill()
    return {'sent': count, **json.loads(out)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--count', type=int, default=3000)
    ap.add_argument('--rate', type=float, default=2000.0)
    ap.add_argument('--delay-ms', type=float, default=1.0)
    ap.add_argument('--qos', default='STREAM_QOS')
    ap.add_argument('--raw', action='store_true')
    ap.add_argument('--hold', action='store_true', help='reader reads only after the writer left')
    ap.add_argument('--linger', type=float, default=60.0, help='writer waits this for acks [s]')
    ap.add_argument('--role', choices=('driver', 'reader', 'writer'), default='driver')
    args = ap.parse_args()
    if args.role == 'reader':
        return reader(args)
    if args.role == 'writer':
        return writer(args)
    a = args
    print(json.dumps(run(a.count, a.rate, a.delay_ms, a.qos, a.raw, a.linger, a.hold)))
    return 0


if __name__ == '__main__':
    sys.exit(main())
