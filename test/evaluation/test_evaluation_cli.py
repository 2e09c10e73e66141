"""``dmv-sched evaluate`` and the comparison over seeds: report layout and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dmv_sched.cli import main
from dmv_sched.evaluation.compare import Comparison, evaluate
from dmv_sched.evaluation.errors import EvaluationError

REQUIRED = (
    'rmse_position_m',
    'rmse_heading_rad',
    'nees_in_band',
    'payload_floats_per_step',
    'bytes_per_step',
    'sched_cpu_us_per_decision',
    'trace_ratio_to_optimal',
)


def test_cli_writes_json_table_and_plots(tmp_path, capsys):
    out = tmp_path / 'eval.json'
    plots = tmp_path / 'plots'
    rc = main(
        [
            'evaluate',
            '--start',
            '600',
            '--duration',
            '15',
            '--synthetic-rate',
            '1',
            '--landmarks-for',
            '1,2',
            '--schedulers',
            'sg,random,optimal',
            '--seeds',
            '2',
            '--json',
            str(out),
            '--plots',
            str(plots),
            '--quiet',
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert 'RMSE pos [m]' in text and 'optimal' in text
    rep = json.loads(out.read_text())
    for name in ('sg', 'random', 'optimal'):
        entry = rep['schedulers'][name]
        assert entry['runs'] == 2
        for key in REQUIRED:
            assert key in entry, (name, key)
    assert rep['schedulers']['sg']['payload_floats_per_step'] == 48.0
    assert rep['schedulers']['optimal']['trace_ratio_to_optimal'] == pytest.approx(1.0, abs=0.01)
    assert 'r2' in rep['surrogate']
    names = {p.name for p in plots.iterdir()}
    assert {'rmse_vs_time.png', 'nees_vs_time.png', 'comm_cpu.png'} <= names


def test_real_measurements_run_deterministic_schedulers_once(short_real):
    spec = Comparison(schedulers=('none', 'random'), seeds=3, oracle=False)
    rep, _ = evaluate(short_real, spec)
    assert rep['schedulers']['none']['runs'] == 1
    assert rep['schedulers']['random']['runs'] == 3
    assert rep['schedulers']['none']['spread']['rmse_position_m'] == 0.0


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (['--schedulers', 'sg,bogus'], "unknown scheduler(s) 'bogus'"),
        (['--q', '0'], '--q must be >= 1'),
        (['--seeds', '0'], '--seeds must be >= 1'),
        (['--seeds', '-2'], '--seeds must be >= 1'),
        (['--landmarks-for', 'a,b'], '--landmarks-for must be robot ids'),
        (['--landmark-noise', '0.5'], '--landmark-noise must be'),
    ],
)
def test_cli_bad_input_is_a_clear_error(args, message, capsys):
    rc = main(['evaluate', '--schedulers', 'none', '--quiet', *args])
    assert rc == 1
    err = capsys.readouterr().err
    assert 'ERROR:' in err and message in err


def test_comparison_validates():
    with pytest.raises(EvaluationError, match='unknown scheduler'):
        Comparison(schedulers=('nope',))
    with pytest.raises(EvaluationError, match='--seeds must be an integer >= 1'):
        Comparison(schedulers=('sg',), seeds=0)
    with pytest.raises(EvaluationError, match='--q must be'):
        Comparison(schedulers=('sg',), q=0)


def test_cli_refuses_a_bag_without_ground_truth(tmp_path, short_real, capsys):
    import dataclasses

    from dmv_sched.io.bag import write_bag

    robots = {
        rid: dataclasses.replace(
            r, gt_t_ns=r.gt_t_ns[:0], gt_x=r.gt_x[:0], gt_y=r.gt_y[:0], gt_yaw=r.gt_yaw[:0]
        )
        for rid, r in short_real.robots.items()
    }
    bag = tmp_path / 'nogt'
    write_bag(dataclasses.replace(short_real, robots=robots), bag)
    rc = main(['evaluate', '--bag', str(bag), '--schedulers', 'none', '--quiet'])
    assert rc == 1
    assert 'no ground truth; evaluation needs it' in capsys.readouterr().err


def test_cli_writes_tum_files_per_run_for_evo(tmp_path):
    from dmv_sched.io.tum import read_tum

    rc = main(
        [
            'evaluate',
            '--dataset',
            'embedded',
            '--start',
            '600',
            '--duration',
            '10',
            '--schedulers',
            'none,sg:compact',
            '--no-oracle',
            '--quiet',
            '--json',
            str(tmp_path / 'r.json'),
            '--tum-dir',
            str(tmp_path / 'tum'),
        ]
    )
    assert rc == 0
    report = json.loads((tmp_path / 'r.json').read_text())
    assert report['config']['tum_dir'] == str(tmp_path / 'tum')
    for run in ('none_seed0', 'sg-compact_seed0'):
        for r in range(1, 6):
            t_est, est = read_tum(tmp_path / 'tum' / run / f'robot{r}_estimate.tum')
            t_gt, gt = read_tum(tmp_path / 'tum' / run / f'robot{r}_ground_truth.tum')
            assert t_est.tolist() == t_gt.tolist() and len(t_est) >= 95  # 10 s at 10 Hz
            assert np.all(est[:, 2] == 0.0) and np.all(gt[:, 2] == 0.0)
