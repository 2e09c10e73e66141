"""Row-graph surrogates: features in the graph, ONNX vs scikit-learn, the guard and its fallback."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from dmv_sched.core.belief import Belief
from dmv_sched.core.scheduling import Candidate, LocalExact, MetadataHeuristic
from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import build_features, get_feature_spec, row_algebra
from dmv_sched.learning.rowfeatures import row_features, rows_from
from dmv_sched.learning.rowmodel import GuardedLearned, RowSurrogate
from dmv_sched.learning.schedulers import build_scheduler

pytest.importorskip('sklearn')
pytest.importorskip('onnx')

from dmv_sched.learning.training.rowgraph import export_row_graph  # noqa: E402


def _spd(rng, n, scale):
    A = rng.normal(size=(n, 3, 3))
    P = A @ A.transpose(0, 2, 1) + 0.05 * np.eye(3)
    return P * (scale / np.trace(P, axis1=1, axis2=2))[:, None, None]


def _inputs(rng, n, variant):
    x = np.c_[rng.normal(size=(n, 2)) * 3, rng.uniform(-math.pi, math.pi, n)]
    P = _spd(rng, n, 10 ** rng.uniform(-3, 1, n))
    Pj = _spd(rng, n, 10 ** rng.uniform(-3, 1, n))
    z = np.c_[rng.uniform(0.5, 8.0, n), rng.uniform(-math.pi, math.pi, n)]
    R = np.zeros((n, 2, 2))
    R[:, 0, 0] = rng.uniform(0.01, 0.1, n)
    R[:, 1, 1] = rng.uniform(0.002, 0.03, n)
    R[:, 0, 1] = R[:, 1, 0] = 0.2 * np.sqrt(R[:, 0, 0] * R[:, 1, 1])
    meta = (
        np.trace(Pj, axis1=1, axis2=2)
        if variant == 'trace'
        else np.stack([Pj[:, 0, 0], Pj[:, 0, 1], Pj[:, 1, 1]], axis=1)
    )
    return x, P, R, meta, z


@pytest.mark.parametrize('spec', ['los12', 'los_pc14'])
def test_row_algebra_computes_the_registered_features(spec):
    variant = get_feature_spec(spec).metadata
    x, P, R, meta, z = _inputs(np.random.default_rng(0), 500, variant)
    ref = build_features(spec, x, P, R, meta, z).astype(np.float64)  # float32 reference
    got = row_features(row_algebra(spec), rows_from(x, P, R, meta, z))
    assert got.shape == ref.shape
    assert np.allclose(got, ref, rtol=1e-6, atol=1e-6)


def _fit(spec, seed=0):
    """A small fitted pipeline on random rows, and the rows' features."""
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    variant = get_feature_spec(spec).metadata
    rng = np.random.default_rng(seed)
    x, P, R, meta, z = _inputs(rng, 3000, variant)
    rows = rows_from(x, P, R, meta, z)
    F = row_features(row_algebra(spec), rows)
    t = -np.abs(np.sin(F @ rng.normal(size=F.shape[1])))  # log(trace+ / trace-) <= 0
    pipe = Pipeline(
        [
            ('scaler', StandardScaler()),
            ('mlp', MLPRegressor(hidden_layer_sizes=(16, 16), max_iter=30, random_state=0)),
        ]
    )
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        pipe.fit(F, t)
    return pipe, rows, F, np.trace(P, axis1=1, axis2=2)


def _write(tmp_path, stem, spec, blob, ranges):
    """A row-graph model and a minimal version-2 card."""
    card = {
        'format': 'dmv_sched.surrogate_card',
        'card_version': 2,
        'model_file': f'{stem}.onnx',
        'sha256': hashlib.sha256(blob).hexdigest(),
        'features': get_feature_spec(spec).to_dict(),
        'target': {'transform': 'log_ratio'},
        'feature_ranges': ranges,
    }
    (tmp_path / f'{stem}.onnx').write_bytes(blob)
    (tmp_path / f'{stem}.json').write_text(json.dumps(card))
    return tmp_path / f'{stem}.onnx'


@pytest.fixture(scope='module', params=['los12', 'los_pc14'])
def model(request, tmp_path_factory):
    spec = request.param
    pipe, rows, F, prior = _fit(spec)
    ranges = {'min': F.min(axis=0).tolist(), 'max': F.max(axis=0).tolist()}
    blob = export_row_graph(pipe, row_algebra(spec), ranges)
    path = _write(tmp_path_factory.mktemp(spec), 'm', spec, blob, ranges)
    return spec, pipe, rows, F, prior, path


def test_onnx_graph_equals_scikit_learn(model):
    spec, pipe, rows, F, prior, path = model
    s = RowSurrogate.load(path)
    trace, excess = s.run(rows)
    expected = prior * np.exp(pipe.predict(F))
    assert np.max(np.abs(trace / expected - 1.0)) < 1e-12
    assert excess == 0.0  # the training rows lie inside their own ranges
    assert not s.outside(rows).any()


def test_the_graphs_per_row_guard_flags_the_rows_numpy_flags(model):
    spec, pipe, rows, F, prior, path = model
    s = RowSurrogate.load(path)
    assert s.per_row
    rng = np.random.default_rng(3)
    mixed = rows[:400].copy()
    far = rng.random(400) < 0.3
    mixed[far, 12] *= 10 ** rng.uniform(1.5, 3, far.sum())  # ranges beyond any trained on
    trace, excess = s.run_rows(mixed)
    assert excess.shape == (400,) and np.all(excess >= 0)
    assert np.array_equal(excess > 0, s.outside(mixed))
    assert (excess > 0).sum() >= far.sum() > 50
    ref, total = s.run(mixed)
    assert np.array_equal(trace, ref) and total == pytest.approx(excess.sum(), rel=1e-12)


def _candidates(rows, variant):
    out = []
    for k, r in enumerate(rows):
        R = np.array([[r[14], r[15]], [r[15], r[16]]])
        if variant == 'trace':
            out.append(Candidate(k + 1, r[12:14].copy(), R, float(r[17]), None))
        else:
            pc = r[17:20].copy()
            out.append(Candidate(k + 1, r[12:14].copy(), R, float(pc[0] + pc[2] + 0.01), pc))
    return out


def test_hot_path_equals_the_general_path_for_any_number_of_candidates(model):
    spec, pipe, rows, F, prior, path = model
    variant = get_feature_spec(spec).metadata
    sched = build_scheduler('dnn', model_path=path, metadata=variant)
    assert isinstance(sched, GuardedLearned) and sched.metadata == variant
    s = sched.surrogate
    for m in (1, 2, 4, 9, 64, 70):  # 70 > max_rows: the general path
        sub = rows[100 : 100 + m].copy()
        sub[:, :12] = sub[0, :12]  # one own belief for all candidates
        own = Belief(sub[0, :3], sub[0, 3:12].reshape(3, 3), 1)
        cands = _candidates(sub, variant)
        order, merit = sched.rank(own, cands, {}, 2)
        ref, _ = s.run(sub)
        assert np.allclose(merit, ref, rtol=1e-12)
        assert order == list(np.argsort(ref, kind='stable'))
    assert sched.counters['dnn_rankings'] == 6 and sched.counters['dnn_ood_candidates'] == 0


def test_candidates_outside_the_ranges_are_ranked_by_the_fallback_and_counted(model):
    spec, pipe, rows, F, prior, path = model
    variant = get_feature_spec(spec).metadata
    sched = build_scheduler('dnn', model_path=path, metadata=variant)
    sub = rows[:5].copy()
    sub[:, :12] = sub[0, :12]
    own = Belief(sub[0, :3], sub[0, 3:12].reshape(3, 3), 1)
    cands = _candidates(sub, variant)
    far = Candidate(99, np.array([1e4, 0.3]), cands[0].R, cands[0].trace, cands[0].position_cov)
    cands.insert(2, far)  # a range of 10 km: log_z_range far above the training range
    order, merit = sched.rank(own, cands, {}, 2)
    c = sched.counters
    assert (c['dnn_rankings'], c['dnn_ood_rankings'], c['dnn_ood_candidates']) == (1, 1, 1)
    assert c['dnn_candidates'] == 6
    if variant == 'trace':
        # the whole ranking is the metadata heuristic's (smallest trace(P_j-) first)
        assert order == MetadataHeuristic().rank(own, cands, {}, 2)[0]
    else:
        # the candidate outside gets the exact local merit, the others the model's
        exact = LocalExact().rank(own, cands, {}, 2)[1]
        assert merit[2] == pytest.approx(exact[2], rel=1e-12)
        ref, _ = sched.surrogate.run(np.delete(_rows_of(sched, own, cands), 2, axis=0))
        assert np.allclose(np.delete(merit, 2), ref, rtol=1e-12)
        assert order == list(np.argsort(merit, kind='stable'))
    # back inside: the model ranks again and nothing more is counted as outside
    sched.rank(own, cands[:2], {}, 2)
    assert sched.counters['dnn_ood_candidates'] == 1 and sched.counters['dnn_rankings'] == 2


def _rows_of(sched, own, cands):
    vals = sched.ranker.rows(own, cands)
    return np.array(vals, dtype=np.float64).reshape(len(cands), sched.surrogate.width)


def test_undefined_features_raise_naming_the_input(model):
    spec, pipe, rows, F, prior, path = model
    variant = get_feature_spec(spec).metadata
    sched = build_scheduler('dnn', model_path=path, metadata=variant)
    sub = rows[:3].copy()
    own = Belief(sub[0, :3], sub[0, 3:12].reshape(3, 3), 1)
    cands = _candidates(sub, variant)
    bad = Candidate(7, np.array([2.0, 0.1]), np.diag([-0.01, 0.01]), 0.5, cands[0].position_cov)
    with pytest.raises(LearningError, match='candidate row 1: feature .* is undefined'):
        sched.rank(own, [cands[0], bad], {}, 2)


def test_a_card_of_another_file_is_refused(model, tmp_path):
    spec, pipe, rows, F, prior, path = model
    other = tmp_path / 'x.onnx'
    other.write_bytes(path.read_bytes() + b'\0')
    (tmp_path / 'x.json').write_text(path.with_suffix('.json').read_text())
    with pytest.raises(LearningError, match='sha256'):
        RowSurrogate.load(other)
