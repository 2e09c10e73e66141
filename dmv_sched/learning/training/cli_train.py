"""``dmv-sched train``: data generation, training, ONNX export, metrics and plots.

Top-level imports stay light (argparse only); the work is imported inside :func:`run`.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

from dmv_sched.learning.errors import LearningError

DEFAULT_SAMPLES = 50_987
DEFAULT_FEATURES = 'los12'
DEFAULT_TARGET = 'log_ratio'
#: the protocol's selected model (bench/RESULTS_learning.md: candidates trained on the train
#: families, chosen on the val ones; ``--features los_npc14`` gives the position_cov default)
FAMILY_FEATURES = 'los_n12'
FAMILY_HIDDEN = (32, 32, 32)
FAMILY_EPOCHS = 40
#: the shipped models' configuration: instances per family, seconds of each run (0: whole),
#: rows kept (0: all), batch, early-stopping patience (0: off). The lean pipeline
#: (``--family-seeds 4 --run-seconds 120 --max-rows 80000 --batch-size 512 --patience 4``)
#: takes a sixth of the CPU but ranks worse on the val families (bench/RESULTS_learning.md,
#: "Training from scratch: time"), so it is not the default; nor are 6 instances of 120 s with
#: 40 epochs and patience 8 (6.8-8.8 CPU-min, val regret 1.02-1.05 % against 0.98 %: "Between
#: the lean and the shipped pipelines")
FAMILY_SEEDS = 6
FAMILY_RUN_S = 0.0
FAMILY_MAX_ROWS = 0
FAMILY_BATCH = 256
FAMILY_PATIENCE = 0


def _hidden(text: str) -> tuple[int, ...]:
    try:
        out = tuple(int(h) for h in text.split(','))
    except ValueError as err:
        raise argparse.ArgumentTypeError(
            f'{text!r} is not a comma-separated list of units'
        ) from err
    if not out or min(out) < 1:
        raise argparse.ArgumentTypeError(f'{text!r}: every layer needs >= 1 unit')
    return out


def add_parser(subparsers, name: str, help_text: str) -> argparse.ArgumentParser:
    """Add the ``train`` subcommand to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description='Train the trace surrogate and export it to ONNX with its model card. '
        'Default (--source families): engine decisions over the training scenario families '
        '(Dataset 6 windows, synthetic teams), exported as a row graph (features, '
        'out-of-range guard and decoder inside the ONNX graph). The other sources are the '
        "earlier ones (seed paper Sec. IV-A's random beliefs, or one dataset's engine runs), "
        'exported as feature-vector models.',
    )
    p.add_argument('--dataset', default='embedded', help="dataset directory or 'embedded'")
    p.add_argument('--samples', type=int, default=DEFAULT_SAMPLES, help='number of samples')
    p.add_argument('--seed', type=int, default=0, help='seed of data and training')
    p.add_argument(
        '--features',
        default=None,
        help='feature set: los_n12 (default with --source families), los_npc14, los12, '
        'los_pc14 (the pc ones read position_cov metadata); with the other sources also '
        'paper16, paper16+z. With --source families a comma-separated list trains one model '
        'per set on the same data (give as many --name stems)',
    )
    p.add_argument(
        '--target',
        default=DEFAULT_TARGET,
        choices=('identity', 'log', 'log_ratio'),
        help="regression target ('identity' is the paper's trace(P_i+))",
    )
    p.add_argument(
        '--epochs', type=int, default=None, help=f'default {FAMILY_EPOCHS} (families), 200'
    )
    p.add_argument('--lr', type=float, default=0.01, help='Adam learning rate')
    p.add_argument(
        '--batch-size', type=int, default=None, help=f'default {FAMILY_BATCH} (families), 256'
    )
    p.add_argument(
        '--patience',
        type=int,
        default=None,
        help=f'with --source families: early stopping after this many epochs without a new '
        f'best dev loss (default {FAMILY_PATIENCE}; 0: every epoch)',
    )
    p.add_argument(
        '--run-seconds',
        type=float,
        default=FAMILY_RUN_S,
        help='with --source families: seconds of each data run (0: the whole instance)',
    )
    p.add_argument(
        '--max-rows',
        type=int,
        default=FAMILY_MAX_ROWS,
        help='with --source families: rows kept (whole ranking groups; 0: all)',
    )
    p.add_argument(
        '--hidden',
        type=_hidden,
        default=None,
        help=f'units per layer, default {",".join(map(str, FAMILY_HIDDEN))} (families), '
        '14,14,14,14 (other sources)',
    )
    p.add_argument(
        '--train-fraction',
        type=float,
        default=0.7,
        help='share of the time range to train on; the rest is the disjoint evaluation',
    )
    p.add_argument('--eval-samples', type=int, default=5000, help='samples of the disjoint range')
    p.add_argument(
        '--source',
        default='families',
        choices=('families', 'synthetic', 'real', 'engine'),
        help='families: engine decisions over the training scenario families (the shipped '
        'models); synthetic: random beliefs, synthesized measurements (paper Sec. IV-A); real: '
        "random beliefs, the dataset's measurements; engine: the decisions of offline team "
        'runs of --dataset (synthetic 1 Hz, landmarks for robots 1, 2, random scheduler)',
    )
    p.add_argument(
        '--families',
        default=None,
        metavar='NAMES',
        help='with --source families: comma-separated training families (default: the '
        "shipped models' ds6-early, world-small, world-camera, world-mixed; world-wide, the "
        'envelope of every setting, when named; see dmv_sched/learning/training/scenarios.py)',
    )
    p.add_argument(
        '--family-seeds',
        type=int,
        default=FAMILY_SEEDS,
        help='instances per training family (seeds 0..)',
    )
    p.add_argument(
        '--policies',
        default='random,metadata,sg,local_exact',
        help='schedulers driving the runs that make the data (run k uses policy k mod n)',
    )
    p.add_argument('--jobs', type=int, default=2, help='processes of the data generation')
    p.add_argument(
        '--engine-stages',
        type=int,
        default=2,
        help='with --source engine: rankings of the greedy loop recorded per decision (1: the '
        'first only; 2: also the one after the best update, as Algorithm 1 ranks with q = 2)',
    )
    p.add_argument('--trace-min', type=float, default=1e-4, help='belief trace range, low')
    p.add_argument('--trace-max', type=float, default=1e3, help='belief trace range, high')
    p.add_argument('--out', default='surrogate_model', help='directory of the .onnx and .json')
    p.add_argument(
        '--name', default='surrogate_trace', help='file stem of the model (a list with --features)'
    )
    p.add_argument('--plots', default=None, help='directory of the PNGs (default: --out)')
    p.add_argument('--no-plots', action='store_true', help='write no PNG')
    p.add_argument(
        '--analysis',
        action='store_true',
        help='also run the operating-range check and the Bayes-limit estimate (~30 s) and '
        'record them in the card',
    )
    p.add_argument(
        '--ablation',
        default=None,
        metavar='SETS',
        help='instead of one model: train each comma-separated feature set (and write a '
        'JSON table to --out), e.g. paper16,paper16+z,los12',
    )
    p.add_argument('--ablation-seeds', type=int, default=3, help='training seeds per set')
    p.add_argument('--quiet', action='store_true', help='print only the summary')
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``dmv-sched train``."""
    from dmv_sched.io.utias import load_dataset
    from dmv_sched.learning.features import get_feature_spec
    from dmv_sched.learning.training.datagen import BeliefDistribution
    from dmv_sched.learning.training.train import TrainConfig, train_surrogate

    def log(text: str) -> None:
        if not args.quiet:
            print(text, flush=True)

    if args.source == 'families':
        return _run_families(args, log)
    args.features = args.features or DEFAULT_FEATURES
    args.epochs = 200 if args.epochs is None else args.epochs
    args.batch_size = args.batch_size or 256
    args.hidden = args.hidden or (14, 14, 14, 14)
    if args.samples < 3:
        raise LearningError(f'--samples {args.samples} is too small; give at least 3')
    get_feature_spec(args.features)
    distribution = BeliefDistribution(trace_range=(args.trace_min, args.trace_max))
    start = time.perf_counter()
    dataset = load_dataset(args.dataset)
    out = Path(args.out)
    if args.ablation:
        return _ablation(args, dataset, distribution, out, log)
    config = TrainConfig(
        hidden=args.hidden,
        learning_rate=args.lr,
        batch_size=args.batch_size,
        epochs=args.epochs,
        target=args.target,
        seed=args.seed,
    )
    extra = {}
    if args.analysis:
        extra['analysis'] = _analysis(dataset, distribution, args, log)
    plots = None if args.no_plots else Path(args.plots or args.out)
    result = train_surrogate(
        dataset,
        n_samples=args.samples,
        seed=args.seed,
        features=args.features,
        config=config,
        train_fraction=args.train_fraction,
        n_eval=args.eval_samples,
        source=args.source,
        distribution=distribution,
        engine_stages=args.engine_stages,
        out_dir=None,
        plots_dir=plots,
        stem=args.name,
        card_extra=extra,
        log=log,
    )
    total = time.perf_counter() - start
    result.card['training']['command_wall_time_s'] = round(total, 1)
    result.card['training']['cli_args'] = {
        k: list(v) if isinstance(v, tuple) else v
        for k, v in vars(args).items()
        if isinstance(v, (str, int, float, bool, tuple, type(None))) and k != 'func'
    }
    from dmv_sched.learning.training.train import write_model

    path = write_model(out, args.name, result.onnx_bytes, result.card)
    m = result.card['metrics']
    print(f'model: {path} (+ {path.with_suffix(".json").name})')
    for split in ('test', 'disjoint_time'):
        if split in m:
            s = m[split]
            print(
                f'{split}: R^2 {s["r2"]:.4f} (log-trace R^2 {s.get("r2_log", float("nan")):.4f}), '
                f'MAPE {s["mape_pct"]:.2f} %, median APE {s["median_ape_pct"]:.2f} %, '
                f'top-1 {s.get("top1_accuracy", float("nan")):.3f}'
            )
    print(f'ONNX vs sklearn: max |diff| {m["onnx_vs_sklearn_test"]["max_abs_output"]:.2e}')
    print(
        f'training {result.history.wall_time_s:.1f} s; whole command {total:.1f} s '
        '(data generation, training, export, evaluation, plots)'
    )
    return 0


def _cpu_s() -> float:
    """CPU seconds (user + sys) of this process and of its reaped children (the data workers).

    The machine may be shared: the command's own cost is its CPU time, not its wall time.
    """
    import resource

    me = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _run_families(args: argparse.Namespace, log) -> int:
    """``--source families``: the protocol's training run, with a progress bar."""
    from tqdm import tqdm

    from dmv_sched.learning.training.protocol import ProtocolConfig, train_model

    started = time.perf_counter()
    cpu0 = _cpu_s()
    feature_sets = (args.features or FAMILY_FEATURES).split(',')
    names = args.name.split(',')
    if len(names) != len(feature_sets):
        raise LearningError(
            f'--features {args.features!r} names {len(feature_sets)} sets but --name '
            f'{args.name!r} {len(names)} stems; give one stem per feature set'
        )
    base = ProtocolConfig(
        features=feature_sets[0],
        train_families=tuple(args.families.split(',')) if args.families else None,
        seeds=args.family_seeds,
        schedulers=tuple(p for p in args.policies.split(',') if p),
        hidden=args.hidden or FAMILY_HIDDEN,
        learning_rate=args.lr,
        batch_size=args.batch_size or FAMILY_BATCH,
        epochs=FAMILY_EPOCHS if args.epochs is None else args.epochs,
        patience=(FAMILY_PATIENCE if args.patience is None else args.patience) or None,
        seed=args.seed,
        jobs=args.jobs,
        duration_s=args.run_seconds or None,
        max_rows=args.max_rows or None,
    )
    from dmv_sched.learning.features import get_feature_spec, row_algebra

    for fs in feature_sets:
        if row_algebra(get_feature_spec(fs)) is None:
            raise LearningError(
                f'--features {fs!r} cannot be computed in a row graph; with --source '
                'families use los12, los_n12 (trace metadata), los_pc14 or los_npc14 '
                '(position_cov)'
            )
    if args.dataset != 'embedded':
        raise LearningError(
            f'--dataset {args.dataset!r} applies to --source synthetic, real or engine; the '
            'families draw from the embedded Dataset 6 and synthetic worlds'
        )
    base.family_names()  # unknown names and non-train families fail here, before any work
    if base.seeds < 1 or base.jobs < 1 or not base.schedulers:
        raise LearningError(
            f'--family-seeds {base.seeds}, --jobs {base.jobs} and --policies '
            f'{args.policies!r} must be >= 1 and non-empty'
        )
    bars: dict[str, object] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if args.quiet:
            return
        if stage not in bars:
            unit = 'runs' if stage == 'data' else 'epochs'
            desc = 'data (engine runs)' if stage == 'data' else f'training {stage[7:]}'
            bars[stage] = tqdm(total=total, desc=desc, unit=unit, leave=True)
        bar = bars[stage]
        bar.update(done - bar.n)
        if done >= total:
            bar.close()

    def stop(stage: str) -> None:  # early stopping ends a bar before its total
        if stage in bars:
            bars[stage].close()

    from dmv_sched.learning.training.protocol import protocol_samples

    samples, t_data = protocol_samples(base, progress, log)
    cpu_data = _cpu_s() - cpu0
    for fs, stem in zip(feature_sets, names, strict=True):
        config = dataclasses.replace(base, features=fs)
        stage = f'epochs {fs}'
        cpu_fit = _cpu_s()
        result = train_model(
            config,
            log=log,
            progress=lambda st, d, n, _s=stage: progress(_s if st == 'epochs' else st, d, n),
            samples=samples,
        )
        stop(stage)
        cpu_fit = _cpu_s() - cpu_fit
        result.card['training']['fit_cpu_s'] = round(cpu_fit, 1)
        result.card['training']['data_wall_time_s'] = round(t_data, 1)
        total = time.perf_counter() - started
        result.card['training']['command_wall_time_s'] = round(total, 1)
        result.card['training']['data_cpu_s'] = round(cpu_data, 1)
        result.card['training']['command_cpu_s'] = round(_cpu_s() - cpu0, 1)
        result.card['training']['cli_args'] = {
            k: list(v) if isinstance(v, tuple) else v
            for k, v in vars(args).items()
            if isinstance(v, (str, int, float, bool, tuple, type(None))) and k != 'func'
        }
        path = result.write(Path(args.out), stem)
        dev = result.card['metrics']['dev']
        print(f'model: {path} (+ {path.with_suffix(".json").name})')
        print(
            f'dev: R^2 log {dev["r2_log"]:.4f}, R^2 {dev["r2"]:.4f}, MAPE '
            f'{dev["mape_pct"]:.2f} %; ONNX vs scikit-learn '
            f'{result.card["metrics"]["onnx_vs_sklearn_dev"]["max_rel_trace"]:.1e}; '
            f'{result.card["training"]["epochs_run"]} epochs (best '
            f'{result.card["training"]["best_epoch"]})'
        )
        print(f'training {result.timings["fit_s"]:.1f} s wall, {cpu_fit:.1f} s CPU')
    print(
        f'data {t_data:.1f} s wall, {cpu_data:.1f} s CPU; whole command '
        f'{time.perf_counter() - started:.1f} s wall, {_cpu_s() - cpu0:.1f} s CPU (user + sys, '
        'data workers included)'
    )
    return 0


def _analysis(dataset, distribution, args, log) -> dict:
    from dmv_sched.learning.training.analysis import label_spread, operating_ranges
    from dmv_sched.learning.training.datagen import generate_samples, time_split

    log('operating ranges: dead reckoning and landmark-aided runs over the whole dataset')
    ranges = operating_ranges(dataset)
    for mode in ('dead_reckoning', 'landmarks'):
        tr = ranges[mode]['trace']
        log(f'  {mode}: trace(P) min {tr[0]:.3g}, median {tr[3]:.3g}, max {tr[-1]:.3g}')
    train_range, _ = time_split(dataset, args.train_fraction)
    probe = generate_samples(
        dataset, 2000, args.seed + 7, train_range, source=args.source, distribution=distribution
    )
    spread = label_spread(probe, distribution, seed=args.seed)
    log(
        f'  Bayes limit of R^2 for these features: {spread["r2_max"]:.3f} (trace), '
        f'{spread["r2_log_max"]:.3f} (log trace)'
    )
    return {'operating_ranges': ranges, 'bayes_limit': spread}


def _ablation(args, dataset, distribution, out: Path, log) -> int:
    import numpy as np

    from dmv_sched.learning.features import get_feature_spec
    from dmv_sched.learning.training.datagen import generate_samples, time_split
    from dmv_sched.learning.training.train import (
        TrainConfig,
        encode_target,
        evaluate,
        export_onnx,
        fit_pipeline,
        scaled_split,
        split_indices,
    )

    nan = float('nan')
    sets = [get_feature_spec(s.strip()) for s in args.ablation.split(',') if s.strip()]
    train_range, eval_range = time_split(dataset, args.train_fraction)
    log(f'ablation: {", ".join(s.name for s in sets)}; generating the data once')
    samples = generate_samples(
        dataset,
        args.samples,
        args.seed,
        train_range,
        source=args.source,
        distribution=distribution,
        engine_stages=args.engine_stages,
    )
    held = generate_samples(
        dataset,
        args.eval_samples,
        args.seed + 1,
        eval_range,
        source=args.source,
        distribution=distribution,
        engine_stages=args.engine_stages,
    )
    s_train, s_dev, s_test = split_indices(len(samples), scaled_split(len(samples)))
    test = samples.subset(s_test)
    rows = []
    for spec in sets:
        X = samples.features(spec)
        for k in range(args.ablation_seeds):
            config = TrainConfig(
                hidden=args.hidden,
                learning_rate=args.lr,
                batch_size=args.batch_size,
                epochs=args.epochs,
                target=args.target,
                seed=args.seed + k,
            )
            t = encode_target(config.target, samples.y, X, spec)
            pipe, history = fit_pipeline(X[s_train], t[s_train], config, X[s_dev], t[s_dev])
            blob = export_onnx(pipe, spec.n_features)
            m_test, _ = evaluate(blob, spec, config.target, test)
            m_held, _ = evaluate(blob, spec, config.target, held)
            rows.append(
                {
                    'features': spec.name,
                    'seed': config.seed,
                    'test': m_test,
                    'disjoint_time': m_held,
                    'wall_time_s': round(history.wall_time_s, 1),
                }
            )
            log(
                f'  {spec.name:10s} seed {config.seed}: test R^2 {m_test["r2"]:.4f} '
                f'(log {m_test.get("r2_log", nan):.4f}) MAPE {m_test["mape_pct"]:.2f} % top-1 '
                f'{m_test["top1_accuracy"]:.3f} | disjoint R^2 {m_held["r2"]:.4f} '
                f'(log {m_held.get("r2_log", nan):.4f}) MAPE {m_held["mape_pct"]:.2f} %'
            )
    summary = {}
    keys = (
        'r2',
        'r2_log',
        'mape_pct',
        'median_ape_pct',
        'top1_accuracy',
        'regret_pct',
        'heuristic_top1_accuracy',
        'heuristic_regret_pct',
    )
    for spec in sets:
        mine = [r for r in rows if r['features'] == spec.name]
        summary[spec.name] = {
            split: {key: float(np.mean([r[split].get(key, nan) for r in mine])) for key in keys}
            for split in ('test', 'disjoint_time')
        }
    print(f'{"features":10s} {"split":13s} ' + ' '.join(f'{k[:14]:>14s}' for k in keys))
    for name, by_split in summary.items():
        for split, vals in by_split.items():
            print(f'{name:10s} {split:13s} ' + ' '.join(f'{vals[k]:14.4f}' for k in keys))
    out.mkdir(parents=True, exist_ok=True)
    path = out / 'ablation.json'
    path.write_text(
        json.dumps(
            {
                'target': args.target,
                'epochs': args.epochs,
                'samples': args.samples,
                'seeds': args.ablation_seeds,
                'mean': summary,
                'runs': rows,
            },
            indent=2,
        )
        + '\n',
        encoding='utf-8',
    )
    print(f'wrote {path}')
    return 0
