"""Benchmark: scheduling CPU per decision of ``dnn`` vs ``sg`` for m = 4, 8, 16, 32 candidates.

Usage (from the repository root; a timed measurement: run it under the heavy lock):

    python bench/bench_schedulers.py [--model ONNX] [--q 2] [--decisions 200] [--sizes 4,8,16,32]
        [--repeats 3] [--engine-repeats 3]

The seed paper's Table I claim: SG needs m (m - q) DMV merit evaluations (each an omega
line search, O(n^3 + n_z^2 n^2)) per decision, DNN m (m - q) forward passes of a small MLP.
Decisions are real ones: for each m, a synthetic team of m + 1 robots (``dmv_sched.sim.world``,
an 8 m x 8 m arena, all-round sensing so every teammate is a candidate, landmarks for robots 1
and 2) runs through the offline engine and its decisions with m candidates are recorded (robot
i's belief, the candidates with their metadata, the teammates' beliefs). Per decision the
greedy loop of Algorithm 1 runs with budget q: rank all candidates, apply the best with DMV,
rank the remaining, ... The time counted is the scheduler's ranking only (``Scheduler.rank``:
for ``dnn`` the candidate rows and the onnxruntime call, for ``sg`` the batched true-merit DMV),
as the engine and the agent node count it (thread CPU time); the applied DMV updates are the
same for both and not counted. All schedulers are measured side by side in the same run,
interleaved. Prints a Markdown table with the median CPU per decision and the ratios (also for
``local_exact`` and the ``position_cov`` surrogate), the guard's rate (rankings that left the
fast path), and where one ``dnn`` ranking call of m = 4 spends its time.

Both routes in one run: for ``dnn`` and ``sg`` engine runs of the scheduler itself
(``--engine-repeats``, the two alternating, the run of the lowest median kept) record
the engine's per-decision CPU (the agent's count, as ``sched_cpu_us_per_decision``) and its
decisions, which the bench loop then replays: the engine / loop factor of each scheduler on
the same decisions is printed. At m = 4 the ranking call is also timed in the engine and
repeated at once with the same arguments: the engine's work between decisions evicts the
caches, and a short call of many small steps (``dnn``: ~20 onnxruntime kernels) pays for it
more than ``sg``'s fewer, larger numpy steps. Also at m = 4: a bound call of a one-node
graph timed in the engine before each ranking (:class:`OneNodeCall`), two of which per
decision are onnxruntime's fixed cost, the floor of any graph; the rest of ``dnn``'s figure
is its graph's kernels and the Python around the call.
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
from dmv_sched.learning.schedulers import build_scheduler  # noqa: E402


def _world(m: int, seed: int):
    from dmv_sched.sim.world import generate_world

    return generate_world(robots=m + 1, duration_s=60.0, arena_m=(8.0, 8.0), seed=seed)


def _capture_into(out: list, m: int, n: int):
    """An engine ``on_decision`` hook: up to ``n`` decisions with ``m`` candidates whose
    teammates' beliefs are all known, appended to ``out`` as (own belief, candidates,
    beliefs)."""

    def capture(rid, report, belief_at):
        cands = report.candidate_objs
        if len(cands) == m and len(out) < n:
            beliefs = {c.target_id: belief_at(c.target_id, report.stamp_ns) for c in cands}
            if all(b is not None for b in beliefs.values()):
                out.append((report.pre_update, list(cands), beliefs))

    return capture


def engine_decisions(m: int, n: int, seed: int):
    """Up to ``n`` real decisions with m candidates: (own belief, candidates, beliefs)."""
    from dmv_sched.sim.engine import EngineConfig, run_team

    out = []
    k = 0
    while len(out) < n and k < 20:
        world = _world(m, seed + k)

        cfg = EngineConfig(scheduler='metadata', q=2, landmarks_for=(1, 2), oracle=False)
        run_team(world, cfg, on_decision=_capture_into(out, m, n))
        k += 1
    return out


def engine_route(m: int, seed: int, scheduler: str, model=None, n: int = 200, repeats: int = 1):
    """Both routes on the same decisions: the engine's accounting and the bench loop.

    One engine run of ``scheduler`` on the first world of m records, per decision with m
    candidates, the CPU the engine's agent counted (``Decision.sched_cpu_ns``, the figure
    behind ``sched_cpu_us_per_decision``) and the decision itself; then the bench loop
    replays up to ``n`` of those decisions with a fresh scheduler of the same name (after a
    warm-up), ``repeats`` times, the lowest median kept. Returns
    (engine median [us], engine mean over all decisions [us], loop median [us], decisions).
    """
    from dmv_sched.sim.engine import EngineConfig, run_team

    kw = {} if model is None else {'model_path': model}
    cfg = EngineConfig(scheduler=scheduler, q=2, landmarks_for=(1, 2), oracle=False, **kw)
    seen = []
    capture = _capture_into(seen, m, n)

    res = run_team(_world(m, seed), cfg, on_decision=capture)
    eng = [d.sched_cpu_ns for d in res.decisions if d.m == m]
    sched = build_scheduler(scheduler, model_path=model)
    for team in seen[:5]:
        decision_cpu_ns(sched, *team, 2)
    loop = min(
        statistics.median(decision_cpu_ns(sched, *team, 2) for team in seen) for _ in range(repeats)
    )
    mean = float(res.summary()['sched_cpu_us_per_decision'])
    return statistics.median(eng) / 1e3, mean, loop / 1e3, len(seen)


def first_and_repeat(m: int, seed: int, scheduler: str, model=None) -> tuple[float, float]:
    """Median CPU [us] of a ranking call in the engine and of the same call repeated at once.

    Each robot's ``rank`` is timed, then called again with the same arguments (its result
    dropped; the counters move, the decisions do not): the repeat finds onnxruntime's and
    numpy's code and data in the caches the engine's work between decisions evicts.
    """
    from dmv_sched.sim.engine import EngineConfig, run_team
    from dmv_sched.sim.settings import robot_scheduler

    kw = {} if model is None else {'model_path': model}
    cfg = EngineConfig(scheduler=scheduler, q=2, landmarks_for=(1, 2), oracle=False, **kw)
    first: list[int] = []
    again: list[int] = []

    def factory(rid):
        s = robot_scheduler(cfg, rid)
        rank = s.rank

        def timed(own, cands, beliefs, budget):
            t0 = time.thread_time_ns()
            out = rank(own, cands, beliefs, budget)
            t1 = time.thread_time_ns()
            rank(own, cands, beliefs, budget)
            t2 = time.thread_time_ns()
            if len(cands) == m:
                first.append(t1 - t0)
                again.append(t2 - t1)
            return out

        s.rank = timed
        return s

    run_team(_world(m, seed), cfg, scheduler_factory=factory)
    return statistics.median(first) / 1e3, statistics.median(again) / 1e3


class OneNodeCall:
    """A bound onnxruntime call of a one-node graph (Relu over m rows of K float64).

    The floor of any graph's call: onnxruntime's fixed cost per ``run_with_iobinding``,
    with the product's session options and the same binding as ``RowRanker``'s.
    """

    def __init__(self, m: int, width: int) -> None:
        """Build the graph and bind an (m, width) input and output."""
        import onnx.helper as oh
        import onnxruntime as ort
        from onnx import TensorProto

        from dmv_sched.learning.surrogate import _session_options

        io = [oh.make_tensor_value_info(n, TensorProto.DOUBLE, ['N', width]) for n in 'xy']
        graph = oh.make_graph([oh.make_node('Relu', ['x'], ['y'])], 'one_node', io[:1], io[1:])
        model = oh.make_model(graph, opset_imports=[oh.make_opsetid('', 17)])
        model.ir_version = 9
        self.session = ort.InferenceSession(
            model.SerializeToString(), _session_options(), providers=['CPUExecutionProvider']
        )
        self.x = np.ones((m, width))
        self.y = np.zeros((m, width))
        b = self.session.io_binding()
        b.bind_ortvalue_input('x', ort.OrtValue.ortvalue_from_numpy(self.x))
        b.bind_ortvalue_output('y', ort.OrtValue.ortvalue_from_numpy(self.y))
        self._binding = b
        self._run = self.session._sess.run_with_iobinding
        self._args = (b._iobinding, ort.RunOptions())

    def __call__(self) -> None:
        """One call."""
        self._run(*self._args)


def one_node_in_engine(m: int, seed: int, model=None) -> float:
    """Median CPU [us] of a one-node onnxruntime call made in the engine before a ranking.

    A ``dnn`` engine run on the world of m; before each robot's ranking of m candidates a
    bound one-node call (:class:`OneNodeCall`, one per robot, as the ranker's session is)
    is timed; the ranking itself runs untimed and unchanged. Two such calls per decision
    are what any graph costs there before its first kernel.
    """
    from dmv_sched.sim.engine import EngineConfig, run_team
    from dmv_sched.sim.settings import robot_scheduler

    kw = {} if model is None else {'model_path': model}
    cfg = EngineConfig(scheduler='dnn', q=2, landmarks_for=(1, 2), oracle=False, **kw)
    spent: list[int] = []

    def factory(rid):
        s = robot_scheduler(cfg, rid)
        call = OneNodeCall(m, s.surrogate.width) if hasattr(s, 'surrogate') else None
        rank = s.rank

        def timed(own, cands, beliefs, budget):
            if call is not None and len(cands) == m:
                t0 = time.thread_time_ns()
                call()
                spent.append(time.thread_time_ns() - t0)
            return rank(own, cands, beliefs, budget)

        s.rank = timed
        return s

    run_team(_world(m, seed), cfg, scheduler_factory=factory)
    return statistics.median(spent) / 1e3 if spent else float('nan')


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
    ap.add_argument('--pc-model', default=None, help='position_cov surrogate (default: shipped)')
    ap.add_argument('--q', type=int, default=2)
    ap.add_argument('--decisions', type=int, default=200, help='decisions per size')
    ap.add_argument('--sizes', default='4,8,16,32')
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--repeats', type=int, default=3, help='medians taken, the lowest kept')
    ap.add_argument(
        '--engine-repeats',
        type=int,
        default=3,
        help='engine runs per scheduler and m, alternating dnn and sg; the lowest median kept',
    )
    ap.add_argument(
        '--no-position-cov-dnn', action='store_true', help='skip the position_cov surrogate'
    )
    args = ap.parse_args(argv)
    sizes = [int(v) for v in args.sizes.split(',')]
    scheds = {
        'dnn': build_scheduler('dnn', model_path=args.model),
        'sg': build_scheduler('sg'),
        'local_exact': build_scheduler('local_exact', metadata='position_cov'),
    }
    if not args.no_position_cov_dnn:
        scheds['dnn_pc'] = build_scheduler('dnn', metadata='position_cov', model_path=args.pc_model)
    rows = []
    for m in sizes:
        teams = engine_decisions(m, args.decisions, args.seed + 100 * m)
        before = {k: dict(getattr(s, 'counters', {})) for k, s in scheds.items()}
        best: dict[str, float] = {}
        for _ in range(args.repeats):  # lowest of the medians: the shared machine's noise
            for name, sched in scheds.items():
                for team in teams[:5]:  # warm-up (onnxruntime first calls, caches)
                    decision_cpu_ns(sched, *team, args.q)
                t = statistics.median(decision_cpu_ns(sched, *team, args.q) for team in teams)
                best[name] = min(best.get(name, np.inf), t / 1e3)
        guard = {}
        for k, s in scheds.items():
            c = getattr(s, 'counters', {})
            if c:
                ranked = c['dnn_rankings'] - before[k]['dnn_rankings']
                guard[k] = (c['dnn_ood_rankings'] - before[k]['dnn_ood_rankings']) / max(1, ranked)
        # the engine's accounting, and the bench loop on the engine's own decisions: the
        # two schedulers' engine runs alternate, the run of the lowest engine median kept
        eng: dict[str, tuple] = {}
        for _ in range(args.engine_repeats):
            for name, model in (('dnn', args.model), ('sg', None)):
                got = engine_route(m, args.seed + 100 * m, name, model, args.decisions)
                if name not in eng or got[0] < eng[name][0]:
                    eng[name] = got
        rows.append((m, len(teams), best, guard, eng))
        print(f'm = {m}: ' + ', '.join(f'{k} {v:.1f} us' for k, v in best.items()), file=sys.stderr)
    print(
        f'Scheduling CPU per decision (lowest of {args.repeats} medians of up to '
        f'{args.decisions} engine decisions, q = {args.q}); {platform.python_implementation()} '
        f'{platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs'
    )
    print()
    names = list(scheds)
    head = ' | '.join(f'{n} [us]' for n in names)
    extra = ' dnn_pc / sg |' if 'dnn_pc' in scheds else ''
    print(f'| m | decisions | {head} | dnn / sg |{extra} guard (dnn, dnn_pc) |')
    print('|---:|---:|' + '---:|' * (len(names) + 2 + bool(extra)))
    for m, n, best, guard, _eng in rows:
        cells = ' | '.join(f'{best[n_]:.1f}' for n_ in names)
        pc = f' {best["dnn_pc"] / best["sg"]:.3f} |' if extra else ''
        g = ', '.join(f'{100 * v:.1f} %' for v in guard.values())
        print(f'| {m} | {n} | {cells} | {best["dnn"] / best["sg"]:.3f} |{pc} {g} |')
    print()
    print(
        "Both routes on the same decisions: each scheduler's own engine run (the engine's "
        'per-decision CPU, decisions with m candidates) and the bench loop replaying those '
        'decisions right after, in this run:'
    )
    print()
    print(
        '| m | decisions (dnn, sg) | engine dnn [us] | engine sg [us] | engine dnn / sg | '
        'loop dnn [us] | loop sg [us] | loop dnn / sg | engine / loop (dnn, sg) | '
        'sched_cpu_us_per_decision (dnn, sg) | its dnn / sg |'
    )
    print('|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|')
    for m, _n, _best, _guard, eng in rows:
        (ed, md, ld, nd), (es, ms, ls, ns) = eng['dnn'], eng['sg']
        print(
            f'| {m} | {nd}, {ns} | {ed:.1f} | {es:.1f} | {ed / es:.3f} | {ld:.1f} | {ls:.1f} | '
            f'{ld / ls:.3f} | {ed / ld:.2f}, {es / ls:.2f} | {md:.1f}, {ms:.1f} | {md / ms:.3f} |'
        )
    print()
    print(
        "engine: medians of `Decision.sched_cpu_ns` (the agent's thread CPU around "
        '`Scheduler.rank`) of a `dmv_sched.sim.engine.run_team` on the first world of each '
        f'm, the lowest of {args.engine_repeats} runs (dnn and sg alternating); '
        "sched_cpu_us_per_decision: that run's summary (mean over all decisions); loop: the "
        'same decisions replayed by the bench loop (median)'
    )
    if 4 in sizes:
        floor = one_node_in_engine(4, args.seed + 400, args.model)
        sg4 = next(eng['sg'][0] for m, *_r, eng in rows if m == 4)
        print()
        print(
            f'A one-node onnxruntime call in the engine (m = 4, before each ranking): '
            f'{floor:.1f} us; two per decision = {2 * floor / sg4:.3f}x sg in the engine '
            f'({sg4:.1f} us per decision above): the floor of any graph there'
        )
        fr = {
            n: first_and_repeat(4, args.seed + 400, n, mo)
            for n, mo in (('dnn', args.model), ('sg', None))
        }
        print()
        print('One ranking call of m = 4 in the engine, and the same call repeated at once:')
        print()
        print('| scheduler | in the engine [us] | repeated at once [us] | ratio |')
        print('|---|---:|---:|---:|')
        for n_, (a, b) in fr.items():
            print(f'| {n_} | {a:.1f} | {b:.1f} | {a / b:.2f} |')
        print()
        print(breakdown(args.model))
    return 0


def _per_call_us(fn, n: int = 3000) -> float:
    best = np.inf
    for _ in range(3):
        t0 = time.thread_time_ns()
        for _ in range(n):
            fn()
        best = min(best, (time.thread_time_ns() - t0) / n / 1e3)
    return best


def breakdown(model=None, m: int = 4) -> str:
    """Markdown table: where one ``dnn`` ranking call of m candidates spends its CPU."""
    from dmv_sched.core.dmv import dmv_merit_batch

    own, cands, beliefs = engine_decisions(m, 1, 7)[0]
    dnn = build_scheduler('dnn', model_path=model)
    parts = []
    if hasattr(dnn, 'ranker'):  # a row-graph model: the guarded scheduler
        rk = dnn.ranker
        vals = rk.rows(own, cands)
        rk(own, cands)
        raw = rk._runs[m][1]
        y = rk._y[:m, 0]
        parts += [
            ('candidate rows (own belief + z, R, metadata) as floats', lambda: rk.rows(own, cands)),
            ('write the float64 buffer', lambda: rk._flat.__setitem__(slice(0, len(vals)), vals)),
            (
                'onnxruntime run_with_iobinding (features, guard, MLP, decoder)',
                lambda: rk._run(raw, rk._opts),
            ),
            ('copy merits, argsort, tolist', lambda: y.copy().argsort(kind='stable').tolist()),
            ('= ranker call', lambda: rk(own, cands)),
        ]
        try:
            one = OneNodeCall(m, rk._K)
            parts.append(('a one-node onnxruntime graph, bound (the floor of any graph)', one))
        except ImportError:  # the onnx package (training extra) builds the graph
            pass
    parts.append(('= dnn rank()', lambda: dnn.rank(own, cands, beliefs, 2)))
    X_j = np.array([beliefs[c.target_id].x for c in cands])
    P_j = np.array([beliefs[c.target_id].P for c in cands])
    Ra = np.array([c.R for c in cands])
    Z = np.array([c.z for c in cands])
    parts += [
        ('sg: dmv_merit_batch, check=False', lambda: dmv_merit_batch(
            own.x, own.P, X_j, P_j, None, Ra, check=False)),
        ('sg: dmv_merit_batch, check=True', lambda: dmv_merit_batch(own.x, own.P, X_j, P_j, Z, Ra)),
    ]  # fmt: skip
    lines = [f'One ranking call, m = {m} (lowest of 3 means of 3,000 calls):', '']
    lines += ['| part | us |', '|---|---:|']
    lines += [f'| {name} | {_per_call_us(fn):.1f} |' for name, fn in parts]
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
