"""The whole team over DDS on the embedded default, against the offline engine.

Player, 5 agent processes and the evaluator, started by ``dmv-sched team`` from the
install layout ``ros2 run`` uses, at 5x real time on a 60 s window of Dataset 6
(the paper's scenario: synthetic 1 Hz inter-robot measurements, landmarks for
robots 1 and 2).
"""

import json
import shutil
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DMV = [sys.executable, '-m', 'dmv_sched.cli']


def team(procs, tmp_path, *extra, timeout=400):
    out = tmp_path / 'team.json'
    p = procs.start(
        [
            *DMV,
            'team',
            '--duration',
            '60',
            '--rate',
            '5',
            '--json',
            str(out),
            '--log-dir',
            str(tmp_path / 'logs'),
            *extra,
        ]
    )
    stdout, stderr = p.communicate(timeout=timeout)
    assert p.returncode == 0, stdout + stderr
    return json.loads(out.read_text())


@pytest.mark.parametrize(
    ('scheduler', 'variant'),
    [
        ('dnn', ()),
        ('sg', ()),
        # issue 7: exact merit from position_cov metadata, compact (5-number) beliefs
        ('local_exact', ('--metadata-variant', 'position_cov', '--belief-form', 'compact')),
    ],
)
def test_team_matches_offline_engine(procs, tmp_path, scheduler, variant):
    rep = team(procs, tmp_path, '--scheduler', scheduler, *variant, '--compare')
    ros, off = rep['ros'], rep['offline']
    # accuracy: team position RMSE within 5% of the offline engine on the same bag
    assert rep['rmse_relative_difference'] < 0.05, (ros['rmse_position_m'], off['rmse_position_m'])
    # nominal run: every belief request answered
    assert ros['failed_requests'] == 0
    assert ros['counters'].get('failed_timeout', 0) == 0
    # the same decisions and the same communication accounting
    assert ros['decisions'] == pytest.approx(off['decisions'], rel=0.03)
    assert ros['payload_floats_per_step'] == pytest.approx(off['payload_floats_per_step'], rel=0.03)
    assert ros['bytes_per_step'] == pytest.approx(off['bytes_per_step'], rel=0.03)
    assert rep['player']['messages'] > 40000
    shutil.rmtree(tmp_path / 'logs', ignore_errors=True)


def test_killed_agent_is_skipped_and_the_run_completes(procs, tmp_path):
    rep = team(procs, tmp_path, '--scheduler', 'sg', '--kill', '3@4')
    ros = rep['ros']
    assert rep['faults']['killed_robot'] == 3
    # the others stopped counting robot 3 as a candidate once its metadata went stale
    # (or timed out on it in between), and kept localizing
    for name in ('agent1', 'agent2', 'agent4', 'agent5'):
        c = rep['agents'][name]
        skipped = c.get('core_rejected_stale_metadata', 0) + c.get('belief_timeouts', 0)
        assert skipped > 0, (name, c)
    assert ros['decisions'] > 150
    per = ros['per_robot']
    for r in ('1', '2', '4', '5'):
        assert per[r]['rmse_position_m'] < 1.0
