"""Test peer: feeds robot 1 and impersonates a bad robot 3.

Usage: peer_rogue.py MODE [SECONDS] with MODE one of nan_belief, non_pd_belief,
clean (odometry only), flood (odometry plus thousands of bad metadata per second),
good (a well-behaved robot 3: valid metadata and a belief where the measurement puts it).
It publishes robot 1's odometry (50 Hz) and one ground-truth pose, robot 3's
metadata (valid) plus metadata from a foreign id 42 and absurd traces, robot 1's
measurements of robot 3 and of an unknown robot 9 (every 0.5 s), and serves
/robot3/get_belief with a NaN state or a non-PD covariance. Exits by itself.
"""

import math
import sys
import time

import rclpy
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from dmv_sched_interfaces.msg import (
    Belief,
    RelativeMeasurement,
    RelativeMeasurementArray,
    TraceMetadata,
)
from dmv_sched_interfaces.srv import GetBelief

T0 = 1_248_444_175_000_000_000


def stamp(msg_stamp, t_ns):
    msg_stamp.sec, msg_stamp.nanosec = divmod(t_ns, 1_000_000_000)


class Rogue(Node):
    def __init__(self, mode: str) -> None:
        super().__init__('rogue')
        self.mode = mode
        self.odom = self.create_publisher(TwistStamped, '/robot1/odom_input', 100)
        self.gt = self.create_publisher(PoseStamped, '/robot1/ground_truth', 100)
        self.meas = self.create_publisher(RelativeMeasurementArray, '/robot1/measurements', 100)
        best = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.trace = self.create_publisher(TraceMetadata, '/robot3/trace', best)
        self.create_service(GetBelief, '/robot3/get_belief', self.on_get_belief)
        self.flood = self.create_publisher(TraceMetadata, '/robot3/trace', 1000)
        self.k = 0
        self.served = 0

    def t(self) -> int:
        return T0 + self.k * 20_000_000

    def tick(self) -> None:
        t = self.t()
        if self.mode in ('clean', 'flood'):
            self.tick_dead_reckoning(t)
            return
        if self.k == 0:
            gt = PoseStamped()
            stamp(gt.header.stamp, t)
            gt.header.frame_id = 'map'
            gt.pose.orientation.w = 1.0
            self.gt.publish(gt)
        od = TwistStamped()
        stamp(od.header.stamp, t)
        od.twist.linear.x = 0.1
        self.odom.publish(od)
        bad = ((42, 0.01), (3, float('nan')), (3, -1.0), (3, 1e12), (3, 'position_cov'))
        if self.k % 2 and self.mode != 'good':  # a bad one on odd ticks, the valid one on even
            bad_id, bad_trace = bad[(self.k // 2) % len(bad)]
            rogue = TraceMetadata()
            stamp(rogue.header.stamp, t)
            rogue.agent_id = bad_id
            if bad_trace == 'position_cov':  # valid numbers, the other metadata variant
                rogue.trace, rogue.variant, rogue.position_cov = (
                    0.01,
                    'position_cov',
                    [0.01, 0.0, 0.01],
                )
            else:
                rogue.trace, rogue.variant = bad_trace, 'trace'
            self.trace.publish(rogue)
        else:
            md = TraceMetadata()
            stamp(md.header.stamp, t)
            md.header.frame_id = 'map'
            md.agent_id = 3
            md.trace = 0.01
            md.variant = 'trace'
            self.trace.publish(md)
        if self.k % 25 == 10:
            arr = RelativeMeasurementArray()
            stamp(arr.header.stamp, t)
            arr.observer_id = 1
            for target in (3, 9):
                m = RelativeMeasurement()
                m.observer_id = 1
                m.target_id = target
                m.range = 2.0
                m.bearing = 0.3
                arr.measurements.append(m)
            self.meas.publish(arr)
        self.k += 1

    def tick_dead_reckoning(self, t: int) -> None:
        """Robot 1's odometry (deterministic), and in flood mode 100 bad metadata per tick."""
        od = TwistStamped()
        stamp(od.header.stamp, t)
        od.twist.linear.x = 0.2 + 0.1 * ((self.k // 50) % 3)
        od.twist.angular.z = 0.3 * ((self.k // 80) % 2) - 0.1
        self.odom.publish(od)
        if self.mode == 'flood':
            for n in range(100):  # 5,000 per second at 50 Hz ticks
                rogue = TraceMetadata()
                kind = n % 5
                stamp(rogue.header.stamp, t + (10**12 if kind == 4 else 0))  # far future
                rogue.agent_id = 40 + n if kind == 0 else 3
                rogue.trace = (float('nan'), -1.0, 1e12, 0.01, 0.01)[kind] if kind else 0.01
                rogue.variant = 'position_cov' if kind == 3 else 'trace'
                rogue.position_cov = [0.01, 1.0, 0.01] if kind == 3 else []
                self.flood.publish(rogue)
        self.k += 1

    def on_get_belief(self, request, response):
        self.served += 1
        response.success = True
        b = Belief()
        b.agent_id = 3
        b.stamp = request.stamp
        b.form = Belief.FULL
        if self.mode == 'good':  # where robot 1 (0.1 m/s from the origin) sees it at 0.2 s
            b.state = [0.02 + 2.0 * math.cos(0.3), 2.0 * math.sin(0.3), 0.0]
            b.covariance = [0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01]
        elif self.mode == 'nan_belief':
            b.state = [float('nan'), 0.0, 0.0]
            b.covariance = [0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.01]
        else:
            b.state = [2.0, 0.5, 0.0]
            b.covariance = [0.01, 0.5, 0, 0.5, 0.01, 0, 0, 0, 0.01]  # not PD
        response.belief = b
        return response


def main() -> int:
    mode = sys.argv[1]
    seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 6.0
    rclpy.init()
    node = Rogue(mode)
    # wait for the agent to subscribe before sending
    deadline = time.monotonic() + 20
    while node.odom.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(1.0)
    if mode in ('clean', 'flood'):
        # the prior first, well before any odometry, so both runs start alike
        gt = PoseStamped()
        stamp(gt.header.stamp, T0)
        gt.pose.orientation.w = 1.0
        node.gt.publish(gt)
        time.sleep(0.5)
    # a fixed number of 50 Hz ticks (not a wall-clock span): a starved rogue sends late,
    # never fewer, so what the agent receives does not depend on the machine's load
    next_t = time.monotonic()
    for _ in range(int(round(seconds * 50))):
        node.tick()
        next_t += 0.02
        while time.monotonic() < next_t:
            rclpy.spin_once(node, timeout_sec=max(0.0, next_t - time.monotonic()))
    print(f'SERVED {node.served}', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
