"""The team runner (``dmv-sched team``, ``dmv-sched demo``): the system as separate processes.

One module per job: :mod:`.install` (install layout, environment), :mod:`.scenario` (the
default bag), :mod:`.settings` (the options as one team-settings object, rendered as
agent parameters), :mod:`.supervise` (processes), :mod:`.faults` (kill/restart), :mod:`.report`
(the typed result, report scraping, the offline comparison) and :mod:`.runner` (the order
of a run). It drives ROS executables as processes and imports nothing of rclpy; the
network test bed it may use lives apart in :mod:`dmv_sched.ros.testbed`.
"""

#: The wall-time waits of a replay (``dmv-sched team``'s and the launch file's defaults):
#: longer than a robot's (config/agent.yaml: metadata_wait 0.5, belief_wait 0.3,
#: belief_timeout 1.0) because a replay runs faster than real time on a shared machine, and
#: a teammate that lags is a teammate to wait for (a dead one stops being a candidate after
#: metadata_max_age of message time). Measured at load 11 on 2 cores, 5x: with the robot's
#: 0.5 s metadata wait, 1-4 steps per agent went ahead without a teammate's metadata and
#: 3.3% of the decisions differed. One table, so launch and team wait alike.
REPLAY_WAITS = {'belief_timeout': 4.0, 'belief_wait': 2.0, 'metadata_wait': 3.0}

#: A robot's reorder window (config/agent.yaml: 0.1 s) tolerates 100 ms of delivery skew
#: between its topics. It is message time: a replay at rate r compresses it to 100 / r ms of
#: wall time, less than DDS takes to repair the first samples of a stream while every
#: process starts at once. So a replay's agents get 500 ms of wall time, rate x 0.5 s of
#: message time (a replay's outputs are not urgent). Measured 2026-12-20 at 20x (60 s,
#: sg / dnn): with the robot's 0.1 s, 20 measurements of the first second arrived up to
#: 1.3 s of message time after later odometry had been processed (96.0% identical
#: decisions); with 100 ms of wall time, up to 10 s late (80.7-96.3%); with 500 ms none
#: (dnn 100.0% and 99.7%, sg 98.7%).
REORDER_WALL_S = 0.5


def replay_reorder_window(rate: float) -> float:
    """The agents' reorder_window [s of message time] for a replay at ``rate``."""
    return REORDER_WALL_S * max(1.0, float(rate))
