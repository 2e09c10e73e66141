"""The agent's path and markers (rviz2 / Foxglove) over DDS: what they show, in numbers."""

import json
import signal
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

from dmv_sched.ros.params import AGENT_PARAMS, EVALUATOR_PARAMS

HERE = Path(__file__).resolve().parent
AGENT = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched' / 'agent'


def test_markers_are_off_on_robots_and_on_in_replays():
    from dmv_sched.ros.team.settings import runner_agent_parameters, team_settings

    defaults = {p.name: p.default for p in AGENT_PARAMS}
    assert defaults['publish_markers'] is False and defaults['marker_rate'] == 2.0
    assert {p.name: p.default for p in EVALUATOR_PARAMS}['publish_paths'] is True

    class Args:  # dmv-sched team's options that matter here
        scheduler, q, landmarks_for, metadata_variant, belief_form = 'sg', 2, '1', 'trace', 'full'
        metadata_rate, belief_timeout, belief_wait, metadata_wait = 10.0, 4.0, 2.0, 3.0
        executor, rate = 'events', 5.0

    params = runner_agent_parameters(team_settings(Args), Args, 1, (1, 2), 0)
    assert params['publish_markers'] is True


@pytest.mark.ros
def test_agent_publishes_path_ellipse_and_chosen_link(procs):
    agent = procs.start(
        [
            str(AGENT),
            '--ros-args',
            '-r',
            '__ns:=/robot1',
            '-p',
            'team:=[1,3]',
            '-p',
            'scheduler:=sg',
            '-p',
            'max_measurements:=1',
            '-p',
            'metadata_rate:=0.0',
            '-p',
            'publish_markers:=true',
            '-p',
            'marker_rate:=5.0',
        ]
    )
    viz = procs.start([sys.executable, str(HERE / 'peer_viz.py')])
    assert viz.stdout.readline().strip() == 'READY'
    rogue = procs.start([sys.executable, str(HERE / 'peer_rogue.py'), 'good', '4'])
    _, rerr = rogue.communicate(timeout=90)
    assert rogue.returncode == 0, rerr
    out, _ = viz.communicate(timeout=120)
    agent.send_signal(signal.SIGINT)
    agent.communicate(timeout=30)
    got = json.loads(out.strip().splitlines()[-1])
    poses = {p[0]: p[1:] for p in got['poses']}
    assert len(poses) >= 30  # 4 s at the 10 Hz pose grid, less the reorder window
    # path: the estimate in map, the published poses at least 0.1 s apart
    path = got['paths'][-1]
    assert path['frame_id'] == 'map' and len(path['poses']) >= 30
    stamps = [p[0] for p in path['poses']]
    assert np.all(np.diff(stamps) >= 100_000_000)
    for t, x, y in path['poses']:
        assert poses[t][:2] == [x, y]
    # ellipse: every point at Mahalanobis distance 2 of the pose with its stamp
    checked = 0
    for array in got['markers']:
        for m in array:
            if m['ns'] != 'ellipse' or m['stamp'] not in poses:
                continue
            assert m['frame_id'] == 'map' and m['type'] == 4  # LINE_STRIP
            x, y, pxx, pxy, pyy = poses[m['stamp']]
            P = np.array([[pxx, pxy], [pxy, pyy]])
            d = np.array(m['points']) - [x, y]
            d2 = np.einsum('ni,ij,nj->n', d, np.linalg.inv(P), d)
            np.testing.assert_allclose(d2, 4.0, rtol=1e-6)
            checked += 1
    assert checked >= 3
    # chosen links: robot 3, where robot 1's measurement (2 m, 0.3 rad) puts it
    links = [m for a in got['markers'] for m in a if m['ns'] == 'chosen' and m['points']]
    assert links, 'no decision was drawn'
    for m in links:
        assert m['type'] == 5 and len(m['points']) == 2  # LINE_LIST, one teammate (q = 1)
        a, b = np.array(m['points'])
        assert np.hypot(*(b - a)) == pytest.approx(2.0, abs=1e-9)
    assert not any(m['ns'] == 'landmarks' for a in got['markers'] for m in a)


def test_the_published_path_bytes_are_the_path_message():
    """path_cdr (what the publishers send) deserializes to path_msg, for any frame id length."""
    from nav_msgs.msg import Path as PathMsg
    from rclpy.serialization import deserialize_message, serialize_message

    from dmv_sched.io.viz import PathBuffer, path_cdr
    from dmv_sched.ros.viz import path_msg

    for frame_id in ('map', '', 'm', 'ab', 'abcdefg', 'robot1/odom_frame'):  # every padding
        for n in (0, 1, 2, 7, 300):
            buf = PathBuffer()
            for k in range(n):
                t = 1_248_444_175_000_000_000 + k * 123_456_789
                buf.add(t, 0.01 * k - 3.0, 2.5 - 1e-3 * k, 0.1 * k - 2.0)
            ours, msg = path_cdr(buf.poses, frame_id), path_msg(buf, frame_id)
            # padding bytes are not compared: rclpy leaves them as they were in memory
            assert len(ours) == len(serialize_message(msg)), (frame_id, n)
            assert deserialize_message(ours, PathMsg) == msg, (frame_id, n)
