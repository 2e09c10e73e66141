"""Training of the trace surrogate and its export to ONNX (the optional ``train`` extra).

The model is the seed paper's Table II, as a scikit-learn pipeline

    Pipeline(StandardScaler, MLPRegressor(4 hidden layers x 14 ReLU, linear output))

trained by Adam (learning rate 0.01, mini-batches of 256) on the mean squared error for a
fixed 200 epochs (no early stopping). The whole pipeline is exported with skl2onnx, so the
feature normalization is part of the ONNX graph and a robot feeds raw features
(:mod:`dmv_sched.learning.features`) to :class:`~dmv_sched.learning.surrogate.Surrogate`.

Regression target (``TrainConfig.target``; the card's ``target.transform``):

- ``identity``: ``Y = trace(P_i+)``, the paper's;
- ``log``: ``log Y``;
- ``log_ratio``: ``log(Y / trace(P_i-))``, the log of the fraction of the prior trace that
  the update keeps (<= about 0). The traces span six decades; a squared error on ``Y``
  weighs only the largest ones, so the small traces of a well-localized robot are predicted
  with large relative errors. The loss is still the MSE, on the transformed target.

sklearn's ``loss_curve_`` is half the mean squared error (plus the L2 term); the histories
here report the MSE itself.

scikit-learn, skl2onnx and onnx are imported inside the functions that need them.
"""

from __future__ import annotations

import dataclasses
import json
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import FeatureSpec, get_feature_spec, prior_trace
from dmv_sched.learning.surrogate import CARD_FORMAT, INPUT_NAME, TARGET_TRANSFORMS

#: the paper's split of its 50,987 samples (train, dev, test)
PAPER_SPLIT = (40_987, 5_000, 5_000)
PAPER_SAMPLES = sum(PAPER_SPLIT)
CARD_VERSION = 1


@dataclass(frozen=True)
class TrainConfig:
    """Hyper-parameters of the MLP (defaults: the seed paper's Table II).

    Attributes:
        hidden: units of each hidden layer.
        learning_rate: Adam's initial (and constant) learning rate.
        batch_size: mini-batch size.
        epochs: passes over the training set (at most, with ``patience``).
        alpha: L2 penalty; 0, the paper's loss being the plain MSE.
        target: regression target, one of ``identity``, ``log``, ``log_ratio``.
        seed: seed of the weight initialization and the mini-batch shuffling.
        patience: early stopping: stop after this many epochs without a new best dev loss
            and keep the best epoch's weights (needs a dev split); None: run every epoch.

    """

    hidden: tuple[int, ...] = (14, 14, 14, 14)
    learning_rate: float = 0.01
    batch_size: int = 256
    epochs: int = 200
    alpha: float = 0.0
    target: str = 'log_ratio'
    seed: int = 0
    patience: int | None = None

    def __post_init__(self) -> None:
        """Validate."""
        if self.target not in TARGET_TRANSFORMS:
            msg = f'target {self.target!r} is not one of {TARGET_TRANSFORMS}'
            raise LearningError(msg)
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise LearningError(f'hidden layers {self.hidden!r} must be positive unit counts')
        if self.epochs < 1 or self.batch_size < 1 or not self.learning_rate > 0:
            msg = (
                f'epochs {self.epochs!r}, batch size {self.batch_size!r} and learning rate '
                f'{self.learning_rate!r} must be positive'
            )
            raise LearningError(msg)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready form for the model card."""
        out = dataclasses.asdict(self)
        out['hidden'] = list(self.hidden)
        out.update(
            activation='relu',
            output='linear',
            solver='adam',
            loss='mse',
            early_stopping=self.patience is not None,
            shuffle=True,
            scaler='StandardScaler',
        )
        return out


def n_parameters(n_features: int, hidden: tuple[int, ...]) -> int:
    """Weights and biases of a fully connected MLP with one output."""
    sizes = (n_features, *hidden, 1)
    return sum((a + 1) * b for a, b in zip(sizes[:-1], sizes[1:], strict=True))


def encode_target(transform: str, y: np.ndarray, features: np.ndarray, spec) -> np.ndarray:
    """Regression target of labels ``y = trace(P_i+)`` under ``transform``."""
    y = np.asarray(y, dtype=np.float64)
    if transform == 'identity':
        return y
    if not (y > 0).all():
        raise LearningError(f'the {transform!r} target needs trace(P_i+) > 0; min is {y.min()!r}')
    if transform == 'log':
        return np.log(y)
    if transform == 'log_ratio':
        return np.log(y / prior_trace(spec, features))
    raise LearningError(f'target {transform!r} is not one of {TARGET_TRANSFORMS}')


def decode_target(transform: str, t: np.ndarray, features: np.ndarray, spec) -> np.ndarray:
    """``trace(P_i+)`` from a model output ``t`` (the inverse of :func:`encode_target`)."""
    t = np.asarray(t, dtype=np.float64).reshape(-1)
    if transform == 'identity':
        return t
    if transform == 'log':
        return np.exp(t)
    if transform == 'log_ratio':
        return prior_trace(spec, features) * np.exp(t)
    raise LearningError(f'target {transform!r} is not one of {TARGET_TRANSFORMS}')


def regression_metrics(y_true: np.ndarray, y_pred: np.ndarray) -> dict[str, float]:
    """R^2, MAPE [%], median APE [%], RMSE [m^2+rad^2] and R^2 of the logs."""
    y = np.asarray(y_true, dtype=np.float64)
    p = np.asarray(y_pred, dtype=np.float64)
    ss_res = float(np.sum((y - p) ** 2))
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    ape = np.abs(p - y) / np.abs(y)
    out = {
        'n': int(y.size),
        'r2': 1.0 - ss_res / ss_tot if ss_tot > 0 else float('nan'),
        'mape_pct': float(100.0 * ape.mean()),
        'median_ape_pct': float(100.0 * np.median(ape)),
        'p95_ape_pct': float(100.0 * np.percentile(ape, 95)),
        'rmse': float(np.sqrt(ss_res / y.size)),
    }
    if (y > 0).all() and (p > 0).all():
        ly, lp = np.log(y), np.log(p)
        out['r2_log'] = float(1.0 - np.sum((ly - lp) ** 2) / np.sum((ly - ly.mean()) ** 2))
    return out


def selection_metrics(y_true: np.ndarray, y_pred: np.ndarray, group: np.ndarray) -> dict:
    """How often the predicted best candidate of a group is the true best (smallest trace).

    Groups are the candidates of one robot at one step (``group`` ids); groups with one
    candidate are skipped. ``regret_pct`` is the mean excess of the chosen candidate's true
    ``trace(P_i+)`` over the best one's, in percent of the best.
    """
    y = np.asarray(y_true, dtype=np.float64)
    p = np.asarray(y_pred, dtype=np.float64)
    g = np.asarray(group)
    order = np.argsort(g, kind='stable')
    g, y, p = g[order], y[order], p[order]
    starts = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    ends = np.r_[starts[1:], g.size]
    hits, regrets = [], []
    for a, b in zip(starts, ends, strict=True):
        if b - a < 2:
            continue
        best = a + int(np.argmin(y[a:b]))
        chosen = a + int(np.argmin(p[a:b]))
        hits.append(best == chosen)
        regrets.append((y[chosen] - y[best]) / y[best])
    if not hits:
        return {'groups': 0}
    return {
        'groups': len(hits),
        'top1_accuracy': float(np.mean(hits)),
        'regret_pct': float(100.0 * np.mean(regrets)),
    }


def make_pipeline(config: TrainConfig):
    """Unfitted ``Pipeline(StandardScaler, MLPRegressor)`` of ``config``."""
    from sklearn.neural_network import MLPRegressor
    from sklearn.pipeline import Pipeline
    from sklearn.preprocessing import StandardScaler

    mlp = MLPRegressor(
        hidden_layer_sizes=tuple(int(h) for h in config.hidden),
        activation='relu',
        solver='adam',
        alpha=config.alpha,
        batch_size=config.batch_size,
        learning_rate='constant',
        learning_rate_init=config.learning_rate,
        max_iter=config.epochs,
        shuffle=True,
        random_state=config.seed,
        tol=0.0,
        n_iter_no_change=10**9,
        early_stopping=False,
    )
    return Pipeline([('scaler', StandardScaler()), ('mlp', mlp)])


@dataclass
class History:
    """Per-epoch losses (MSE on the transformed target) and the wall time [s]."""

    train_mse: list[float] = field(default_factory=list)
    dev_mse: list[float] = field(default_factory=list)
    wall_time_s: float = 0.0
    best_epoch: int | None = None


def fit_pipeline(
    X: np.ndarray,
    t: np.ndarray,
    config: TrainConfig,
    X_dev: np.ndarray | None = None,
    t_dev: np.ndarray | None = None,
    progress: Callable[[int, History], None] | None = None,
):
    """Fit the pipeline epoch by epoch on features ``X`` and transformed targets ``t``.

    The scaler is fitted once on ``X``; then ``MLPRegressor.partial_fit`` makes one shuffled
    pass of mini-batches per epoch (Adam's state carries over), so the dev loss can be
    recorded after every epoch and progress reported.

    Returns:
        (fitted pipeline, :class:`History`).

    """
    X = np.asarray(X, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if not (np.isfinite(X).all() and np.isfinite(t).all()):
        raise LearningError('training features or targets contain NaN or inf')
    pipe = make_pipeline(config)
    scaler, mlp = pipe.named_steps['scaler'], pipe.named_steps['mlp']
    start = time.perf_counter()
    Xs = scaler.fit_transform(X)
    Xd = scaler.transform(np.asarray(X_dev, dtype=np.float64)) if X_dev is not None else None
    history = History()
    patience = config.patience if Xd is not None else None
    best: tuple[float, int, list, list] | None = None
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', category=UserWarning)
        for epoch in range(config.epochs):
            mlp.partial_fit(Xs, t)
            history.train_mse.append(2.0 * float(mlp.loss_curve_[-1]))
            if Xd is not None:
                history.dev_mse.append(float(np.mean((mlp.predict(Xd) - t_dev) ** 2)))
            history.wall_time_s = time.perf_counter() - start
            if progress is not None:
                progress(epoch + 1, history)
            if patience is not None:
                if best is None or history.dev_mse[-1] < best[0]:
                    coefs = [w.copy() for w in mlp.coefs_]
                    best = (history.dev_mse[-1], epoch, coefs, [b.copy() for b in mlp.intercepts_])
                elif epoch - best[1] >= patience:
                    break
    if best is not None:  # the best epoch's weights (early stopping)
        mlp.coefs_, mlp.intercepts_ = best[2], best[3]
        history.best_epoch = best[1] + 1
    history.wall_time_s = time.perf_counter() - start
    return pipe, history


def export_onnx(pipe, n_features: int) -> bytes:
    """The fitted pipeline as a serialized ONNX model, input float32 ``features`` [N, F]."""
    from skl2onnx import convert_sklearn
    from skl2onnx.common.data_types import FloatTensorType

    try:
        model = convert_sklearn(
            pipe,
            name='dmv_sched_surrogate_trace',
            initial_types=[(INPUT_NAME, FloatTensorType([None, int(n_features)]))],
            doc_string='trace(P_i+) surrogate of a DMV update (dmv_sched)',
        )
    except Exception as err:  # skl2onnx raises many types
        raise LearningError(f'skl2onnx cannot export the pipeline: {err}') from err
    return model.SerializeToString()


def onnx_raw_outputs(onnx_bytes: bytes, X: np.ndarray) -> np.ndarray:
    """Raw graph outputs (transformed target) of ``X`` (cast to float32), float64 (m,)."""
    import onnxruntime as ort

    session = ort.InferenceSession(onnx_bytes, providers=['CPUExecutionProvider'])
    out = session.run(None, {INPUT_NAME: np.ascontiguousarray(X, dtype=np.float32)})[0]
    return np.asarray(out, dtype=np.float64).reshape(-1)


def onnx_agreement(onnx_bytes: bytes, pipe, X: np.ndarray) -> dict[str, float]:
    """Largest ONNX-vs-sklearn difference on ``X``, both fed the same float32 values.

    ``max_abs_output`` compares the raw outputs (transformed target), ``max_rel_trace`` the
    decoded traces relative to sklearn's (the transforms are monotone, so for ``log`` and
    ``log_ratio`` the relative trace error is about the absolute output error).
    """
    X32 = np.ascontiguousarray(X, dtype=np.float32)
    ref = pipe.predict(X32.astype(np.float64))
    got = onnx_raw_outputs(onnx_bytes, X32)
    return {'n': int(X32.shape[0]), 'max_abs_output': float(np.max(np.abs(got - ref)))}


def model_card(
    *,
    spec: FeatureSpec,
    config: TrainConfig,
    onnx_bytes: bytes,
    model_file: str,
    data: dict,
    metrics: dict,
    history: History,
    extra: dict | None = None,
) -> dict:
    """The JSON model card of a trained surrogate."""
    import hashlib
    import platform

    import onnxruntime
    import skl2onnx
    import sklearn

    card = {
        'format': CARD_FORMAT,
        'card_version': CARD_VERSION,
        'model_file': model_file,
        'sha256': hashlib.sha256(onnx_bytes).hexdigest(),
        'onnx': {'input_name': INPUT_NAME, 'input_dtype': 'float32', 'n_features': spec.n_features},
        'target': {
            'name': 'trace(P_i+)',
            'units': 'm^2 + rad^2',
            'transform': config.target,
        },
        'features': spec.to_dict(),
        'normalization': 'StandardScaler of the training split, inside the ONNX graph',
        'data': data,
        'hyperparameters': config.to_dict(),
        'n_parameters': n_parameters(spec.n_features, config.hidden),
        'metrics': metrics,
        'training': {
            'wall_time_s': round(history.wall_time_s, 2),
            'final_train_mse': history.train_mse[-1] if history.train_mse else None,
            'final_dev_mse': history.dev_mse[-1] if history.dev_mse else None,
            'epochs_run': len(history.train_mse),
            'best_epoch': history.best_epoch,
            'best_dev_mse': min(history.dev_mse) if history.dev_mse else None,
            'n_jobs': 1,
        },
        'versions': {
            'python': platform.python_version(),
            'numpy': np.__version__,
            'scikit-learn': sklearn.__version__,
            'skl2onnx': skl2onnx.__version__,
            'onnxruntime': onnxruntime.__version__,
        },
    }
    if extra:
        card.update(extra)
    return card


def write_model(out_dir: str | Path, stem: str, onnx_bytes: bytes, card: dict) -> Path:
    """Write ``stem.onnx`` and ``stem.json`` into ``out_dir``; returns the .onnx path."""
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        model_path = out / f'{stem}.onnx'
        model_path.write_bytes(onnx_bytes)
        (out / f'{stem}.json').write_text(json.dumps(card, indent=2) + '\n', encoding='utf-8')
    except OSError as err:
        raise LearningError(f'cannot write the model to {str(out)!r}: {err}') from err
    return model_path


def split_indices(n_total: int, split: tuple[int, int, int]) -> tuple[slice, slice, slice]:
    """Consecutive train / dev / test slices (samples are generated in random order)."""
    n_train, n_dev, n_test = split
    if min(split) < 1 or sum(split) != n_total:
        msg = f'split {split} must be three positive sizes summing to the {n_total} samples'
        raise LearningError(msg)
    return slice(0, n_train), slice(n_train, n_train + n_dev), slice(n_train + n_dev, n_total)


def scaled_split(n_samples: int) -> tuple[int, int, int]:
    """The paper's split proportions (about 80.4 / 9.8 / 9.8 %) for ``n_samples``."""
    if n_samples == PAPER_SAMPLES:
        return PAPER_SPLIT
    n_dev = max(1, round(n_samples * PAPER_SPLIT[1] / PAPER_SAMPLES))
    n_test = max(1, round(n_samples * PAPER_SPLIT[2] / PAPER_SAMPLES))
    n_train = n_samples - n_dev - n_test
    if n_train < 1:
        raise LearningError(f'{n_samples} samples are too few to split; give at least 3')
    return n_train, n_dev, n_test


@dataclass
class TrainResult:
    """Outcome of :func:`train_surrogate`.

    Attributes:
        pipeline: the fitted scikit-learn pipeline.
        onnx_bytes: its ONNX export.
        card: the model card.
        history: per-epoch losses.
        predictions: split name -> (y, y_hat, group) of the test split and the disjoint
            time range (ONNX predictions, decoded to trace(P_i+)).
        paths: written files (model, card, plots) by role.

    """

    pipeline: object
    onnx_bytes: bytes
    card: dict
    history: History
    predictions: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]
    paths: dict[str, Path] = field(default_factory=dict)


def evaluate(onnx_bytes: bytes, spec, transform: str, samples) -> tuple[dict, np.ndarray]:
    """Metrics of the ONNX model on ``samples`` (regression and selection); and y_hat.

    The selection metrics come with those of the metadata heuristic (smallest trace(P_j-)
    first) as ``heuristic_top1_accuracy`` and ``heuristic_regret_pct``.
    """
    X = samples.features(spec)
    y_hat = decode_target(transform, onnx_raw_outputs(onnx_bytes, X), X, spec)
    metrics = regression_metrics(samples.y, y_hat)
    metrics.update(selection_metrics(samples.y, y_hat, samples.group))
    # baseline: the metadata heuristic, choose the teammate of smallest trace(P_j-)
    heuristic = selection_metrics(samples.y, samples.trace_j, samples.group)
    metrics['heuristic_top1_accuracy'] = heuristic.get('top1_accuracy')
    metrics['heuristic_regret_pct'] = heuristic.get('regret_pct')
    return metrics, y_hat


def train_surrogate(
    dataset,
    *,
    n_samples: int = PAPER_SAMPLES,
    seed: int = 0,
    features: str = 'los12',
    config: TrainConfig | None = None,
    train_fraction: float = 0.7,
    n_eval: int = 5_000,
    source: str = 'synthetic',
    distribution=None,
    engine_stages: int = 1,
    out_dir: str | Path | None = None,
    stem: str = 'surrogate_trace',
    plots_dir: str | Path | None = None,
    card_extra: dict | None = None,
    log: Callable[[str], None] = print,
    log_every: int = 10,
) -> TrainResult:
    """Generate data, train, export, evaluate and (optionally) write the model and plots.

    Data: ``n_samples`` samples from the first ``train_fraction`` of the dataset's time
    range, split like the paper (40,987 / 5,000 / 5,000 for the default size); plus
    ``n_eval`` samples from the rest of the time range (seed ``seed + 1``), the disjoint
    evaluation. Metrics are those of the exported ONNX model.

    Args:
        dataset: a :class:`dmv_sched.io.utias.Dataset`.
        n_samples, seed, features, source, distribution, engine_stages: see
            :func:`~dmv_sched.learning.training.datagen.generate_samples`.
        config: hyper-parameters (default :class:`TrainConfig`, seeded with ``seed``).
        train_fraction: share of the time range the model is trained on.
        n_eval: samples of the disjoint time range (0: skip).
        out_dir: where ``stem.onnx`` and ``stem.json`` go; None: write nothing.
        plots_dir: where ``stem_scatter.png`` (Fig. 8) goes; None: no plot.
        card_extra: more top-level entries of the model card.
        log: progress sink.
        log_every: epochs between progress lines.

    """
    from dmv_sched.learning.training.datagen import generate_samples, time_split

    spec = get_feature_spec(features)
    config = config or TrainConfig(seed=seed)
    train_range, eval_range = time_split(dataset, train_fraction)
    split = scaled_split(int(n_samples))

    def gen_progress(done: int, total: int) -> None:
        log(f'  samples {done}/{total}')

    log(
        f'generating {n_samples} samples from {dataset.name} ({source} measurements), '
        f'time range [{train_range[0]}, {train_range[1]}) ns, seed {seed}'
    )
    samples = generate_samples(
        dataset,
        n_samples,
        seed,
        train_range,
        source=source,
        distribution=distribution,
        engine_stages=engine_stages,
        progress=gen_progress,
    )
    log(f'  done in {samples.meta["wall_time_s"]:.1f} s ({samples.meta["groups"]} steps)')
    s_train, s_dev, s_test = split_indices(len(samples), split)
    X = samples.features(spec)
    t = encode_target(config.target, samples.y, X, spec)

    def fit_progress(epoch: int, history: History) -> None:
        if epoch % log_every == 0 or epoch == config.epochs or epoch == 1:
            log(
                f'  epoch {epoch:3d}/{config.epochs}: train MSE {history.train_mse[-1]:.4e}, '
                f'dev MSE {history.dev_mse[-1]:.4e} ({history.wall_time_s:.1f} s)'
            )

    log(
        f'training {spec.name} ({spec.n_features} features) -> {config.target} target: '
        f'MLP {list(config.hidden)}, lr {config.learning_rate}, batch {config.batch_size}, '
        f'{config.epochs} epochs, split {split}'
    )
    pipe, history = fit_pipeline(
        X[s_train], t[s_train], config, X[s_dev], t[s_dev], progress=fit_progress
    )
    onnx_bytes = export_onnx(pipe, spec.n_features)
    agreement = onnx_agreement(onnx_bytes, pipe, X[s_test])
    metrics: dict[str, object] = {}
    predictions = {}
    for name, sl in (('dev', s_dev), ('test', s_test)):
        part = samples.subset(sl)
        metrics[name], y_hat = evaluate(onnx_bytes, spec, config.target, part)
        predictions[name] = (part.y, y_hat, part.group)
    eval_meta = None
    if n_eval > 0:
        log(
            f'generating {n_eval} samples of the disjoint time range [{eval_range[0]}, '
            f'{eval_range[1]}) ns, seed {seed + 1}'
        )
        held = generate_samples(
            dataset,
            n_eval,
            seed + 1,
            eval_range,
            source=source,
            distribution=distribution,
            engine_stages=engine_stages,
        )
        metrics['disjoint_time'], y_hat = evaluate(onnx_bytes, spec, config.target, held)
        predictions['disjoint_time'] = (held.y, y_hat, held.group)
        eval_meta = {k: held.meta[k] for k in ('n', 'seed', 'time_range_ns', 'groups')}
    metrics['onnx_vs_sklearn_test'] = agreement
    for name in ('test', 'disjoint_time'):
        if name in metrics:
            m = metrics[name]
            log(
                f'{name}: R^2 {m["r2"]:.4f}, MAPE {m["mape_pct"]:.2f} %, RMSE {m["rmse"]:.4g}, '
                f'top-1 {m.get("top1_accuracy", float("nan")):.3f}'
            )
    log(f'ONNX vs sklearn on the test split: max |diff| {agreement["max_abs_output"]:.2e}')
    data = {
        'dataset': dataset.name,
        'source_meta': {k: v for k, v in getattr(dataset, 'meta', {}).items() if k != 'source'},
        'n_samples': len(samples),
        'split': {'train': split[0], 'dev': split[1], 'test': split[2]},
        'seed': seed,
        'train_fraction': train_fraction,
        'train_time_range_ns': list(train_range),
        'eval_time_range_ns': list(eval_range),
        'disjoint_eval': eval_meta,
        'generation': {k: v for k, v in samples.meta.items() if k != 'dataset'},
    }
    X_train = X[s_train].astype(np.float64)
    ranges = {
        'min': [float(v) for v in X_train.min(axis=0)],
        'max': [float(v) for v in X_train.max(axis=0)],
    }
    card = model_card(
        spec=spec,
        config=config,
        onnx_bytes=onnx_bytes,
        model_file=f'{stem}.onnx',
        data=data,
        metrics=metrics,
        history=history,
        extra={'feature_ranges': ranges, **(card_extra or {})},
    )
    result = TrainResult(pipe, onnx_bytes, card, history, predictions)
    if out_dir is not None:
        result.paths['model'] = write_model(out_dir, stem, onnx_bytes, card)
        result.paths['card'] = result.paths['model'].with_suffix('.json')
        log(f'wrote {result.paths["model"]} and {result.paths["card"]}')
    if plots_dir is not None:
        from dmv_sched.learning.training.plots import plot_scatter

        head = f'test split (first {train_fraction:.0%} of the time)'
        panels = [(head, *predictions['test'][:2], metrics['test'])]
        if 'disjoint_time' in predictions:
            panels.append(
                (
                    f'disjoint time range (last {1 - train_fraction:.0%})',
                    *predictions['disjoint_time'][:2],
                    metrics['disjoint_time'],
                )
            )
        result.paths['scatter'] = plot_scatter(panels, Path(plots_dir) / f'{stem}_scatter.png')
        log(f'wrote {result.paths["scatter"]}')
    return result


__all__ = [
    'PAPER_SAMPLES',
    'PAPER_SPLIT',
    'TrainResult',
    'evaluate',
    'train_surrogate',
    'History',
    'TrainConfig',
    'decode_target',
    'encode_target',
    'export_onnx',
    'fit_pipeline',
    'get_feature_spec',
    'make_pipeline',
    'model_card',
    'n_parameters',
    'onnx_agreement',
    'regression_metrics',
    'scaled_split',
    'selection_metrics',
    'split_indices',
    'write_model',
]
