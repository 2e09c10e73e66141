"""The agent on "live robots": no replay conventions (issue 14, part A).

Three agents under ``/fleet/tb3_0..2`` find each other through ``team_namespaces``, take
best-effort ``nav_msgs/Odometry`` on ``odom`` (a QoS override), sightings on
``measurements``, no ground truth and no /clock, and are initialized through
``initialpose``; ``live_robot_driver.py`` plays a seeded synthetic world in real time
with wall-clock stamps and records what the agents publish. Checked: the TF tree
(REP-105: map -> odom where the robot publishes odom -> base, map -> base where it does
not), the odometry output and the 2D covariance layout, path and markers (asked for with
``publish_markers``), decisions with teammates, the
malformed initial poses rejected and counted, and diagnostics that leave OK once
odometry stops. Also: a teammate namespace nobody answers on is said, counted and
diagnosed; a namespace that cannot be resolved is a start-up error.
"""

import json
import math
import signal
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix

HERE = Path(__file__).resolve().parent
AGENT = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched' / 'agent'
NS = ['/fleet/tb3_0', '/fleet/tb3_1', '/fleet/tb3_2']
TEAM_NS = 'team_namespaces:=[/fleet/tb3_0, /fleet/tb3_1, /fleet/tb3_2]'

pytestmark = pytest.mark.ros


def _report(out: str) -> dict:
    for line in reversed(out.splitlines()):
        if line.startswith('{') and '"counters"' in line:
            return json.loads(line)
    raise AssertionError(f'no final report in agent output:\n{out[-2000:]}')


def _stop(proc, log) -> tuple[dict, str]:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    log.seek(0)
    err = log.read()
    assert proc.returncode == 0, err[-3000:]
    return _report(out), err


@pytest.fixture(scope='module')
def live_run(tmp_path_factory):
    """One run: 3 agents + the driver (12 s of play); (driver record, reports, logs)."""
    from conftest import Procs

    procs = Procs()
    out = tmp_path_factory.mktemp('live') / 'record.json'
    agents, logs = [], []
    try:
        for k, ns in enumerate(NS):
            log = tempfile.TemporaryFile('w+')  # noqa: SIM115 - closed below
            logs.append(log)
            args = [
                str(AGENT),
                '--ros-args',
                '-r',
                f'__ns:={ns}',
                '-p',
                'team:=[1,2,3]',
                '-p',
                TEAM_NS,
                '-p',
                'init_from_ground_truth:=false',
                '-p',
                'init_from_parameter:=false',
                '-p',
                f'qos_overrides.{ns}/odom.subscription.reliability:=best_effort',
                '-p',
                'max_measurements:=1',
                '-p',
                'odom_timeout:=1.0',
                '-p',
                'diagnostics_period:=0.5',
                '-p',
                'diagnostics_window:=3.0',
                '-p',
                'publish_markers:=true',  # off by default on robots; asked for here
            ]
            if k < 2:  # tb3_2 finds its id from its namespace in team_namespaces
                args += ['-p', f'robot_id:={k + 1}']
            if k == 0:
                args += ['-p', 'use_odometry_covariance:=true']
            agents.append(procs.start(args, stderr=log))
        driver = procs.start([sys.executable, str(HERE / 'live_robot_driver.py'), str(out), '12'])
        dout, derr = driver.communicate(timeout=120)
        assert driver.returncode == 0, derr[-3000:]
        reports, errs = zip(
            *(_stop(a, log) for a, log in zip(agents, logs, strict=True)), strict=True
        )
        yield json.loads(out.read_text()), list(reports), list(errs)
    finally:
        procs.stop_all()
        for log in logs:
            log.close()


def _tf(rec, parent, child):
    return rec['tf'].get(f'{parent}->{child}', {'n': 0, 'samples': []})


@pytest.mark.slow
def test_live_agents_publish_the_rep105_tf_tree(live_run):
    rec, _, _ = live_run
    # tb3_0 (odom -> base_link) and tb3_1 (odom -> base_footprint -> base_link): map -> odom
    for k in (0, 1):
        assert _tf(rec, 'map', f'tb3_{k}/odom')['n'] >= 50, sorted(rec['tf'])
        assert _tf(rec, 'map', f'tb3_{k}/base_link')['n'] == 0  # one parent per frame
    # tb3_2 publishes no odometry frame: map -> base_link
    assert _tf(rec, 'map', 'tb3_2/base_link')['n'] >= 50, sorted(rec['tf'])
    assert _tf(rec, 'map', 'tb3_2/odom')['n'] == 0
    # map -> odom composed with the robot's odom -> base is the estimate (odometry output)
    for k in (0, 1):
        ns = NS[k]
        odom_tf = np.array(rec['odom_tf'][ns])
        est = {o['t']: o['x'] for o in rec['odometry'][ns]}
        errs = []
        for t, x, y, z, yaw in _tf(rec, 'map', f'tb3_{k}/odom')['samples'][20:]:
            assert z == 0.0
            i = int(np.searchsorted(odom_tf[:, 0], t, side='right')) - 1
            _, ox, oy, oyaw = odom_tf[i]
            c, s = math.cos(yaw), math.sin(yaw)
            bx, by = x + c * ox - s * oy, y + s * ox + c * oy
            if t in est:
                errs.append(math.hypot(bx - est[t][0], by - est[t][1]))
        assert len(errs) >= 30
        # the chain is read at the estimate's stamp, as the driver reads its own: equal
        assert max(errs) < 1e-6, max(errs)


@pytest.mark.slow
def test_live_agents_publish_odometry_with_the_2d_covariance_layout(live_run):
    rec, _, _ = live_run
    for k, ns in enumerate(NS):
        odo = rec['odometry'][ns]
        assert len(odo) >= 50, (ns, len(odo))
        last = odo[-1]
        assert last['frame'] == 'map' and last['child'] == f'tb3_{k}/base_link'
        cov = np.array(last['cov']).reshape(6, 6)
        # z, roll, pitch as AMCL writes them (0: rviz2 draws the 2D ellipse and yaw cone)
        assert np.all(cov[2:5, :] == 0.0) and np.all(cov[:, 2:5] == 0.0)
        P = cov[np.ix_((0, 1, 5), (0, 1, 5))]
        assert np.all(np.linalg.eigvalsh(P) > 0)
        assert np.allclose(np.array(rec['pose_cov'][ns]).reshape(6, 6)[2:5], 0.0)
        tc = np.array(last['twist_cov']).reshape(6, 6)
        if k == 0:  # use_odometry_covariance: the message's variances pass through
            assert tc[0, 0] == pytest.approx(0.02**2) and tc[5, 5] == pytest.approx(0.05**2)
        else:  # the motion model's: sigma_w 0.587 rad/s
            assert tc[5, 5] == pytest.approx(0.587**2)
        # it localized: the last estimate within 0.3 m of the truth at its stamp
        truth = np.array(rec['truth'][ns])
        i = int(np.argmin(np.abs(truth[:, 0] - last['t'])))
        assert abs(truth[i, 0] - last['t']) < 60e6
        err = math.hypot(truth[i, 1] - last['x'][0], truth[i, 2] - last['x'][1])
        assert err < 0.3, (ns, err)


def test_live_agents_publish_path_and_markers(live_run):
    rec, _, _ = live_run
    for ns in NS:
        path, markers = rec['path'][ns], rec['markers'][ns]
        assert path['n'] >= 3 and path['frame'] == 'map' and path['poses'] >= 20, (ns, path)
        # 2 Hz for 12 s: the 2-sigma ellipse (37 points) and the chosen link (q = 1: 2)
        assert markers['n'] >= 5 and markers['frames'] == ['map'], (ns, markers)
        assert markers['drawn'] == {'ellipse': 37, 'chosen': 2}, (ns, markers)


@pytest.mark.slow
def test_live_agents_find_teammates_and_decide(live_run):
    rec, reports, _ = live_run
    for k, ns in enumerate(NS):
        decisions = rec['decisions'][ns]
        with_two = [d for d in decisions if len(d['candidates']) == 2]
        # 2 Hz sightings for 12 s, every teammate in view: a decision of 2 candidates
        # (q = 1) at nearly every step
        assert len(with_two) >= 15, (ns, decisions)
        assert all(len(d['chosen']) == 1 for d in with_two)
        c = reports[k]['counters']
        assert c.get('metadata_received', 0) > 0 and c.get('belief_timeouts', 0) == 0, c
        assert c.get('initial_poses') == 1, c


@pytest.mark.slow
def test_malformed_initial_poses_are_rejected_and_counted(live_run):
    _, reports, errs = live_run
    c = reports[0]['counters']
    for reason in ('not_finite', 'not_pd', 'wrong_frame'):
        assert c.get(f'rejected_initial_pose_{reason}') == 1, c
    assert "initial pose in frame 'tb3_0/odom', expected 'map'" in errs[0]
    assert 'is not symmetric positive definite' in errs[0]
    for r in reports[1:]:
        assert not any('initial_pose' in k and 'rejected' in k for k in r['counters'])


@pytest.mark.slow
def test_live_diagnostics_leave_ok_when_odometry_stops(live_run):
    rec, _, _ = live_run
    for k in range(3):
        name = f'dmv_sched agent robot{k + 1}'
        running = rec['diag_while_running'][name]
        assert 0 in running  # OK 'localizing' while it ran
        # tb3_0's rejected initial poses were in the window at the start only
        assert running[-1] == 0, (name, running)
        last = rec['diagnostics'][name]
        assert last['level'] == 2, last  # ERROR: odometry stopped 2.5 s ago (odom_timeout 1 s)
        assert f'no odometry on {NS[k]}/odom' in last['message'], last
        assert float(last['values']['recent_input_odometry_per_s']) < 20.0


def test_an_unknown_teammate_namespace_is_said_counted_and_diagnosed(procs):
    log = tempfile.TemporaryFile('w+')  # noqa: SIM115 - closed below
    agent = procs.start(
        [
            str(AGENT),
            '--ros-args',
            '-r',
            '__ns:=/fleet/tb3_0',
            '-p',
            'team:=[1,2]',
            '-p',
            'team_namespaces:=[/fleet/tb3_0, /fleet/tb3_9]',
            '-p',
            'metadata_timeout:=1.0',
        ],
        stderr=log,
    )
    for _ in range(300):  # up to 30 s for start-up on a loaded machine (not a timing assertion)
        log.seek(0)
        if 'not found after' in log.read() or agent.poll() is not None:
            break
        time.sleep(0.1)
    rep, err = _stop(agent, log)
    log.close()
    assert rep['agent'] == 1  # its id from its namespace's place in team_namespaces
    assert rep['counters'].get('teammates_not_found') == 1, rep
    assert (
        'teammate robot 2 not found after 1 s: nothing at /fleet/tb3_9/get_belief (service) '
        'and /fleet/tb3_9/trace (publisher)'
    ) in err


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (
            [
                '-r',
                '__ns:=/fleet/tb3_0',
                '-p',
                'team:=[1,2]',
                '-p',
                'team_namespaces:=[tb3_0, "9x"]',
            ],
            "team_namespaces = ['tb3_0', '9x']: '9x' is not a valid namespace",
        ),
        (
            [
                '-r',
                '__ns:=/fleet/tb3_5',
                '-p',
                'team:=[1,2]',
                '-p',
                'team_namespaces:=[tb3_0, tb3_1]',
            ],
            "robot_id is 0 and the namespace '/fleet/tb3_5' is none of the team namespaces",
        ),
        (
            ['-r', '__ns:=/fleet/tb3_0', '-p', 'team:=[1,2]', '-p', 'robot_id:=1'],
            "robot 1 belongs in namespace '/fleet/robot1' but this node runs in '/fleet/tb3_0'",
        ),
    ],
)
def test_a_namespace_that_cannot_be_resolved_is_a_startup_error(procs, args, message):
    agent = procs.start([str(AGENT), '--ros-args', *args])
    out, err = agent.communicate(timeout=60)
    assert agent.returncode == 1, (out, err)
    assert message in err, err


PROBE = """
import sys, time
import rclpy
from geometry_msgs.msg import PoseWithCovarianceStamped
rclpy.init()
node = rclpy.create_node('probe')
pubs = [node.create_publisher(PoseWithCovarianceStamped, t, 10) for t in sys.argv[1:]]
deadline = time.monotonic() + 30.0
while time.monotonic() < deadline and not all(p.get_subscription_count() for p in pubs):
    rclpy.spin_once(node, timeout_sec=0.1)
print('MATCHED' if all(p.get_subscription_count() for p in pubs) else 'UNMATCHED', flush=True)
"""


def test_the_evaluator_reads_robots_under_listed_namespaces(procs):
    evaluator = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched' / 'evaluator'
    ev = procs.start(
        [
            str(evaluator),
            '--ros-args',
            '-r',
            '__ns:=/fleet',
            '-p',
            'team:=[1,2]',
            '-p',
            'team_namespaces:=[tb3_0, /tb3_1]',
            '-p',
            'exit_after_replay:=false',
        ]
    )
    probe = procs.start(
        [sys.executable, '-c', PROBE, '/fleet/tb3_0/pose', '/tb3_1/pose'],
    )
    out, err = probe.communicate(timeout=60)
    assert out.strip() == 'MATCHED', (out, err)
    assert ev.poll() is None  # it runs
