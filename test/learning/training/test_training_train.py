import json

import numpy as np
import pytest

from dmv_sched.cli import main as cli_main
from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import get_feature_spec
from dmv_sched.learning.surrogate import Surrogate, sha256_of
from dmv_sched.learning.training.train import (
    PAPER_SPLIT,
    TrainConfig,
    decode_target,
    encode_target,
    n_parameters,
    onnx_raw_outputs,
    regression_metrics,
    scaled_split,
    selection_metrics,
    train_surrogate,
)


@pytest.fixture(scope='module')
def small_run(dataset6, tmp_path_factory):
    out = tmp_path_factory.mktemp('small')
    config = TrainConfig(epochs=20, seed=0)
    result = train_surrogate(
        dataset6, n_samples=2000, seed=0, config=config, n_eval=300, out_dir=out, log=lambda s: None
    )
    return result, out


def test_small_run_exports_an_agreeing_onnx(small_run):
    result, _ = small_run
    agreement = result.card['metrics']['onnx_vs_sklearn_test']
    assert agreement['n'] == scaled_split(2000)[2]
    assert agreement['max_abs_output'] <= 1e-5
    assert len(result.history.train_mse) == 20 and len(result.history.dev_mse) == 20


def test_card_describes_the_model(small_run):
    result, out = small_run
    card = json.loads((out / 'surrogate_trace.json').read_text())
    assert card['sha256'] == sha256_of(out / 'surrogate_trace.onnx')
    assert card['features'] == get_feature_spec('los12').to_dict()
    assert card['target']['transform'] == 'log_ratio'
    assert card['hyperparameters']['hidden'] == [14, 14, 14, 14]
    assert card['hyperparameters']['learning_rate'] == 0.01
    assert card['hyperparameters']['batch_size'] == 256
    assert card['n_parameters'] == n_parameters(12, (14,) * 4) == 827
    data = card['data']
    assert data['split'] == dict(zip(('train', 'dev', 'test'), scaled_split(2000), strict=True))
    lo, hi = data['train_time_range_ns']
    assert data['eval_time_range_ns'][0] == hi
    for split in ('dev', 'test', 'disjoint_time'):
        assert {'r2', 'r2_log', 'mape_pct', 'rmse', 'top1_accuracy'} <= set(card['metrics'][split])
    assert set(card['versions']) >= {'scikit-learn', 'skl2onnx', 'onnxruntime'}


def test_surrogate_reproduces_the_exported_outputs(small_run, dataset6):
    result, out = small_run
    s = Surrogate.load(out / 'surrogate_trace.onnx')
    y_true, y_hat, _ = result.predictions['test']
    from dmv_sched.learning.training.datagen import generate_samples

    fresh = generate_samples(dataset6, 64, seed=99)
    X = fresh.features(s.feature_spec)
    expected = decode_target('log_ratio', onnx_raw_outputs(result.onnx_bytes, X), X, 'los12')
    np.testing.assert_allclose(s.predict(X), expected, rtol=1e-12)
    assert y_true.shape == y_hat.shape


def test_targets_roundtrip():
    rng = np.random.default_rng(0)
    spec = get_feature_spec('paper16')
    X = np.zeros((5, 16))
    X[:, [3, 7, 11]] = rng.uniform(0.1, 1, (5, 3))
    y = 0.5 * X[:, [3, 7, 11]].sum(axis=1)
    for transform in ('identity', 'log', 'log_ratio'):
        t = encode_target(transform, y, X, spec)
        np.testing.assert_allclose(decode_target(transform, t, X, spec), y, rtol=1e-12)
    np.testing.assert_allclose(encode_target('log_ratio', y, X, spec), np.log(0.5))
    with pytest.raises(LearningError, match=r"'log' target needs trace\(P_i\+\) > 0"):
        encode_target('log', -y, X, spec)


def test_metrics():
    y = np.array([1.0, 2.0, 4.0, 8.0])
    m = regression_metrics(y, y * 1.1)
    assert m['mape_pct'] == pytest.approx(10.0)
    assert m['median_ape_pct'] == pytest.approx(10.0)
    assert regression_metrics(y, y)['r2'] == 1.0
    sel = selection_metrics(
        np.array([3.0, 1.0, 2.0, 5.0, 4.0, 9.0]),
        np.array([2.9, 1.2, 1.1, 4.0, 5.0, 1.0]),
        np.array([0, 0, 0, 1, 1, 2]),
    )
    assert sel['groups'] == 2
    assert sel['top1_accuracy'] == 0.0
    assert sel['regret_pct'] == pytest.approx(100 * (1.0 + 0.25) / 2)


def test_config_and_split_validation():
    assert scaled_split(50_987) == PAPER_SPLIT
    assert sum(scaled_split(1000)) == 1000
    with pytest.raises(LearningError, match=r"target 'sqrt' is not one of"):
        TrainConfig(target='sqrt')
    with pytest.raises(LearningError, match=r'must be positive'):
        TrainConfig(epochs=0)


def test_cli_train_and_sweep(tmp_path, capsys):
    out = tmp_path / 'm'
    argv = [
        'train',
        '--source',
        'synthetic',
        '--samples',
        '600',
        '--epochs',
        '3',
        '--eval-samples',
        '100',
        '--out',
        str(out),
        '--no-plots',
        '--quiet',
        '--seed',
        '4',
    ]
    assert cli_main(argv) == 0
    assert 'test: R^2' in capsys.readouterr().out
    card = json.loads((out / 'surrogate_trace.json').read_text())
    assert card['training']['cli_args']['samples'] == 600
    Surrogate.load(out / 'surrogate_trace.onnx')

    sweep = tmp_path / 's'
    argv = [
        'sweep',
        '--samples',
        '400',
        '--epochs',
        '2',
        '--depths',
        '1-2',
        '--widths',
        '2,4',
        '--lrs',
        '0.1',
        '--out',
        str(sweep),
    ]
    assert cli_main(argv) == 0
    result = json.loads((sweep / 'sweep.json').read_text())
    assert [r['value'] for r in result['depth']] == [1, 2]
    assert [r['n_parameters'] for r in result['width']] == [
        n_parameters(12, (2,) * 4),
        n_parameters(12, (4,) * 4),
    ]
    assert (sweep / 'sweep_structure.png').stat().st_size > 0
    assert (sweep / 'sweep_learning_rate.png').stat().st_size > 0


def test_cli_reports_bad_input(tmp_path, capsys):
    assert cli_main(['train', '--features', 'nope', '--out', str(tmp_path)]) == 1
    assert "ERROR: unknown feature set 'nope'" in capsys.readouterr().err
    argv = ['train', '--source', 'synthetic', '--dataset', str(tmp_path / 'none')]
    assert cli_main([*argv, '--out', str(tmp_path)]) == 1
    assert 'does not exist' in capsys.readouterr().err
    argv = ['train', '--features', 'paper16', '--out', str(tmp_path)]
    assert cli_main(argv) == 1
    assert 'cannot be computed in a row graph' in capsys.readouterr().err
    assert cli_main(['train', '--families', 'nope', '--out', str(tmp_path)]) == 1
    assert "unknown scenario family 'nope'" in capsys.readouterr().err


def test_cli_train_families_writes_a_row_graph_with_ranges(tmp_path, capsys):
    """``--source families`` (the default): engine decisions, a guarded row-graph model."""
    from dmv_sched.learning.rowmodel import RowSurrogate
    from dmv_sched.learning.schedulers import build_scheduler

    out = tmp_path / 'f'
    argv = ['train', '--families', 'world-small', '--family-seeds', '1', '--policies', 'random']
    argv += ['--epochs', '6', '--patience', '1', '--run-seconds', '40', '--max-rows', '500']
    argv += ['--features', 'los_n12,los_npc14', '--jobs', '1', '--out', str(out)]
    argv += ['--name', 'tiny,tinypc', '--quiet']
    assert cli_main(argv) == 0
    text = capsys.readouterr().out
    assert 'dev: R^2 log' in text and 'whole command' in text
    card = json.loads((out / 'tiny.json').read_text())
    # one data set for both models: the first 40 s of each run, whole groups up to 900 rows
    pc_card = json.loads((out / 'tinypc.json').read_text())
    assert pc_card['data']['n_samples'] == card['data']['n_samples'] <= 500
    assert (
        card['data']['rows_made'] > card['data']['n_samples'] and card['data']['duration_s'] == 40
    )
    assert pc_card['features']['metadata'] == 'position_cov'
    # early stopping keeps the best epoch's weights
    tr = card['training']
    assert 1 <= tr['best_epoch'] <= tr['epochs_run'] <= 6
    # the command's CPU time (the data workers' included) beside its wall time
    assert 0 < tr['data_cpu_s'] <= tr['command_cpu_s'] and 's CPU' in text
    assert tr['best_dev_mse'] <= tr['final_dev_mse']
    assert card['card_version'] == 2 and card['onnx']['input_name'] == 'rows'
    assert list(card['data']['families']) == ['world-small']
    assert card['data']['families']['world-small']['role'] == 'train'
    assert card['metrics']['onnx_vs_sklearn_dev']['max_rel_trace'] < 1e-9
    lo, hi = card['feature_ranges']['min'], card['feature_ranges']['max']
    assert len(lo) == len(hi) == 12 and all(a <= b for a, b in zip(lo, hi, strict=True))
    s = RowSurrogate.load(out / 'tiny.onnx')
    assert s.feature_spec.name == 'los_n12'  # the selected default feature set
    assert build_scheduler('dnn', model_path=out / 'tiny.onnx').metadata == 'trace'
    bad = ['train', '--families', 'test-world-noisy', '--family-seeds', '1', '--quiet']
    assert cli_main([*bad, '--out', str(tmp_path / 'x')]) == 1
    assert 'only train families may give training data' in capsys.readouterr().err
