"""``dmv-sched evaluate``: compare schedulers with the offline team engine.

Example (the paper's setting on Dataset 6; one line)::

    dmv-sched evaluate --dataset embedded --synthetic-rate 1 --landmarks-for 1,2
        --schedulers dnn,sg,optimal,metadata,random,all,none --q 2 --seeds 5 --jobs 2
        --json out/eval.json --plots out/eval_plots

Prints a table (mean +- sample standard deviation over seeds), writes the JSON report
(:mod:`dmv_sched.evaluation.compare`) and PNG plots (:mod:`dmv_sched.evaluation.plots`).
Default window: the part of the dataset after the shipped surrogate's training range
(``train_time_range_ns`` of its card), so ``dnn`` is scored on data it was not trained on.
Top-level imports stay light; numpy and the engine load when the command runs.
"""

from __future__ import annotations

import argparse
import json
import sys


def add_parser(subparsers: argparse._SubParsersAction, name: str, help_text: str):
    """Add the ``evaluate`` subcommand to ``subparsers`` and return its parser."""
    p = subparsers.add_parser(
        name,
        help=help_text,
        description='Run every robot of a UTIAS dataset (or a bag of one) through the offline '
        'team engine with each scheduler and compare accuracy (RMSE), consistency (NEES), '
        'communication and scheduling CPU, over seeds.',
    )
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        '--dataset',
        metavar='DIR',
        default=None,
        help='MRCLAM dataset directory, or "embedded" (default) for the shipped Dataset 6',
    )
    src.add_argument('--bag', metavar='PATH', default=None, help='rosbag2 bag of a dataset')
    p.add_argument(
        '--schedulers',
        default='dnn,dnn:compact,sg,sg:compact,optimal,metadata,random,all,none',
        help='comma-separated names (default: %(default)s); also local_exact. A name may '
        'carry options after colons: trace / position_cov (metadata variant), full / compact '
        '(belief form), model=PATH or model=STEM of a shipped model (dnn), e.g. '
        'local_exact:compact, dnn:position_cov, dnn:model=surrogate_paper16',
    )
    p.add_argument('--q', type=int, default=2, help='measurement budget per step (default 2)')
    p.add_argument(
        '--synthetic-rate',
        type=float,
        default=None,
        metavar='HZ',
        help="synthesize inter-robot measurements at HZ from ground truth (the paper's "
        'numerical study: every teammate a candidate); default: the real measurements',
    )
    p.add_argument(
        '--sensing-range',
        type=float,
        default=None,
        metavar='M',
        help='maximum distance [m] of a synthesized measurement (default unlimited)',
    )
    p.add_argument(
        '--landmarks-for',
        default='',
        metavar='IDS',
        help='robots that fuse landmark measurements, e.g. 1,2 (default: none)',
    )
    p.add_argument(
        '--start',
        type=float,
        default=None,
        metavar='S',
        help='window start [s] after the first record (default: after the surrogate '
        'training range of the model card, else 0)',
    )
    p.add_argument(
        '--duration',
        type=float,
        default=None,
        metavar='D',
        help='window length [s] (default: to the end)',
    )
    p.add_argument('--seeds', type=int, default=1, metavar='N', help='seeds 0..N-1 (default 1)')
    p.add_argument('--jobs', type=int, default=1, metavar='J', help='worker processes (default 1)')
    p.add_argument(
        '--model', default=None, metavar='ONNX', help='surrogate for dnn (default: shipped)'
    )
    p.add_argument(
        '--landmark-noise',
        default='0.5,0.03',
        metavar='SR,SB',
        help='landmark range [m], bearing [rad] sigma (default %(default)s, from the data; '
        '"paper" for 0.147,0.1)',
    )
    p.add_argument(
        '--belief-form', choices=('full', 'compact'), default='full', help='belief transfer form'
    )
    p.add_argument(
        '--metadata-variant',
        choices=('auto', 'trace', 'position_cov'),
        default='auto',
        help='what teammates broadcast: trace (1 number) or position_cov (3); a scheduler '
        'reading the other variant is refused. auto (default): each scheduler gets its own',
    )
    p.add_argument(
        '--no-oracle',
        action='store_true',
        help='skip the per-decision references (faster; no agreement / trace-ratio figures)',
    )
    p.add_argument('--json', metavar='OUT.json', default=None, help='write the report here')
    p.add_argument('--plots', metavar='DIR', default=None, help='write PNG plots here')
    p.add_argument(
        '--tum-dir',
        metavar='DIR',
        default=None,
        help="write each run's per-robot estimate and ground truth as TUM files into "
        'DIR/<scheduler>_seed<k>/ (robotN_estimate.tum, robotN_ground_truth.tum; for evo)',
    )
    p.add_argument(
        '--bag-output',
        metavar='DIR',
        default=None,
        help='write each run as an MCAP bag DIR/<scheduler>_seed<k>/ (poses, ground truth, '
        'decisions, landmarks; dmv-sched render draws it)',
    )
    p.add_argument('--quiet', action='store_true', help='no progress bar')
    return p


def _ids(text: str) -> tuple[int, ...]:
    from dmv_sched.evaluation.errors import EvaluationError

    if not text.strip():
        return ()
    try:
        return tuple(int(v) for v in text.split(','))
    except ValueError:
        raise EvaluationError(f'--landmarks-for must be robot ids like 1,2; got {text!r}') from None


def _noise(text: str):
    from dmv_sched.core.errors import CoreError
    from dmv_sched.core.measurement import MeasurementNoise
    from dmv_sched.evaluation.errors import EvaluationError

    if text.strip().lower() == 'paper':
        return MeasurementNoise()
    try:
        sr, sb = (float(v) for v in text.split(','))
        return MeasurementNoise(sr, sb)
    except (ValueError, CoreError) as err:
        raise EvaluationError(
            f'--landmark-noise must be "SR,SB" (sigmas > 0, m and rad) or "paper"; got {text!r}'
        ) from err


def _load(args):
    from dmv_sched.evaluation.errors import EvaluationError

    if args.bag:
        from dmv_sched.io.bag import read_bag

        ds = read_bag(args.bag)
    else:
        from dmv_sched.io.utias import load_dataset

        ds = load_dataset(args.dataset or 'embedded')
    if not ds.robot_ids:
        raise EvaluationError(f'{ds.name!r} has no robots')
    return ds


def _fmt(v, spread=None, digits=4) -> str:
    if v is None:
        return '-'
    s = f'{v:.{digits}g}'
    if spread:
        s += f' +-{spread:.2g}'
    return s


def format_table(report: dict) -> str:
    """The comparison table: mean +- spread over seeds per scheduler."""
    cols = (
        ('RMSE pos [m]', 'rmse_position_m', 4),
        ('RMSE yaw [rad]', 'rmse_heading_rad', 3),
        ('NEES', 'nees_mean', 3),
        ('in 95%', 'nees_in_band', 3),
        ('floats/step', 'payload_floats_per_step', 4),
        ('bytes/step', 'bytes_per_step', 4),
        ('round trips', 'round_trips_per_step', 3),
        ('CPU us/dec', 'sched_cpu_us_per_decision', 3),
        ('tr/opt', 'trace_ratio_to_optimal', 5),
        ('agree sg', 'agree_sg', 3),
        ('agree opt', 'agree_optimal', 3),
        ('agr sg clear', 'agree_sg_clear', 3),
        ('agr opt clear', 'agree_optimal_clear', 3),
    )
    head = ['scheduler', 'runs'] + [c[0] for c in cols]
    rows = []
    for name, s in report['schedulers'].items():
        sp = s.get('spread', {})
        show_spread = {'rmse_position_m', 'rmse_heading_rad', 'nees_mean', 'trace_ratio_to_optimal'}
        rows.append(
            [name, str(s.get('runs', ''))]
            + [_fmt(s.get(k), sp.get(k) if k in show_spread else None, d) for _, k, d in cols]
        )
    width = [max(len(r[i]) for r in [head, *rows]) for i in range(len(head))]
    lines = ['  '.join(h.ljust(w) for h, w in zip(head, width, strict=True))]
    lines.append('  '.join('-' * w for w in width))
    lines += ['  '.join(c.ljust(w) for c, w in zip(r, width, strict=True)) for r in rows]
    return '\n'.join(lines)


def frontier_rows(report: dict) -> list[dict]:
    """Per scheduler: payload, trace ratio to optimal, CPU, ... (the frontier's points)."""
    rows = []
    for name, s in report['schedulers'].items():
        rows.append(
            {
                'scheduler': name,
                'metadata': s.get('metadata_variant'),
                'beliefs': s.get('belief_form'),
                'floats': s.get('payload_floats_per_step'),
                'bytes': s.get('bytes_per_step'),
                'trace_ratio': s.get('trace_ratio_to_optimal'),
                'trace_ratio_sd': s.get('spread', {}).get('trace_ratio_to_optimal'),
                'top1': s.get('top1_rate'),
                'agree_sg': s.get('agree_sg'),
                'cpu_us': s.get('sched_cpu_us_per_decision'),
                'rmse': s.get('rmse_position_m'),
                'round_trips': s.get('round_trips_per_step'),
                'rounds': s.get('request_rounds_per_step'),
                'guard_rate': s.get('guard_rate'),
            }
        )
    return rows


def format_frontier(report: dict) -> str:
    """The communication / accuracy / compute frontier as a Markdown table."""
    lines = [
        '| scheduler | metadata | beliefs | floats/step | bytes/step | round trips (waits) '
        '| trace/optimal | top-1 | agree sg | CPU us/decision | guard rate | RMSE pos [m] |',
        '|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|',
    ]
    for r in frontier_rows(report):
        meta = r['metadata'] if parse_metadata_reads(r['scheduler']) else '-'
        tr = _fmt(r['trace_ratio'], None, 5)
        if r['trace_ratio_sd']:
            tr += f' ± {r["trace_ratio_sd"]:.4f}'
        trips = _fmt(r['round_trips'], None, 3)
        if r['rounds'] is not None:
            trips += f' ({_fmt(r["rounds"], None, 3)})'
        guard = '-' if r['guard_rate'] is None else f'{100 * r["guard_rate"]:.2f} %'
        lines.append(
            f'| {r["scheduler"]} | {meta} | {r["beliefs"]} | {_fmt(r["floats"], None, 4)} | '
            f'{_fmt(r["bytes"], None, 4)} | {trips} | {tr} | {_fmt(r["top1"], None, 3)} | '
            f'{_fmt(r["agree_sg"], None, 3)} | {_fmt(r["cpu_us"], None, 3)} | {guard} | '
            f'{_fmt(r["rmse"], None, 4)} |'
        )
    return '\n'.join(lines)


def parse_metadata_reads(label: str) -> bool:
    """True if the scheduler of ``label`` reads teammate metadata."""
    name = label.split(':')[0]
    return name in ('dnn', 'metadata', 'local_exact')


def run(args: argparse.Namespace) -> int:
    """Run the comparison; print the table; write JSON and plots."""
    from dmv_sched.evaluation.compare import Comparison, check_schedulers, default_start_s, evaluate
    from dmv_sched.evaluation.errors import EvaluationError

    names = check_schedulers([n.strip() for n in args.schedulers.split(',') if n.strip()])
    if args.q < 1:
        raise EvaluationError(f'--q must be >= 1 (measurements per step); got {args.q}')
    if args.seeds < 1:
        raise EvaluationError(f'--seeds must be >= 1; got {args.seeds}')
    spec = Comparison(
        schedulers=names,
        q=args.q,
        seeds=args.seeds,
        synthetic_rate_hz=args.synthetic_rate,
        sensing_range_m=args.sensing_range,
        landmarks_for=_ids(args.landmarks_for),
        landmark_noise=_noise(args.landmark_noise),
        model_path=args.model,
        belief_form=args.belief_form,
        metadata_variant=None if args.metadata_variant == 'auto' else args.metadata_variant,
        oracle=not args.no_oracle,
        jobs=args.jobs,
        tum_dir=args.tum_dir,
        bag_output=args.bag_output,
    )
    ds = _load(args)
    from dmv_sched.evaluation.compare import check_ground_truth

    check_ground_truth(ds)
    if args.start is None:
        start, why = default_start_s(ds, args.model)
    else:
        start, why = args.start, 'from --start'
    if start > 0 or args.duration is not None:
        ds = ds.slice(start, args.duration)
    dur = ds.duration_s()
    print(
        f'{ds.name}: window start {start:.1f} s ({why}), {dur:.1f} s; schedulers '
        f'{",".join(names)}; q = {spec.q}; seeds {spec.seeds}; '
        + (
            f'synthetic {spec.synthetic_rate_hz:g} Hz'
            if spec.synthetic_rate_hz
            else 'real measurements'
        )
        + f'; landmarks for {list(spec.landmarks_for) or "none"}',
        file=sys.stderr,
    )
    n_runs = sum(spec.seeds if spec.seed_dependent(n) else 1 for n in names)
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=n_runs, unit='run', desc='evaluate', file=sys.stderr)

    def progress(r):
        if bar is not None:
            bar.set_postfix_str(f'{r["scheduler"]} seed {r["seed"]}')
            bar.update(1)

    try:
        report, extras = evaluate(ds, spec, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    report['window_start_s'] = start
    report['window_note'] = why
    print(format_table(report))
    if len(names) >= 3 and spec.oracle:
        print()
        print(format_frontier(report))
    sur = report.get('surrogate', {})
    if sur.get('r2') is not None:
        print(
            f'surrogate on dnn decisions: R^2 {sur["r2"]:.4f}, '
            f'MAPE {sur["mape_pct"]:.2f} %, n {sur["n"]}'
        )
    if args.json:
        from pathlib import Path

        path = Path(args.json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(report, indent=1, default=_json_default) + '\n')
        print(f'wrote {path}', file=sys.stderr)
    if args.plots:
        from dmv_sched.evaluation.plots import plot_all

        for p in plot_all(report, extras, args.plots):
            print(f'wrote {p}', file=sys.stderr)
    return 0


def _json_default(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if hasattr(o, '__dataclass_fields__'):
        from dataclasses import asdict

        return asdict(o)
    raise TypeError(f'not JSON serializable: {type(o).__name__}')
