"""Benchmark of the DMV core: one update, the omega* search, and the SG batch merit.

Run: /tmp/rv/bin/python bench/bench_dmv.py [--quick]

Every figure is the median over many timed blocks (time.perf_counter_ns, after a
warm-up; the lowest of 3 such medians) of realistic random problems (teammate
beliefs with 0.03-1 m position sigmas, the UTIAS measurement noise). "Loop" is the
naive alternative to the batch merit: a Python loop of scalar dmv_update calls
(check=False), one per candidate.
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from dmv_sched.core.dmv import dmv_merit_batch, dmv_update  # noqa: E402
from dmv_sched.core.measurement import (  # noqa: E402
    MeasurementNoise,
    measurement_jacobians,
    range_bearing,
)
from dmv_sched.core.omega import pencil_invariants, solve_u, solve_u_batch  # noqa: E402


def random_spd(rng, sigmas, corr=0.5):
    n = len(sigmas)
    L = np.eye(n)
    L[np.tril_indices(n, -1)] = rng.uniform(-corr, corr, n * (n - 1) // 2)
    C = L @ L.T
    d = np.sqrt(np.diag(C))
    C = C / np.outer(d, d)
    return np.outer(sigmas, sigmas) * C


def problems(rng, m):
    """Observer (x_i, P_i) and m teammates (X_j, P_j, Z) around it."""
    x_i = np.array([1.0, -2.0, 0.3])
    P_i = random_spd(rng, [0.5, 0.4, 0.2])
    X_j, P_j = [], []
    for _ in range(m):
        r, th = rng.uniform(0.5, 8.0), rng.uniform(-math.pi, math.pi)
        X_j.append([x_i[0] + r * math.cos(th), x_i[1] + r * math.sin(th), rng.uniform(-3, 3)])
        s = 10.0 ** rng.uniform(-1.5, 0.0)
        P_j.append(random_spd(rng, [s, s * rng.uniform(0.5, 1.5), 0.1]))
    X_j, P_j = np.array(X_j), np.array(P_j)
    Z = range_bearing(x_i, X_j) + rng.normal(0.0, [0.147, 0.1], (m, 2))
    Z[:, 0] = np.abs(Z[:, 0])
    return x_i, P_i, X_j, P_j, Z


ROUNDS = 3


def median_us(fn, blocks, per_block):
    """Wall time of one fn() call [us]: median over blocks of per_block calls, after a
    warm-up; the lowest median of ROUNDS rounds (the dev machine is shared, and
    contention only ever adds time)."""
    for _ in range(max(10, blocks // 10) * per_block):
        fn()
    best = math.inf
    for _ in range(ROUNDS):
        times = []
        for _ in range(blocks):
            t0 = time.perf_counter_ns()
            for _ in range(per_block):
                fn()
            times.append((time.perf_counter_ns() - t0) / per_block)
        best = min(best, statistics.median(times))
    return best / 1e3


def bench_merit(problem, R, blocks):
    """(batch, batch check=False, loop of dmv_update) median us for one set of candidates."""
    x_i, P_i, X_j, P_j, Z = problem
    m = X_j.shape[0]

    def loop():
        return [dmv_update(x_i, P_i, X_j[k], P_j[k], Z[k], R, check=False).trace for k in range(m)]

    t_b = median_us(lambda: dmv_merit_batch(x_i, P_i, X_j, P_j, Z, R), blocks, 5)
    t_bf = median_us(lambda: dmv_merit_batch(x_i, P_i, X_j, P_j, Z, R, check=False), blocks, 5)
    t_l = median_us(loop, blocks, 1)
    traces, _ = dmv_merit_batch(x_i, P_i, X_j, P_j, Z, R)
    assert np.allclose(traces, loop(), rtol=1e-12, atol=0)
    return t_b, t_bf, t_l


def bench_drivers(inv, blocks):
    """(python loop of solve_u, solve_u_batch) median us for an (m, 5) array of invariants."""
    cols = [inv[:, k].copy() for k in range(5)]
    rows = inv.tolist()
    t_loop = median_us(lambda: [solve_u(*r) for r in rows], blocks, 1)
    t_vec = median_us(lambda: solve_u_batch(*cols), blocks, 1)
    return t_loop, t_vec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke run)')
    args = parser.parse_args(argv)
    global ROUNDS
    ROUNDS = 1 if args.quick else 3
    blocks = 30 if args.quick else 300
    rng = np.random.default_rng(2024)
    R = MeasurementNoise().R

    # one update: 64 different problems, cycled
    pool = [problems(rng, 1) for _ in range(64)]
    singles = [(p[0], p[1], p[2][0], p[3][0], p[4][0], R) for p in pool]
    it = iter(range(10**12))

    def one(check):
        k = next(it) % len(singles)
        return dmv_update(*singles[k], check=check)

    t_checked = median_us(lambda: one(True), blocks, 20)
    t_fast = median_us(lambda: one(False), blocks, 20)
    res = [dmv_update(*s) for s in singles]
    evals = [r.n_evals for r in res if r.omega < 1.0]
    frac_one = sum(r.omega == 1.0 for r in res) / len(res)

    # the omega* search alone, on the same problems
    invs = []
    for s in singles:
        x_i, P_i, x_j, P_j, z, Rm = s
        H_i, H_j = measurement_jacobians(x_i, x_j)
        A = H_j[:, :2] @ P_j[:2, :2] @ H_j[:, :2].T
        B = H_i @ P_i @ H_i.T
        invs.append(
            [
                float(v)
                for v in pencil_invariants(
                    A[0, 0],
                    A[0, 1],
                    A[1, 1],
                    B[0, 0],
                    B[0, 1],
                    B[1, 1],
                    Rm[0, 0],
                    Rm[0, 1],
                    Rm[1, 1],
                )
            ]
        )
    it2 = iter(range(10**12))
    t_search = median_us(lambda: solve_u(*invs[next(it2) % len(invs)]), blocks, 50)

    print(
        f'dmv_sched.core benchmark  (python {platform.python_version()}, numpy {np.__version__}, '
        f'{platform.machine()})'
    )
    print()
    print('one DMV update (teammate, 3x3 P_j)            median us')
    print(f'  dmv_update, validated (default)             {t_checked:9.1f}')
    print(f'  dmv_update, check=False                     {t_fast:9.1f}')
    print(f'  omega* search alone (solve_u)               {t_search:9.1f}')
    print(
        f'  objective evaluations when omega* < 1       median {statistics.median(evals):.0f}, '
        f'mean {statistics.mean(evals):.2f}, max {max(evals)}; omega* = 1 in {frac_one:.0%}'
    )
    print()
    print('SG merit: trace(P_i+) for m candidates        median us per call (per candidate)')
    print(
        f'  {"m":>3}  {"batch":>16}  {"batch check=False":>20}  {"loop of dmv_update":>20}  '
        f'{"loop/batch":>10}'
    )
    for m in (4, 8, 16, 32):
        t_b, t_bf, t_l = bench_merit(problems(rng, m), R, blocks)
        print(
            f'  {m:>3}  {t_b:8.1f} ({t_b / m:5.1f})  {t_bf:11.1f} ({t_bf / m:5.1f})  '
            f'{t_l:11.1f} ({t_l / m:5.1f})  {t_l / t_bf:10.2f}'
        )
    print()
    print('omega* search drivers (same steps, bit-identical results)   median us per call')
    print(f'  {"m":>5}  {"python loop of solve_u":>24}  {"vectorized solve_u_batch":>26}')
    cols_all = np.array(invs * 16)
    for m in (4, 32, 128, 1024):
        t_loop, t_vec = bench_drivers(cols_all[:m], max(10, blocks // 10))
        print(f'  {m:>5}  {t_loop:24.1f}  {t_vec:26.1f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
