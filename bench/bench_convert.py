"""Benchmark: load UTIAS MRCLAM Dataset 6 and convert it to rosbag2 (MCAP and sqlite3).

Usage (from the repository root):

    python bench/bench_convert.py [DATASET_DIR|embedded] [--repeat N] [--write]

Times, per storage, the whole conversion the way ``dmv-sched utias2bag`` does it (load the
text files, write the bag) and, separately, reading the bag back into a Dataset. Prints a
Markdown table; ``--write`` also stores it in bench/RESULTS_io.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dmv_sched.io.bag import read_bag, write_bag  # noqa: E402
from dmv_sched.io.utias import load_dataset  # noqa: E402

SHARED = '/work/shared/datasets/MRCLAM_Dataset6'


def _time(fn):
    began = time.perf_counter()
    out = fn()
    return time.perf_counter() - began, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = SHARED if Path(SHARED).is_dir() else 'embedded'
    parser.add_argument('dataset', nargs='?', default=default)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--write', action='store_true', help='write bench/RESULTS_io.md')
    args = parser.parse_args()

    load_dataset(args.dataset)  # warm-up: file cache, embedded extraction, imports
    rows = []
    with tempfile.TemporaryDirectory(prefix='bench_io_') as tmp:
        for storage in ('mcap', 'sqlite3'):
            loads, totals, reads, sizes = [], [], [], []
            for k in range(args.repeat):
                out = Path(tmp) / f'{storage}_{k}'
                began = time.perf_counter()
                t_load, dataset = _time(lambda: load_dataset(args.dataset))
                counts = write_bag(dataset, out, storage=storage)
                totals.append(time.perf_counter() - began)
                loads.append(t_load)
                reads.append(_time(lambda out=out: read_bag(out))[0])
                sizes.append(sum(p.stat().st_size for p in out.iterdir()))
                shutil.rmtree(out)
            n = sum(counts.values())
            rows.append(
                (
                    storage,
                    n,
                    statistics.median(loads),
                    statistics.median(totals),
                    min(totals),
                    statistics.median(reads),
                    sizes[-1],
                )
            )

        # The command itself, wall clock with interpreter start and progress bar.
        cli = []
        for storage in ('mcap', 'sqlite3'):
            out = Path(tmp) / f'cli_{storage}'
            argv = [
                sys.executable,
                '-m',
                'dmv_sched.cli',
                'utias2bag',
                args.dataset,
                str(out),
                '--storage',
                storage,
            ]
            began = time.perf_counter()
            subprocess.run(argv, cwd=ROOT, check=True, capture_output=True)
            cli.append((storage, time.perf_counter() - began))
            shutil.rmtree(out)

    cmd = 'python bench/bench_convert.py ' + ' '.join(sys.argv[1:])
    lines = [
        '# I/O benchmark: MRCLAM Dataset 6 -> rosbag2',
        '',
        f'Command: `{cmd.strip()}` (from the repository root; median of {args.repeat} runs).',
        f'Dataset: `{args.dataset}`. Machine: {platform.machine()}, {os.cpu_count()} CPU(s), '
        f'Python {platform.python_version()}, numpy {np.__version__}, '
        f'rosbags {version("rosbags")}.',
        '',
        '| storage | messages | load [s] | load + write [s] (min) | messages/s | '
        'read back [s] | bag size [MB] |',
        '|---|---:|---:|---:|---:|---:|---:|',
    ]
    for storage, n, load, total, best, read, size in rows:
        lines.append(
            f'| {storage} | {n} | {load:.2f} | {total:.2f} ({best:.2f}) | {n / total:,.0f} | '
            f'{read:.2f} | {size / 1e6:.1f} |'
        )
    lines += ['', 'Wall clock of the command itself (one run, with progress bar):', '']
    lines += [
        f'- `dmv-sched utias2bag {args.dataset} OUT --storage {storage}`: {secs:.2f} s'
        for storage, secs in cli
    ]
    lines += [
        '',
        '"load" parses the 17 text files (26 MB) into int64-ns arrays; "load + write" is the '
        'whole `dmv-sched utias2bag DATASET OUT` conversion without progress bar; "read back" '
        'is `read_bag` rebuilding the Dataset. Acceptance: conversion under 30 s.',
        '',
    ]
    text = '\n'.join(lines)
    print(text)
    if args.write:
        (ROOT / 'bench' / 'RESULTS_io.md').write_text(text, encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
