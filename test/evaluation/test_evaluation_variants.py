"""Metadata variants and belief forms: matching, payload by m, compact == full."""

from __future__ import annotations

import numpy as np
import pytest

from dmv_sched.cli import main
from dmv_sched.core.belief import Belief
from dmv_sched.core.dmv import dmv_merit_batch
from dmv_sched.core.errors import CoreError
from dmv_sched.core.measurement import MeasurementNoise, range_bearing
from dmv_sched.core.scheduling import Candidate
from dmv_sched.evaluation.compare import Comparison, parse_entry
from dmv_sched.evaluation.errors import EvaluationError
from dmv_sched.learning.features import build_features
from dmv_sched.learning.schedulers import build_scheduler, surrogate_predictor
from dmv_sched.learning.surrogate import default_model_path
from dmv_sched.sim.engine import EngineConfig, run_team
from dmv_sched.sim.errors import SimError

#: the feature-vector (card v1) position_cov model, kept beside the row-graph defaults
V1_PC = default_model_path('surrogate_position_cov.onnx')


def _same_tracks(a, b, tol):
    for rid in a.tracks:
        np.testing.assert_array_equal(a.tracks[rid].grid_ns, b.tracks[rid].grid_ns)
        np.testing.assert_allclose(a.tracks[rid].x, b.tracks[rid].x, rtol=0, atol=tol)
        np.testing.assert_allclose(a.tracks[rid].P, b.tracks[rid].P, rtol=0, atol=tol)


def test_engine_config_resolves_and_checks_the_metadata_variant():
    assert EngineConfig(scheduler='local_exact').metadata_variant == 'position_cov'
    assert EngineConfig(scheduler='metadata').metadata_variant == 'trace'
    assert EngineConfig(scheduler='sg').metadata_variant == 'trace'
    assert EngineConfig(scheduler='sg', metadata_variant='position_cov').metadata_variant == (
        'position_cov'
    )
    assert EngineConfig(scheduler='dnn', metadata_variant='position_cov').metadata_variant == (
        'position_cov'
    )
    pc_model = str(default_model_path('surrogate_position_cov.onnx'))
    assert EngineConfig(scheduler='dnn', model_path=pc_model).metadata_variant == 'position_cov'
    with pytest.raises(SimError, match=r"'local_exact' reads 'position_cov' .* is 'trace'"):
        EngineConfig(scheduler='local_exact', metadata_variant='trace')
    with pytest.raises(SimError, match=r"'metadata' reads 'trace' .* 'position_cov'"):
        EngineConfig(scheduler='metadata', metadata_variant='position_cov')
    with pytest.raises(SimError, match=r"'dnn' reads 'position_cov' metadata \(its model"):
        EngineConfig(scheduler='dnn', model_path=pc_model, metadata_variant='trace')
    with pytest.raises(SimError, match="metadata_variant must be 'trace' or"):
        EngineConfig(scheduler='sg', metadata_variant='pose')


def test_build_scheduler_loads_the_model_of_the_variant():
    dnn_pc = build_scheduler('dnn', metadata='position_cov')
    assert dnn_pc.metadata == 'position_cov'
    assert dnn_pc.surrogate.feature_spec.metadata == 'position_cov'
    _, sur = surrogate_predictor(V1_PC, 'position_cov')  # the feature-vector (v1) model
    assert sur.feature_spec.name == 'los_pc14'
    trace_model = default_model_path()
    with pytest.raises(CoreError, match=r"reads 'trace' metadata, but the teammates broadcast"):
        build_scheduler('dnn', metadata='position_cov', model_path=trace_model)
    pc_model = default_model_path('surrogate_position_cov.onnx')
    with pytest.raises(CoreError, match=r"reads 'position_cov' metadata, but .* 'trace'"):
        build_scheduler('dnn', metadata='trace', model_path=pc_model)


def test_position_cov_dnn_ranks_with_the_general_path_values():
    rng = np.random.default_rng(11)
    R = MeasurementNoise().R
    truth = np.array([0.0, 0.0, 0.4])
    own = Belief(truth + [0.05, -0.02, 0.01], np.diag([0.02, 0.03, 0.01]), 1)
    cands = []
    for j in range(1, 5):
        pj = np.array([*rng.uniform(-4, 4, 2), 0.0])
        A = rng.normal(size=(2, 2))
        Pj = 0.05 * (A @ A.T + 0.1 * np.eye(2))
        z = range_bearing(truth, pj)
        cands.append(Candidate(j, z, R, None, np.array([Pj[0, 0], Pj[0, 1], Pj[1, 1]])))
    sched = build_scheduler('dnn', metadata='position_cov', model_path=V1_PC)
    order, merit = sched.rank(own, cands, {}, 2)
    _, sur = surrogate_predictor(V1_PC, 'position_cov')
    pc = np.array([c.position_cov for c in cands])
    F = build_features(sur.feature_spec, own.x, own.P, R, pc, np.array([c.z for c in cands]))
    np.testing.assert_allclose(merit, sur.predict(F), rtol=1e-6)
    assert order == list(np.argsort(merit, kind='stable'))
    with pytest.raises(CoreError, match='candidate 1 has no position_cov metadata'):
        sched.rank(own, [Candidate(1, cands[0].z, R, 0.1, None)], {}, 1)


def test_sg_merit_reads_only_the_position_block():
    """The fact local_exact rests on: H_j's heading column is zero."""
    rng = np.random.default_rng(2)
    for _ in range(50):
        A = rng.normal(size=(3, 3))
        Pi = 0.1 * (A @ A.T + 0.1 * np.eye(3))
        B = rng.normal(size=(4, 3, 3))
        Pj = 0.1 * (B @ B.transpose(0, 2, 1) + 0.1 * np.eye(3))
        Xj = np.column_stack([rng.uniform(-5, 5, (4, 2)), rng.uniform(-3, 3, 4)])
        full, _ = dmv_merit_batch(np.zeros(3), Pi, Xj, Pj, None, MeasurementNoise().R)
        block, _ = dmv_merit_batch(
            np.zeros(3), Pi, Xj[:, :2], Pj[:, :2, :2], None, MeasurementNoise().R
        )
        np.testing.assert_allclose(block, full, rtol=1e-13)


def test_entry_labels():
    e = parse_entry('dnn:position_cov:compact')
    assert (e.name, e.metadata_variant, e.belief_form, e.model) == (
        'dnn',
        'position_cov',
        'compact',
        None,
    )
    assert parse_entry('dnn:model=surrogate_paper16').model.endswith('surrogate_paper16.onnx')
    with pytest.raises(EvaluationError, match="option 'bogus' in 'sg:bogus'"):
        parse_entry('sg:bogus')
    with pytest.raises(EvaluationError, match=r"option 'model=x.onnx' .* \(dnn only\)"):
        parse_entry('sg:model=x.onnx')
    with pytest.raises(EvaluationError, match="'local_exact' reads 'position_cov'"):
        Comparison(schedulers=('local_exact',), metadata_variant='trace')
    spec = Comparison(schedulers=('local_exact:compact', 'sg'), metadata_variant='position_cov')
    cfg = spec.engine_config('local_exact:compact', 0)
    assert (cfg.metadata_variant, cfg.belief_form) == ('position_cov', 'compact')


def test_cli_refuses_a_scheduler_of_the_other_variant(capsys):
    rc = main(
        ['evaluate', '--schedulers', 'sg,local_exact', '--metadata-variant', 'trace', '--quiet']
    )
    assert rc == 1
    err = capsys.readouterr().err
    assert "ERROR: scheduler 'local_exact' reads 'position_cov' metadata" in err
    assert '--metadata-variant position_cov' in err


def test_payload_by_m_and_local_exact_payload(short_synth):
    res = run_team(
        short_synth,
        EngineConfig(scheduler='local_exact', belief_form='compact', landmarks_for=(1, 2)),
    )
    s = res.summary()
    assert s['decisions_by_m'] == {'4': s['decisions']}
    for d in res.decisions:
        assert d.payload_floats == d.m * 3 + d.requested * 5
    assert s['payload_floats_per_step_by_m']['4'] == pytest.approx(4 * 3 + 2 * 5, abs=0.5)
    # top-1: local_exact's first choice is SG's (smallest true single-update trace) in
    # most steps; a wrong ranking (e.g. argmax) or a misplaced teammate gives < 0.5
    top = [d.chosen[0] == d.candidate_ids[int(np.argmin(d.true_merits))] for d in res.decisions]
    assert s['top1_rate'] == np.mean(top) and s['top1_rate'] > 0.7
    meta = run_team(short_synth, EngineConfig(scheduler='metadata', oracle=False)).summary()
    assert meta['payload_floats_per_step_by_m']['4'] == pytest.approx(4 + 2 * 12, abs=0.6)


@pytest.mark.slow
def test_compact_equals_full_over_the_paper_scenario(ds6):
    """The first 300 s of Dataset 6, synthetic 1 Hz (the paper scenario): estimates identical
    to 1e-12, every decision the same (a third of the dataset: over 1,200 decisions, every robot
    through its start-up, landmark updates and gated steps; the whole 900 s took 154 s of
    the suite for the same assertions)."""
    from dmv_sched.io.synthetic import synthesize_measurements

    ds = synthesize_measurements(ds6.slice(0.0, 300.0), 1.0, seed=0)
    kw = {'scheduler': 'local_exact', 'landmarks_for': (1, 2), 'oracle': False}
    full = run_team(ds, EngineConfig(belief_form='full', **kw))
    compact = run_team(ds, EngineConfig(belief_form='compact', **kw))
    assert len(full.decisions) > 1200
    assert [d.chosen for d in full.decisions] == [d.chosen for d in compact.decisions]
    _same_tracks(full, compact, 1e-12)
    assert compact.summary()['payload_floats_per_step'] < full.summary()['payload_floats_per_step']


def test_local_exact_diagnosis_swaps_one_ingredient(short_synth):
    from dmv_sched.evaluation.diagnose import local_exact_diagnosis

    d = local_exact_diagnosis(short_synth)
    assert d['ranked'] > 100
    # with j's own position estimate the merit is SG's up to the metadata's staleness
    assert d['first_choice_as_sg_est_pos_meta_cov'] > d['first_choice_as_sg_local_exact']
    assert d['first_choice_as_sg_est_pos_meta_cov'] > 0.95


@pytest.mark.parametrize('m', [3, 30])  # 30 > the fast path's 24 rows: the vectorized path
def test_dnn_predictor_equals_the_reference_path(m):
    rng = np.random.default_rng(m)
    R = MeasurementNoise().R
    own = Belief(np.array([0.3, -0.2, 1.0]), np.diag([0.02, 0.03, 0.01]), 1)
    cands = [
        Candidate(j, np.array([rng.uniform(0.5, 5), rng.uniform(-3, 3)]), R, rng.uniform(0.01, 1))
        for j in range(m)
    ]
    predict, sur = surrogate_predictor(default_model_path())  # the v1 trace model
    tj = np.array([c.trace for c in cands])
    F = build_features(sur.feature_spec, own.x, own.P, R, tj, np.array([c.z for c in cands]))
    np.testing.assert_allclose(predict(own, cands), sur.predict(F), rtol=1e-6)
