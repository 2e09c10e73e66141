"""Benchmark: scheduling CPU per decision of ``dnn`` vs ``sg`` for m = 4, 8, 16, 32 candidates.

Usage (from the repository root):

    python bench/bench_schedulers.py [--model ONNX] [--q 2] [--decisions 200] [--sizes 4,8,16,32]

The seed paper's Table I claim: SG needs m (m - q) DMV merit evaluations (each an omega
line search, O(n^3 + n_z^2 n^2)) per decision, DNN m (m - q) forward passes of a small MLP.
Synthetic teams: robot i's belief and m teammates with random positions (within 5 m) and
random covariances (traces from 1e-3 to 1, as in a cooperative run), measurements drawn from
the true poses with the paper's R. Per decision the greedy loop of Algorithm 1 runs with
budget q: rank all candidates, apply the best with DMV, rank the remaining, ... The time
counted is the scheduler's ranking only (``Scheduler.rank``: for ``dnn`` the feature
construction plus the onnxruntime call, for ``sg`` the batched true-merit DMV), as the engine
and the agent node count it (thread CPU time); the applied DMV updates are the same for both
and not counted. Prints a Markdown table with the median CPU per decision and the ratio.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dmv_sched.core.belief import Belief  # noqa: E402
from dmv_sched.core.dmv import dmv_update  # noqa: E402
from dmv_sched.core.measurement import MeasurementNoise, range_bearing  # noqa: E402
from dmv_sched.core.scheduling import Candidate  # noqa: E402
from dmv_sched.schedulers import build_scheduler  # noqa: E402


def _cov(rng: np.random.Generator, trace: float) -> np.ndarray:
    A = rng.normal(size=(3, 3))
    P = A @ A.T + 0.05 * np.eye(3)
    return P * (trace / np.trace(P))


def make_team(rng: np.random.Generator, m: int):
    """Own belief, m candidates and their beliefs (one synthetic decision)."""
    R = MeasurementNoise().R
    truth = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    Pi = _cov(rng, 10 ** rng.uniform(-2, 0))
    own = Belief(truth + rng.multivariate_normal(np.zeros(3), Pi), Pi, 1)
    cands, beliefs = [], {}
    for j in range(1, m + 1):
        ang, dist = rng.uniform(-np.pi, np.pi), rng.uniform(0.5, 5.0)
        pj = np.array([dist * np.cos(ang), dist * np.sin(ang), rng.uniform(-np.pi, np.pi)])
        Pj = _cov(rng, 10 ** rng.uniform(-3, 0))
        beliefs[j] = Belief(pj + rng.multivariate_normal(np.zeros(3), Pj), Pj, 1)
        z = range_bearing(truth, pj) + rng.multivariate_normal(np.zeros(2), R)
        cands.append(Candidate(j, z, R, float(np.trace(Pj))))
    return own, cands, beliefs


def decision_cpu_ns(scheduler, own, cands, beliefs, q: int) -> int:
    """Thread CPU [ns] of the ranking calls of one greedy decision (Algorithm 1)."""
    remaining = list(cands)
    spent = 0
    for _ in range(min(q, len(cands))):
        t0 = time.thread_time_ns()
        order, _ = scheduler.rank(own, remaining, beliefs, q)
        spent += time.thread_time_ns() - t0
        c = remaining.pop(order[0])
        b = beliefs[c.target_id]
        res = dmv_update(own.x, own.P, b.x, b.P, c.z, c.R, check=False)
        own = Belief.unchecked(res.x, res.P, own.stamp_ns)
    return spent


def main(argv=None) -> int:
    """Run the benchmark and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--model', default=None, help='surrogate .onnx (default: the shipped one)')
    ap.add_argument('--q', type=int, default=2)
    ap.add_argument('--decisions', type=int, default=200, help='decisions per size')
    ap.add_argument('--sizes', default='4,8,16,32')
    ap.add_argument('--seed', type=int, default=0)
    args = ap.parse_args(argv)
    sizes = [int(v) for v in args.sizes.split(',')]
    dnn = build_scheduler('dnn', model_path=args.model)
    sg = build_scheduler('sg')
    rows = []
    for m in sizes:
        rng = np.random.default_rng(args.seed + m)
        teams = [make_team(rng, m) for _ in range(args.decisions)]
        for team in teams[:5]:  # warm-up (onnxruntime first calls, caches)
            decision_cpu_ns(dnn, *team, args.q)
            decision_cpu_ns(sg, *team, args.q)
        t_dnn = [decision_cpu_ns(dnn, *team, args.q) for team in teams]
        t_sg = [decision_cpu_ns(sg, *team, args.q) for team in teams]
        md, ms = statistics.median(t_dnn) / 1e3, statistics.median(t_sg) / 1e3
        rows.append((m, md, ms, md / ms))
        print(f'm = {m}: dnn {md:.1f} us, sg {ms:.1f} us', file=sys.stderr, flush=True)
    print(
        f'Scheduling CPU per decision (median of {args.decisions}, q = {args.q}); '
        f'{platform.python_implementation()} {platform.python_version()}, '
        f'{platform.machine()}, {os.cpu_count()} CPUs'
    )
    print()
    print('| m | dnn [us] | sg [us] | dnn / sg |')
    print('|---:|---:|---:|---:|')
    for m, md, ms, r in rows:
        print(f'| {m} | {md:.1f} | {ms:.1f} | {r:.3f} |')
    return 0


if __name__ == '__main__':
    sys.exit(main())
