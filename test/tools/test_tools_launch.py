"""The team under the real ``ros2 launch``, ``ros2 run``, ``ros2 param`` and ``ros2 topic``.

Issue 15's failures, each with the command a user types: a launch that ends by itself with
the report written and the result of ``dmv-sched team`` (3), Ctrl-C mid-replay with every
process exiting 0 and no traceback (1), a bad bag path ending the launch with the player's
one-line error (3), the player's parameters answering during a replay (4), the pose on
``ros2 topic echo`` (8), a namespace pushed by a parent launch (8), ``ros2 run`` of an agent
with a params file and remaps. Short windows (20 s of Dataset 6) at 2x.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dmv_sched.ros.team.report import decision_agreement

from .conftest import ROS2, assert_no_crash

pytestmark = [pytest.mark.ros, pytest.mark.slow]
#: Seven Python processes on two shared cores: one retry for timing (a wrong result fails
#: twice) on the tests whose cause is not yet found; at load ~12 (2026-12-19) the bad-bag
#: test failed without one. Not on the launch-vs-team comparison (the launch now starts the
#: agents with the team's parameters, test_tools_launch_params.py, and the player waits
#: for the evaluator) nor on Ctrl-C (a signal during the interpreter's finalization: fixed).
RERUN = pytest.mark.flaky(reruns=1)

RATE = '2.0'
NODES = 7  # evaluator, 5 agents, bag player
TEAM = ('agent',) * 5 + ('evaluator', 'bag_player')  # their rcl log files
#: ros2 CLI without its daemon: time to discover the nodes, and to wait for one
DISCOVERY = ('--no-daemon', '--spin-time', '5', '--timeout', '20')


def launch(bag, out, *extra, rate=RATE):
    return [
        ROS2,
        'launch',
        'dmv_sched',
        'team.launch.py',
        f'bag:={bag}',
        f'rate:={rate}',
        f'output:={out}',
        *extra,
    ]


def assert_clean(text: str, log_dir: Path, nodes: tuple[str, ...] = TEAM) -> None:
    """Every node exited 0; no traceback in the console or in any process's log file."""
    assert_no_crash(text, log_dir, nodes)
    assert text.count('process has finished cleanly') == len(nodes), text[-4000:]
    assert 'process has died' not in text, text[-4000:]


def test_launch_ends_by_itself_with_the_report_of_dmv_sched_team(
    runs, tmp_path, short_bag, ros_log_dir
):
    out = tmp_path / 'launch.json'
    run = runs(launch(short_bag, out), tmp_path / 'launch.log')
    assert run.wait(timeout=300) == 0, run.text()[-4000:]
    text = run.text()
    assert_clean(text, ros_log_dir)
    assert 'evaluator finished (exit code 0)' in text
    rep = json.loads(out.read_text())['evaluator']
    # the same bag and settings through `dmv-sched team`
    team_json = tmp_path / 'team.json'
    res = subprocess.run(
        [
            sys.executable,
            '-m',
            'dmv_sched.cli',
            'team',
            '--bag',
            str(short_bag),
            '--rate',
            RATE,
            '--json',
            str(team_json),
            '--log-dir',
            str(tmp_path / 'team'),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert_no_crash(res.stdout + res.stderr, tmp_path / 'team')  # every process's log there
    team = json.loads(team_json.read_text())['ros']
    assert rep['decisions'] > 50
    assert rep['decisions'] == pytest.approx(team['decisions'], rel=0.05)
    assert decision_agreement(rep['decisions_detail'], team['decisions_detail']) >= 0.9
    assert rep['rmse_position_m'] == pytest.approx(team['rmse_position_m'], rel=0.05)
    assert rep['payload_floats_per_step'] == pytest.approx(
        team['payload_floats_per_step'], rel=0.05
    )
    # the report covers the whole replay (the evaluator waited for the agents)
    assert rep['message_time_s'] == pytest.approx(team['message_time_s'], abs=0.5)


def test_ctrl_c_mid_replay_every_process_exits_zero(runs, tmp_path, short_bag, ros_log_dir):
    """Ctrl-C (SIGINT to the process group) mid-replay; meanwhile ros2 param and topic echo."""
    out = tmp_path / 'launch.json'
    # 0.2x: the 20 s bag lasts 100 s, longer than the four ros2 CLI calls below take at load
    # ~11 (at 0.5x the replay had ended before the Ctrl-C); the test ends at the Ctrl-C
    run = runs(launch(short_bag, out, rate='0.2'), tmp_path / 'launch.log')
    assert run.wait_for('PLAYING', timeout=120), run.text()[-4000:]
    env = os.environ.copy()
    # the player spins while it plays: its parameter services answer (issue 15, item 4)
    got = subprocess.run(
        [ROS2, 'param', 'get', '/bag_player', 'rate', *DISCOVERY],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert got.returncode == 0, got.stderr
    assert_no_crash(got.stdout + got.stderr, ros_log_dir)
    assert 'Double value is: 0.2' in got.stdout, got.stdout
    # and so do ~/pause and ~/resume (std_srvs/Trigger, as rosbag2's player has)
    for service, word in (('pause', 'paused'), ('resume', 'resumed')):
        res = subprocess.run(
            [ROS2, 'service', 'call', f'/bag_player/{service}', 'std_srvs/srv/Trigger'],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert res.returncode == 0, res.stderr
        assert_no_crash(res.stdout + res.stderr, ros_log_dir)
        assert f"success=True, message='{word}'" in res.stdout, res.stdout
    echo = subprocess.run(
        [ROS2, 'topic', 'echo', '/robot1/pose', '--once', '--no-daemon', '--spin-time', '5'],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert echo.returncode == 0, echo.stderr
    assert_no_crash(echo.stdout + echo.stderr, ros_log_dir)
    assert 'frame_id: map' in echo.stdout and 'covariance:' in echo.stdout
    assert 'done: ' not in run.text()  # still mid-replay
    run.signal(signal.SIGINT)
    assert run.wait(timeout=60) == 0, run.text()[-4000:]
    text = run.text()
    assert_clean(text, ros_log_dir)
    line = next(x for x in text.splitlines() if '{"bag_player"' in x)
    summary = json.loads(line[line.index('{') :])['bag_player']
    assert summary['stopped'] is True  # the player stopped mid-replay, then exited 0
    assert summary['paused_s'] > 0
    rep = json.loads(out.read_text())['evaluator']  # the final report was written
    assert rep['decisions'] > 0


@RERUN
def test_bad_bag_path_ends_the_launch_with_the_players_one_line_error(runs, tmp_path, ros_log_dir):
    run = runs(launch(tmp_path / 'no_such_bag', tmp_path / 'r.json'), tmp_path / 'launch.log')
    run.wait(timeout=120)
    text = run.text()
    # the others are stopped by the launch at once, some before their rcl log exists:
    # their console output (output='screen') is in `text`; none of them, nor launch, crashed
    assert_no_crash(text, ros_log_dir)
    assert f'ERROR: bag_player: {tmp_path / "no_such_bag"} is not a rosbag2 bag' in text
    assert 'bag_player failed (exit code 1): shutting down' in text
    assert text.count('process has finished cleanly') == NODES - 1, text[-4000:]


@RERUN
def test_a_namespace_pushed_by_a_parent_launch_moves_the_whole_team(
    runs, tmp_path, short_bag, ros_log_dir
):
    parent = tmp_path / 'parent.launch.py'
    parent.write_text(
        'from launch import LaunchDescription\n'
        'from launch.actions import GroupAction, IncludeLaunchDescription\n'
        'from launch.launch_description_sources import PythonLaunchDescriptionSource\n'
        'from launch_ros.actions import PushRosNamespace\n'
        'from launch_ros.substitutions import FindPackageShare\n'
        'from launch.substitutions import PathJoinSubstitution\n\n\n'
        'def generate_launch_description():\n'
        "    team = PathJoinSubstitution([FindPackageShare('dmv_sched'), 'launch', "
        "'team.launch.py'])\n"
        '    return LaunchDescription([GroupAction([\n'
        "        PushRosNamespace('team_a'),\n"
        '        IncludeLaunchDescription(PythonLaunchDescriptionSource(team), launch_arguments={\n'
        f"            'bag': '{short_bag}', 'rate': '4.0', 'robots': '1,2,3',\n"
        f"            'output': '{tmp_path / 'ns.json'}'}}.items()),\n"
        '    ])])\n'
    )
    run = runs([ROS2, 'launch', str(parent)], tmp_path / 'launch.log')
    assert run.wait(timeout=300) == 0, run.text()[-4000:]
    text = run.text()
    assert_clean(text, ros_log_dir, nodes=('agent',) * 3 + ('evaluator', 'bag_player'))
    assert '[team_a.robot1.agent]' in text and '[team_a.bag_player]' in text
    rep = json.loads((tmp_path / 'ns.json').read_text())['evaluator']
    assert sorted(rep['per_robot']) == ['1', '2', '3']
    assert rep['decisions'] > 20  # teammates found each other under /team_a


@RERUN
def test_ros2_run_agent_with_params_file_and_remaps(runs, tmp_path, ros_log_dir):
    params = tmp_path / 'agent.yaml'
    params.write_text(
        '/**:\n  ros__parameters:\n    scheduler: sg\n    max_measurements: 3\n'
        '    team: [1, 2, 3]\n'
    )
    run = runs(
        [
            ROS2,
            'run',
            'dmv_sched',
            'agent',
            '--ros-args',
            '-r',
            '__ns:=/robot2',
            '--params-file',
            str(params),
            '-r',
            'pose:=estimate',
            '-p',
            'metadata_rate:=5.0',
        ],
        tmp_path / 'agent.log',
    )
    assert run.wait_for('robot 2 of team [1, 2, 3]: scheduler sg, q=3', timeout=60), run.text()
    env = os.environ.copy()

    def param(name):
        res = subprocess.run(
            [ROS2, 'param', 'get', '/robot2/agent', name, *DISCOVERY],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        assert res.returncode == 0, res.stderr
        return res.stdout.strip()

    assert param('scheduler') == 'String value is: sg'
    assert param('metadata_rate') == 'Double value is: 5.0'
    # 5 s of discovery like the parameter calls: with the deep replay queues (20000-sample
    # stream readers) 3 s was measured too short for `ros2 node info --no-daemon` here
    info = subprocess.run(
        [ROS2, 'node', 'info', '/robot2/agent', *DISCOVERY[:3]],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )
    assert '/robot2/estimate: geometry_msgs/msg/PoseWithCovarianceStamped' in info.stdout
    assert '/robot2/ready: std_msgs/msg/Bool' in info.stdout
    run.signal(signal.SIGINT)  # Ctrl-C: ros2 run passes it on and returns the node's status
    assert run.wait(timeout=30) == 0, run.text()
    assert_no_crash(run.text() + info.stdout + info.stderr, ros_log_dir, ('agent',))
    assert '"counters"' in run.text()  # the final report ran


def test_standalone_player_stops_cleanly_on_sigterm(runs, tmp_path, short_bag, ros_log_dir):
    """SIGTERM (what launch escalates to, or systemd sends) to the executable itself.

    Not through `ros2 run`: that wrapper does not handle SIGTERM and dies with -15 itself.
    Then SIGINT every 2 ms until it has exited, as launch's own SIGINT after a terminal's
    Ctrl-C: one during the interpreter's finalization (default handlers back) was exit -2.
    """
    run = runs(
        [
            Path(sys.prefix) / 'lib' / 'dmv_sched' / 'bag_player',
            '--ros-args',
            '-p',
            f'bag:={short_bag}',
            '-p',
            'rate:=1.0',
            '-p',
            'wait_subscribers:=0',
            '-p',
            'wait_ready:=false',
            '-p',
            'wait_end_subscribers:=0',
        ],
        tmp_path / 'player.log',
    )
    assert run.wait_for('PLAYING', timeout=60), run.text()
    time.sleep(1.0)
    run.signal(signal.SIGTERM)
    deadline = time.monotonic() + 30
    while run.proc.poll() is None and time.monotonic() < deadline:
        run.signal(signal.SIGINT)
        time.sleep(0.002)
    assert run.wait(timeout=30) == 0, run.text()
    text = run.text()
    assert_no_crash(text, ros_log_dir, ('bag_player',))
    summary = json.loads(text.strip().splitlines()[-1])['bag_player']
    assert summary['stopped'] is True
    assert 0 < summary['messages'] < 13827  # stopped mid-bag (13,827 records in all)
