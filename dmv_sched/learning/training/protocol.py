"""The held-out protocol: train on some scenario families, select on others, test on the rest.

This module owns the training run of the shipped surrogates and the figures that judge them
(the ``train`` extra: scikit-learn, onnx). Data come from engine decisions over the families
of :mod:`dmv_sched.learning.training.scenarios` (role ``train``); a model is exported as a row graph
(:mod:`dmv_sched.learning.training.rowgraph`) with the training split's feature ranges in its card;
it is judged by regression figures (R^2 of log trace, trace-space R^2, MAPE) and by its
decisions in engine runs (trace ratio to the exhaustive optimum) on ``val`` families for the
selection, and on ``test`` families for the final report only. It must not rank candidates
at run time (:mod:`dmv_sched.learning.rowmodel` does).

Seeds: training instances use seeds 0 .. n-1 of each training family, the regression figures
of a role its seeds 100 .. 100 + n - 1, and the decision figures seeds 1000 + k: a family
instance is never both trained on and judged.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import get_feature_spec, row_algebra
from dmv_sched.learning.rowfeatures import row_features, rows_from
from dmv_sched.learning.training.scenarios import families, family_samples, get_family

#: seed offsets of the protocol (see the module docstring)
TRAIN_SEED0, REGRESSION_SEED0, DECISION_SEED0 = 0, 100, 1000
CARD_FORMAT = 'dmv_sched.surrogate_card'
#: the train families of the shipped models; ``world-wide`` (the envelope of every setting,
#: issue 16's later step) is trained on only when named
DEFAULT_TRAIN_FAMILIES = ('ds6-early', 'world-small', 'world-camera', 'world-mixed')


@dataclass(frozen=True)
class ProtocolConfig:
    """One training run of the protocol.

    Attributes:
        features: feature set (must have a row algebra: ``los12``, ``los_pc14``).
        train_families: families trained on (default: :data:`DEFAULT_TRAIN_FAMILIES`).
        seeds: instances per training family (seeds 0 .. seeds - 1).
        schedulers: policies of the runs that make the data (run k: ``schedulers[k % n]``).
        stages: rankings of the greedy loop recorded per decision.
        hidden, learning_rate, batch_size, epochs, alpha: the MLP.
        patience: early stopping on the dev split (epochs without a new best; None: off).
        target: 'log_ratio' (log(trace+ / trace-)).
        seed: weight initialization, shuffling and the row subsample.
        jobs: processes of the data generation.
        duration_s: each data run covers its instance's first ``duration_s`` seconds (None:
            all of it).
        max_rows: at most this many rows are kept (whole ranking groups, a seeded draw; None:
            all).
    """

    features: str = 'los12'
    train_families: tuple[str, ...] | None = None
    seeds: int = 6
    schedulers: tuple[str, ...] = ('random', 'metadata', 'sg', 'local_exact')
    stages: int = 2
    hidden: tuple[int, ...] = (32, 32, 32)
    learning_rate: float = 0.01
    batch_size: int = 256
    epochs: int = 100
    alpha: float = 0.0
    patience: int | None = None
    target: str = 'log_ratio'
    seed: int = 0
    jobs: int = 2
    duration_s: float | None = None
    max_rows: int | None = None

    def family_names(self) -> list[str]:
        """The training families (default: :data:`DEFAULT_TRAIN_FAMILIES`)."""
        names = self.train_families or DEFAULT_TRAIN_FAMILIES
        for n in names:
            if get_family(n).role != 'train':
                raise LearningError(
                    f'family {n!r} has role {get_family(n).role!r}; only train families may '
                    'give training data (val selects, test reports)'
                )
        return list(names)


def sample_features(samples, spec) -> np.ndarray:
    """float64 (n, F) features of a SampleSet through the row algebra (the graph's math)."""
    spec = get_feature_spec(spec)
    alg = row_algebra(spec)
    if alg is None:
        raise LearningError(f'feature set {spec.name!r} has no row algebra; use los12, los_pc14')
    rows = rows_from(
        samples.x_i, samples.P_i, samples.R, samples.metadata(spec.metadata), samples.z
    )
    return row_features(alg, rows)


def regression_figures(y: np.ndarray, y_hat: np.ndarray) -> dict[str, float]:
    """R^2 of log trace and of trace, MAPE and median APE [%] of predictions ``y_hat``."""
    y = np.asarray(y, dtype=np.float64)
    p = np.asarray(y_hat, dtype=np.float64)
    ly, lp = np.log(y), np.log(p)
    ape = np.abs(p - y) / y * 100.0
    return {
        'n': int(y.size),
        'r2_log': float(1 - np.sum((ly - lp) ** 2) / np.sum((ly - ly.mean()) ** 2)),
        'r2': float(1 - np.sum((y - p) ** 2) / np.sum((y - y.mean()) ** 2)),
        'mape_pct': float(ape.mean()),
        'median_ape_pct': float(np.median(ape)),
    }


@dataclass
class Trained:
    """A trained, exported model: the pipeline, the graph, its card and the training time."""

    pipeline: object
    onnx_bytes: bytes
    card: dict
    timings: dict = field(default_factory=dict)

    def write(self, out_dir: str | Path, stem: str) -> Path:
        """``stem.onnx`` and ``stem.json`` in ``out_dir``; returns the .onnx path."""
        from dmv_sched.learning.training.train import write_model

        self.card['model_file'] = f'{stem}.onnx'
        return write_model(out_dir, stem, self.onnx_bytes, self.card)


def train_model(
    config: ProtocolConfig,
    *,
    log: Callable[[str], None] = print,
    progress: Callable[[str, int, int], None] | None = None,
    samples=None,
) -> Trained:
    """Generate the training data (unless ``samples`` is given), fit, export, card.

    ``progress(stage, done, total)`` is called during data generation ('data') and
    training ('epochs').
    """
    from dmv_sched.learning.training.rowgraph import export_row_graph
    from dmv_sched.learning.training.train import TrainConfig, fit_pipeline, model_card

    spec = get_feature_spec(config.features)
    names = config.family_names()
    t_data = 0.0
    if samples is None:
        samples, t_data = protocol_samples(config, progress, log)
    n_made = int(samples.meta.get('rows_made', len(samples)))
    X = sample_features(samples, spec)
    y = samples.y
    t = np.log(y / samples.trace_i)
    ok = np.isfinite(X).all(axis=1) & np.isfinite(t)
    if not ok.all():
        log(f'  dropped {int((~ok).sum())} samples with undefined features')
        X, t, y = X[ok], t[ok], y[ok]
    rng = np.random.default_rng(config.seed)
    perm = rng.permutation(len(t))
    n_dev = max(1, len(t) // 20)
    dev, train = perm[:n_dev], perm[n_dev:]
    tc = TrainConfig(
        hidden=config.hidden,
        learning_rate=config.learning_rate,
        batch_size=config.batch_size,
        epochs=config.epochs,
        alpha=config.alpha,
        target=config.target,
        seed=config.seed,
        patience=config.patience,
    )
    log(
        f'training {spec.name} ({spec.n_features} features) on {len(train)} samples '
        f'({len(dev)} dev): MLP {list(config.hidden)}, {config.epochs} epochs'
    )

    def fit_progress(epoch, history):
        if progress is not None:
            progress('epochs', epoch, config.epochs)

    pipe, history = fit_pipeline(X[train], t[train], tc, X[dev], t[dev], progress=fit_progress)
    ranges = {
        'min': [float(v) for v in X[train].min(axis=0)],
        'max': [float(v) for v in X[train].max(axis=0)],
    }
    blob = export_row_graph(pipe, row_algebra(spec), ranges, transform=config.target)
    # ONNX vs scikit-learn on the dev split, both from the same float64 features
    import onnxruntime as ort

    sess = ort.InferenceSession(blob, providers=['CPUExecutionProvider'])
    dev_rows = rows_from(
        samples.x_i[ok][dev],
        samples.P_i[ok][dev],
        samples.R[ok][dev],
        samples.metadata(spec.metadata)[ok][dev],
        samples.z[ok][dev],
    )
    onnx_trace = sess.run(['trace'], {'rows': dev_rows})[0][:, 0]
    sk_trace = np.exp(pipe.predict(X[dev]) + np.log(samples.trace_i[ok][dev]))
    agreement = float(np.max(np.abs(onnx_trace / sk_trace - 1.0)))
    dev_fig = regression_figures(y[dev], onnx_trace)
    log(
        f'  dev: R^2 log {dev_fig["r2_log"]:.4f}, R^2 {dev_fig["r2"]:.4f}, MAPE '
        f'{dev_fig["mape_pct"]:.2f} %; ONNX vs scikit-learn max rel. diff {agreement:.1e}'
    )
    fam_idx = samples.meta.get('family')
    data = {
        'source': 'families',
        'families': {
            n: {'role': get_family(n).role, 'summary': get_family(n).summary} for n in names
        },
        'seeds': [TRAIN_SEED0, TRAIN_SEED0 + config.seeds - 1],
        'policies': list(config.schedulers),
        'stages': config.stages,
        'duration_s': config.duration_s,
        'rows_made': int(n_made),
        'max_rows': config.max_rows,
        'n_samples': int(len(t)),
        'split': {'train': int(len(train)), 'dev': int(len(dev))},
        'samples_per_family': (
            {n: int((fam_idx[ok] == k).sum()) for k, n in enumerate(samples.meta['families'])}
            if fam_idx is not None
            else None
        ),
        'label': 'trace(P_i+) of dmv_sched.core.dmv.dmv_merit_batch at engine decisions',
        'dataset': 'MRCLAM_Dataset6' if any(n.startswith('ds6') for n in names) else None,
        'worlds': 'dmv_sched.sim.world (the world families)',
        'train_time_range_ns': _ds6_train_range(names),
    }
    card = model_card(
        spec=spec,
        config=tc,
        onnx_bytes=blob,
        model_file='',
        data=data,
        metrics={'dev': dev_fig, 'onnx_vs_sklearn_dev': {'max_rel_trace': agreement}},
        history=history,
        extra={'feature_ranges': ranges},
    )
    from dmv_sched.learning.rowmodel import ROW_CARD_VERSION, ROW_OUTPUTS, ROWS_INPUT

    card['card_version'] = ROW_CARD_VERSION
    card['onnx'] = {
        'input_name': ROWS_INPUT,
        'input_dtype': 'float64',
        'row_width': row_algebra(spec).width,
        'outputs': list(ROW_OUTPUTS),
        'guard': (
            'excess (N, 1): per row, the sum over features of max(0, |f - centre| / half-width - 1)'
        ),
    }
    card['normalization'] = 'StandardScaler of the training split, folded into the first layer'
    card['training']['data_wall_time_s'] = round(t_data, 1)
    return Trained(pipe, blob, card, {'data_s': t_data, 'fit_s': history.wall_time_s})


def protocol_samples(config: ProtocolConfig, progress=None, log=print):
    """(training SampleSet of ``config``, wall time [s]): the runs, then the row subsample.

    ``meta['rows_made']`` keeps the number of rows the runs made.
    """
    names = config.family_names()
    log(
        f'data: engine decisions of {len(names)} families x {config.seeds} seeds '
        f'({", ".join(names)}), policies {", ".join(config.schedulers)}'
        + ('' if config.duration_s is None else f', first {config.duration_s:g} s of each')
    )
    t0 = time.perf_counter()
    samples = family_samples(
        names,
        range(TRAIN_SEED0, TRAIN_SEED0 + config.seeds),
        schedulers=config.schedulers,
        stages=config.stages,
        jobs=config.jobs,
        progress=None if progress is None else (lambda d, n: progress('data', d, n)),
        duration_s=config.duration_s,
    )
    n_made = len(samples)
    samples = subsample_groups(samples, config.max_rows, config.seed)
    samples.meta['rows_made'] = n_made
    if len(samples) < n_made:
        log(f'  kept {len(samples)} of {n_made} rows (whole ranking groups, seed {config.seed})')
    return samples, time.perf_counter() - t0


def subsample_groups(samples, max_rows: int | None, seed: int):
    """At most ``max_rows`` rows of ``samples``: whole ranking groups, a seeded draw."""
    if max_rows is None or len(samples) <= max_rows:
        return samples
    groups, first, counts = np.unique(samples.group, return_index=True, return_counts=True)
    order = np.random.default_rng([int(seed), 7]).permutation(len(groups))
    keep_n = int(np.searchsorted(np.cumsum(counts[order]), max_rows, side='right'))
    keep = np.isin(samples.group, groups[order[:keep_n]])
    out = samples.subset(keep)
    out.meta = dict(samples.meta)
    if 'family' in out.meta:
        out.meta['family'] = np.asarray(samples.meta['family'])[keep]
    return out


def _ds6_train_range(names: list[str]) -> list[int] | None:
    """[first, last] ns of Dataset 6 the training families may draw windows from."""
    from dmv_sched.learning.training.scenarios import DS6_TRAIN_SPAN_S, _ds6

    if not any(n.startswith('ds6') for n in names):
        return None
    first, _ = _ds6().time_range()
    # integer ns (a float sum would round first's 19 digits)
    return [
        int(first) + round(DS6_TRAIN_SPAN_S[0] * 1e9),
        int(first) + round(DS6_TRAIN_SPAN_S[1] * 1e9),
    ]


def model_digest(path: str | Path) -> str:
    """Short sha256 of a model file (for reports)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]


def regression_samples(role: str, seeds: int = 2, jobs: int = 2):
    """Fresh decisions of ``role``'s families (seeds 100 ..), for :func:`regression_report`."""
    names = [f.name for f in families(role)]
    return family_samples(names, range(REGRESSION_SEED0, REGRESSION_SEED0 + seeds), jobs=jobs)


def regression_report(model_path: str | Path, role: str, seeds: int = 2, data=None) -> dict:
    """Per-family regression figures of the model on fresh decisions of ``role``'s families.

    ``data``: the :func:`regression_samples` of ``role`` (made here when None; pass them to
    judge several models on the same decisions without remaking them).
    """
    from dmv_sched.learning.rowmodel import RowSurrogate

    s = RowSurrogate.load(model_path)
    data = regression_samples(role, seeds) if data is None else data
    out = {}
    for k, n in enumerate(data.meta['families']):
        part = data.subset(data.meta['family'] == k)
        pred = s.predict_trace(part.x_i, part.P_i, part.R, part.metadata(s.metadata), part.z)
        out[n] = regression_figures(part.y, pred)
    return out


def _decision_job(args):
    fam, seed, label, model = args
    from dmv_sched.learning.training.scenarios import engine_config
    from dmv_sched.sim.engine import run_team

    inst = get_family(fam).instance(seed)
    name, _, variant = label.partition(':')
    kw = {'scheduler': name, 'q': 2, 'seed': seed}
    if name == 'dnn':
        kw['model_path'] = model
    if variant:
        kw['metadata_variant'] = variant
    res = run_team(inst.dataset, engine_config(inst, **kw))
    s = res.summary()
    keep = ('trace_ratio_to_optimal', 'rmse_position_m', 'agree_sg', 'decisions')
    out = {k: s.get(k) for k in keep}
    out.update({k: v for k, v in s.items() if k.startswith('guard_')})
    return (fam, seed, label), out


def decision_report(
    entries: dict[str, str | None],
    role: str | list[str],
    seeds: int = 5,
    *,
    jobs: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> dict:
    """Engine runs (oracle on) of every entry on ``seeds`` instances of each family.

    Args:
        entries: label -> model path (None: no model), labels ``NAME[:VARIANT]`` such as
            ``dnn``, ``dnn:position_cov``, ``metadata``, ``local_exact``, ``sg``.
        role: a role, or a list of family names.

    Returns:
        {family: {label: {'trace_ratio_to_optimal': mean, 'per_seed': [...], ...}}}.
    """
    import multiprocessing as mp

    names = [f.name for f in families(role)] if isinstance(role, str) else list(role)
    jobs_list = [
        (n, DECISION_SEED0 + k, label, model)
        for n in names
        for k in range(seeds)
        for label, model in entries.items()
    ]
    results = {}
    if jobs > 1:
        with mp.get_context('fork').Pool(jobs) as pool:
            for done, (key, val) in enumerate(pool.imap_unordered(_decision_job, jobs_list), 1):
                results[key] = val
                if progress is not None:
                    progress(done, len(jobs_list))
    else:
        for done, job in enumerate(jobs_list, 1):
            key, val = _decision_job(job)
            results[key] = val
            if progress is not None:
                progress(done, len(jobs_list))
    out: dict[str, dict] = {}
    for n in names:
        out[n] = {}
        for label in entries:
            runs = [results[(n, DECISION_SEED0 + k, label)] for k in range(seeds)]
            ratios = [r['trace_ratio_to_optimal'] for r in runs]
            fig = {
                'trace_ratio_to_optimal': float(np.mean(ratios)),
                'per_seed': [round(float(v), 5) for v in ratios],
                'rmse_position_m': float(np.mean([r['rmse_position_m'] for r in runs])),
                'decisions': int(sum(r['decisions'] for r in runs)),
            }
            g = [r for r in runs if 'guard_ood_candidates' in r]
            if g:
                fig['guard_rate'] = float(
                    sum(r['guard_ood_candidates'] for r in g)
                    / max(1, sum(r['guard_candidates'] for r in g))
                )
            out[n][label] = fig
    return out


def format_decisions(report: dict) -> str:
    """A Markdown table: one row per family, the trace ratio of every entry."""
    labels = list(next(iter(report.values())))
    lines = ['| family | ' + ' | '.join(f'`{lb}`' for lb in labels) + ' |']
    lines.append('|---|' + '---:|' * len(labels))
    for fam, row in report.items():
        cells = [f'{row[lb]["trace_ratio_to_optimal"]:.4f}' for lb in labels]
        lines.append(f'| {fam} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def card_json(card: dict) -> str:
    """The card as text (for logs)."""
    return json.dumps(card, indent=2, default=float)
