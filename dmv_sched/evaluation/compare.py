"""Scheduler comparison over seeds: the engine of ``dmv-sched evaluate``.

:func:`evaluate` runs :func:`~dmv_sched.sim.engine.run_team` once per
(scheduler, seed) and aggregates the figures of :meth:`RunResult.summary` into
mean and spread (sample standard deviation) over seeds.

What a seed changes (seeds are 0 .. N-1):

- with synthetic inter-robot measurements, the noise draw of
  :func:`~dmv_sched.io.synthetic.synthesize_measurements` (``seed=k``) and the
  seed of the ``random`` scheduler, so every scheduler runs N times on the
  same N measurement streams;
- on the dataset's real measurements only the ``random`` scheduler's seed; the
  other schedulers are deterministic and run once (their spread is 0 and
  ``runs`` says 1).

The JSON report (:func:`evaluate`'s first return value) has, per scheduler under
``"schedulers"``, the mean of every numeric summary figure
(``rmse_position_m``, ``rmse_heading_rad``, ``nees_in_band``,
``payload_floats_per_step``, ``bytes_per_step``, ``sched_cpu_us_per_decision``,
``trace_ratio_to_optimal``, ``agree_sg``, ``agree_optimal``, ...), ``"spread"``
with their standard deviations, ``"per_robot"`` RMSE/NEES means and
``"per_seed"`` figures; and top level ``"surrogate"`` with the R^2 of the
predicted vs actual trace(P_i+) over the decisions ``dnn`` made.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from dmv_sched.core.measurement import LANDMARK_NOISE, MeasurementNoise
from dmv_sched.core.motion import MotionNoise
from dmv_sched.core.scheduling import SCHEDULER_NAMES
from dmv_sched.evaluation.errors import EvaluationError
from dmv_sched.sim.engine import EngineConfig, _r2, run_team, start_time
from dmv_sched.sim.errors import SimError

#: Figures of a run summary aggregated over seeds (mean and spread).
FIGURES = (
    'rmse_position_m',
    'rmse_heading_rad',
    'nees_mean',
    'nees_in_band',
    'payload_floats_per_step',
    'bytes_per_step',
    'belief_requests_per_step',
    'round_trips_per_step',
    'request_rounds_per_step',
    'guard_rate',
    'sched_cpu_us_per_decision',
    'trace_ratio_to_optimal',
    'trace_ratio_to_optimal_clear',
    'agree_sg',
    'agree_optimal',
    'agree_sg_clear',
    'agree_optimal_clear',
    'clear_decisions',
    'gated_decisions',
    'top1_rate',
    'decisions',
    'candidates_per_decision',
    'merit_r2',
    'wall_s',
)


#: Figures that are {m: value} dicts (aggregated per key m).
BY_M_FIGURES = ('payload_floats_per_step_by_m', 'decisions_by_m')


@dataclass(frozen=True)
class Entry:
    """One scheduler configuration of a comparison, parsed from its label.

    Label syntax: ``NAME[:OPTION]...`` with NAME one of :data:`SCHEDULER_NAMES` and
    options ``trace`` / ``position_cov`` (metadata variant), ``full`` / ``compact``
    (belief form), ``model=PATH`` or ``model=STEM`` (a shipped model, e.g.
    ``model=surrogate_paper16``; ``dnn`` only). E.g. ``local_exact:compact``,
    ``dnn:position_cov``, ``dnn:model=surrogate_paper16``.

    Attributes:
        label: the text, the entry's key in reports.
        name: the scheduler.
        metadata_variant, belief_form, model: None where the label does not say.
    """

    label: str
    name: str
    metadata_variant: str | None = None
    belief_form: str | None = None
    model: str | None = None


def parse_entry(label: str) -> Entry:
    """The :class:`Entry` of ``label`` (EvaluationError naming what is wrong)."""
    name, *opts = label.strip().split(':')
    if name not in SCHEDULER_NAMES:
        raise EvaluationError(
            f'unknown scheduler(s) {name!r} (in {label!r}); '
            f'choose from {", ".join(SCHEDULER_NAMES)}'
        )
    variant = form = model = None
    for opt in opts:
        if opt in ('trace', 'position_cov'):
            variant = opt
        elif opt in ('full', 'compact'):
            form = opt
        elif opt.startswith('model=') and name == 'dnn' and len(opt) > 6:
            model = _resolve_model(opt[6:])
        else:
            raise EvaluationError(
                f'scheduler option {opt!r} in {label!r} is not one of trace, position_cov, '
                'full, compact, model=PATH (dnn only)'
            )
    return Entry(label.strip(), name, variant, form, model)


def _resolve_model(text: str) -> str:
    """A model path, or the stem of a shipped model (``surrogate_paper16``)."""
    if '/' in text or text.endswith('.onnx'):
        return text
    from dmv_sched.learning.surrogate import default_model_path

    return str(default_model_path(f'{text}.onnx'))


@dataclass(frozen=True)
class Comparison:
    """What to compare.

    Attributes:
        schedulers: scheduler labels (:class:`Entry`: a name of :data:`SCHEDULER_NAMES`,
            optionally with options), run in this order.
        q: measurement budget per step (>= 1).
        seeds: number of seeds N (>= 1); seeds are 0 .. N-1.
        synthetic_rate_hz: synthesize inter-robot measurements at this rate (None: real ones).
        sensing_range_m: maximum distance of a synthesized measurement (None: unlimited).
        landmarks_for: robots fusing landmark measurements.
        motion_noise, meas_noise, landmark_noise: the filter's noise models.
        model_path: ONNX surrogate for ``dnn`` (None: the shipped one of its variant).
        belief_form: 'full' or 'compact' belief transfers (unless a label says).
        metadata_variant: 'trace' or 'position_cov' for every scheduler (a scheduler
            reading the other is refused); None: each reads its own (unless a label says).
        oracle: compute the per-decision references (SG, optimal, true merits).
        jobs: worker processes (1: in this process).
        tum_dir: write each run's per-robot estimate and ground truth as TUM files into
            ``tum_dir/<scheduler>_seed<k>/`` (:func:`dmv_sched.sim.trajectories.write_team_tum`;
            ':' of a label becomes '-'); None: do not.
        bag_output: write each run as an MCAP bag ``bag_output/<scheduler>_seed<k>/``
            (:func:`dmv_sched.sim.trajectories.write_team_bag`; ``dmv-sched render``).
    """

    schedulers: tuple[str, ...]
    q: int = 2
    seeds: int = 1
    synthetic_rate_hz: float | None = None
    sensing_range_m: float | None = None
    landmarks_for: tuple[int, ...] = ()
    motion_noise: MotionNoise = field(default_factory=MotionNoise)
    meas_noise: MeasurementNoise = field(default_factory=MeasurementNoise)
    landmark_noise: MeasurementNoise | None = LANDMARK_NOISE
    model_path: str | None = None
    belief_form: str = 'full'
    metadata_variant: str | None = None
    oracle: bool = True
    jobs: int = 1
    tum_dir: str | None = None
    bag_output: str | None = None

    def __post_init__(self) -> None:
        """Validate names and counts, naming the bad value."""
        check_schedulers(self.schedulers)
        if not isinstance(self.q, int) or self.q < 1:
            raise EvaluationError(
                f'--q must be an integer >= 1 (measurements per step); got {self.q!r}'
            )
        if not isinstance(self.seeds, int) or self.seeds < 1:
            raise EvaluationError(f'--seeds must be an integer >= 1; got {self.seeds!r}')
        if self.jobs < 1:
            raise EvaluationError(f'--jobs must be >= 1; got {self.jobs!r}')
        if self.synthetic_rate_hz is not None and not (
            math.isfinite(self.synthetic_rate_hz) and self.synthetic_rate_hz > 0
        ):
            raise EvaluationError(
                f'--synthetic-rate must be > 0 Hz; got {self.synthetic_rate_hz!r}'
            )
        if self.metadata_variant not in (None, 'trace', 'position_cov'):
            raise EvaluationError(
                f"--metadata-variant must be 'trace' or 'position_cov'; got "
                f'{self.metadata_variant!r}'
            )
        for label in self.schedulers:  # variant mismatches fail here, before any data loads
            self.engine_config(label, 0)

    def engine_config(self, scheduler: str, seed: int) -> EngineConfig:
        """The engine configuration of one run of the entry labelled ``scheduler``.

        Raises EvaluationError when the entry's scheduler reads another metadata variant
        than the one given (``metadata_variant`` or the label's).
        """
        e = parse_entry(scheduler)
        if (
            e.metadata_variant
            and self.metadata_variant
            and e.metadata_variant != (self.metadata_variant)
        ):
            raise EvaluationError(
                f'{e.label!r} asks for {e.metadata_variant!r} metadata but --metadata-variant '
                f'is {self.metadata_variant!r}'
            )
        try:
            return self._engine_config(e, seed)
        except SimError as err:  # translated at the boundary of the evaluation
            raise EvaluationError(str(err)) from err

    def _engine_config(self, e: Entry, seed: int) -> EngineConfig:
        return EngineConfig(
            scheduler=e.name,
            q=self.q,
            seed=seed,
            landmarks_for=self.landmarks_for,
            metadata_variant=e.metadata_variant or self.metadata_variant,
            belief_form=e.belief_form or self.belief_form,
            motion_noise=self.motion_noise,
            meas_noise=self.meas_noise,
            landmark_noise=self.landmark_noise,
            oracle=self.oracle,
            model_path=(e.model or self.model_path) if e.name == 'dnn' else None,
        )

    def seed_dependent(self, scheduler: str) -> bool:
        """True if a run of ``scheduler`` changes with the seed."""
        return self.synthetic_rate_hz is not None or parse_entry(scheduler).name == 'random'


def check_schedulers(names: Sequence[str]) -> tuple[str, ...]:
    """The names, validated (EvaluationError naming the unknown ones)."""
    names = tuple(names)
    if not names:
        raise EvaluationError(f'no scheduler given; choose from {", ".join(SCHEDULER_NAMES)}')
    bad = [n for n in names if n.split(':')[0] not in SCHEDULER_NAMES]
    if bad:
        raise EvaluationError(
            f'unknown scheduler(s) {", ".join(repr(b) for b in bad)}; '
            f'choose from {", ".join(SCHEDULER_NAMES)}'
        )
    if len(set(names)) != len(names):
        raise EvaluationError(f'scheduler names repeat: {",".join(names)}')
    for n in names:
        parse_entry(n)
    return names


def check_ground_truth(dataset) -> None:
    """EvaluationError unless every robot has odometry and ground truth (scores need it)."""
    try:
        start_time(dataset)
    except SimError as err:
        raise EvaluationError(str(err)) from err


# -- workers --------------------------------------------------------------------------
_STATE: dict = {}


def _dataset_for(seed: int):
    spec: Comparison = _STATE['spec']
    base = _STATE['dataset']
    if spec.synthetic_rate_hz is None:
        return base
    cache = _STATE.setdefault('synthetic', {})
    if seed not in cache:
        from dmv_sched.io.synthetic import synthesize_measurements

        cache.clear()
        cache[seed] = synthesize_measurements(
            base, spec.synthetic_rate_hz, spec.sensing_range_m, seed=seed
        )
    return cache[seed]


def _run_one(job: tuple[str, int]) -> dict:
    """One (scheduler, seed) run; the summary, the series for plots, the merit pairs."""
    name, seed = job
    spec: Comparison = _STATE['spec']
    dataset = _dataset_for(seed)
    res = run_team(dataset, spec.engine_config(name, seed))
    if spec.tum_dir:
        from pathlib import Path

        from dmv_sched.sim.trajectories import write_team_tum

        run_dir = Path(spec.tum_dir) / f'{name.replace(":", "-")}_seed{seed}'
        write_team_tum(run_dir, res.tracks, dataset.ground_truth_at)
    if spec.bag_output:
        from pathlib import Path

        from dmv_sched.sim.trajectories import write_team_bag

        write_team_bag(Path(spec.bag_output) / f'{name.replace(":", "-")}_seed{seed}', dataset, res)
    series = res.metrics.get('series', {})
    out = {
        'scheduler': name,
        'seed': seed,
        'summary': res.summary(),
        'series': {
            't_s': series.get('t_s'),
            'team_rmse_m': series.get('team_rmse_m'),
            'robots': series.get('robots', {}),
        },
    }
    out['metadata_variant'] = res.config.metadata_variant
    out['belief_form'] = res.config.belief_form
    if res.config.scheduler == 'dnn':
        pairs = [
            (p, t)
            for d in res.decisions
            if d.merits and d.true_merits
            for p, t in zip(d.merits, d.true_merits, strict=True)
        ]
        out['merit_pairs'] = np.array(pairs, dtype=float).reshape(-1, 2)
    return out


def _init_worker(dataset, spec) -> None:
    _STATE['dataset'] = dataset
    _STATE['spec'] = spec


def evaluate(
    dataset,
    spec: Comparison,
    *,
    progress: Callable[[dict], None] | None = None,
) -> tuple[dict, dict]:
    """Run every scheduler of ``spec`` over its seeds on ``dataset``.

    Returns ``(report, extras)``: the JSON-ready report (see the module docstring)
    and, for plots, ``extras['runs']`` {scheduler: [run dicts with 'series']} and
    ``extras['merit_pairs']`` (predicted, actual) trace(P_i+) of ``dnn``'s decisions.
    ``progress(run)`` is called after each run.
    """
    check_ground_truth(dataset)
    for rid in spec.landmarks_for:
        if rid not in dataset.robot_ids:
            raise EvaluationError(
                f'--landmarks-for names robot {rid}; {dataset.name!r} has robots '
                f'{list(dataset.robot_ids)}'
            )
    # fail fast (here, not in a worker): variant mismatches, missing or bad models
    for label in spec.schedulers:
        cfg = spec.engine_config(label, 0)
        if cfg.scheduler == 'dnn':
            from dmv_sched.learning.schedulers import build_scheduler

            # row-graph (v2) and feature-vector (v1) models alike
            build_scheduler('dnn', model_path=cfg.model_path, metadata=cfg.metadata_variant)
    jobs = []
    for name in spec.schedulers:
        n = spec.seeds if spec.seed_dependent(name) else 1
        jobs.extend((name, seed) for seed in range(n))
    wall0 = time.perf_counter()
    results: list[dict] = []
    workers = min(spec.jobs, len(jobs))
    if workers <= 1:
        _init_worker(dataset, spec)
        try:
            for job in jobs:
                results.append(_run_one(job))
                if progress is not None:
                    progress(results[-1])
        finally:
            _STATE.clear()
    else:
        ctx = multiprocessing.get_context('fork' if os.name == 'posix' else 'spawn')
        # seed-major order lets each worker reuse its synthesized dataset
        order = sorted(jobs, key=lambda j: (j[1], spec.schedulers.index(j[0])))
        with ctx.Pool(workers, initializer=_init_worker, initargs=(dataset, spec)) as pool:
            for r in pool.imap_unordered(_run_one, order):
                results.append(r)
                if progress is not None:
                    progress(r)
    by_name: dict[str, list[dict]] = {n: [] for n in spec.schedulers}
    for r in sorted(results, key=lambda r: (spec.schedulers.index(r['scheduler']), r['seed'])):
        by_name[r['scheduler']].append(r)
    report = {
        'dataset': dataset.name,
        'window_ns': list(_window(dataset)),
        'config': _config_json(spec),
        'seeds': spec.seeds,
        'seed_semantics': (
            'seed k: synthetic measurement noise draw k and random-scheduler seed k'
            if spec.synthetic_rate_hz is not None
            else 'seed k: random-scheduler seed k only (real measurements; other '
            'schedulers are deterministic and run once)'
        ),
        'schedulers': {n: _aggregate(runs) for n, runs in by_name.items()},
        'wall_s': round(time.perf_counter() - wall0, 2),
    }
    dnn_label = next((n for n in spec.schedulers if parse_entry(n).name == 'dnn'), None)
    pairs = [r['merit_pairs'] for r in results if r['scheduler'] == dnn_label]
    merit_pairs = np.concatenate(pairs) if pairs else np.zeros((0, 2))
    report['surrogate'] = _surrogate_json(spec, dnn_label, merit_pairs)
    return report, {'runs': by_name, 'merit_pairs': merit_pairs}


def _window(dataset) -> tuple[int, int]:
    lo, hi = dataset.time_range()
    return int(lo), int(hi)


def _config_json(spec: Comparison) -> dict:
    d = asdict(spec)
    d['schedulers'] = list(spec.schedulers)
    d['landmarks_for'] = list(spec.landmarks_for)
    return d


def _aggregate(runs: list[dict]) -> dict:
    out: dict[str, object] = {'runs': len(runs)}
    for key in ('metadata_variant', 'belief_form'):
        out[key] = runs[0].get(key) if runs else None
    for key in BY_M_FIGURES:
        per_m: dict[str, list[float]] = {}
        for r in runs:
            for m, v in (r['summary'].get(key) or {}).items():
                per_m.setdefault(m, []).append(float(v))
        if per_m:
            out[key] = {
                m: float(np.mean(v)) for m, v in sorted(per_m.items(), key=lambda kv: int(kv[0]))
            }
    spread: dict[str, float | None] = {}
    for key in FIGURES:
        vals = [r['summary'].get(key) for r in runs]
        vals = [float(v) for v in vals if v is not None]
        if not vals:
            continue
        out[key] = float(np.mean(vals))
        spread[key] = float(np.std(vals, ddof=1)) if len(vals) > 1 else 0.0
    out['spread'] = spread
    per_robot: dict[str, dict] = {}
    for r in runs:
        for rid, fig in r['summary'].get('per_robot', {}).items():
            slot = per_robot.setdefault(rid, {'rmse_position_m': [], 'nees_mean': []})
            for k in slot:
                if fig.get(k) is not None:
                    slot[k].append(fig[k])
    out['per_robot'] = {
        rid: {k: (float(np.mean(v)) if v else None) for k, v in slot.items()}
        for rid, slot in per_robot.items()
    }
    out['per_seed'] = [
        {
            'seed': r['seed'],
            **{k: r['summary'].get(k) for k in ('rmse_position_m', 'nees_in_band')},
        }
        for r in runs
    ]
    counters: dict[str, int] = {}
    for r in runs:
        for k, v in r['summary'].get('counters', {}).items():
            counters[k] = counters.get(k, 0) + int(v)
    out['counters_total'] = counters
    return out


def _surrogate_json(spec: Comparison, label: str | None, pairs: np.ndarray) -> dict:
    out: dict[str, object] = {'r2': None, 'n': int(len(pairs))}
    if label is None:
        out['note'] = "'dnn' did not run"
        return out
    from dmv_sched.learning.schedulers import DEFAULT_MODELS
    from dmv_sched.learning.surrogate import default_model_path

    cfg = spec.engine_config(label, 0)
    out['scheduler'] = label
    out['model'] = str(cfg.model_path or default_model_path(DEFAULT_MODELS[cfg.metadata_variant]))
    if len(pairs):
        pred, actual = pairs[:, 0], pairs[:, 1]
        out['r2'] = _r2(actual, pred)
        out['mape_pct'] = float(np.mean(np.abs(pred - actual) / actual) * 100.0)
        out['note'] = (
            'predicted vs actual single-update trace(P_i+) for every candidate of the '
            "decisions 'dnn' made (first ranking of each step)"
        )
    return out


def default_start_s(dataset, model_path: str | None) -> tuple[float, str]:
    """Default window start [s after the first record]: after the surrogate's training range.

    Returns (start, why). 0 when there is no readable card or it names another dataset.
    """
    try:
        from dmv_sched.learning.schedulers import DEFAULT_MODELS
        from dmv_sched.learning.surrogate import card_path_for, default_model_path, read_card

        path = model_path or default_model_path(DEFAULT_MODELS['trace'])
        card = read_card(card_path_for(path))
    except Exception as err:  # noqa: BLE001 - no card: no training range to avoid
        return 0.0, f'no surrogate card ({type(err).__name__}); whole dataset'
    data = card.get('data', card)
    rng = data.get('train_time_range_ns')
    name = data.get('dataset')
    if not rng or (name and name != dataset.name):
        return 0.0, f'surrogate card has no training range for {dataset.name!r}; whole dataset'
    first, last = dataset.time_range()
    hi = int(rng[1])
    if hi >= last or hi <= first:
        return 0.0, 'surrogate training range covers the dataset; whole dataset'
    return (hi - first) * 1e-9, f'after the surrogate training range {list(rng)} ns'


def with_jobs(spec: Comparison, jobs: int) -> Comparison:
    """``spec`` with another worker count."""
    return replace(spec, jobs=jobs)
