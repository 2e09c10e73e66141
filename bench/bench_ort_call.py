"""The onnxruntime floor under the dnn scheduler: one bare session call on the shipped model.

Run: .venv/bin/python bench/bench_ort_call.py [--rows 4] [--calls 5000]

The dnn scheduler's fast path (``SingleBeliefPredictor``) already writes features into a
preallocated buffer bound to the session (IOBinding). What is left per ranking is the
C-level ``run_with_iobinding`` call itself, measured here with the session options the
package uses (1 thread, sequential, all graph optimizations) and two variants of them.
Algorithm 1 with q = 2 makes two such calls per decision, so twice the figure is a lower
bound on dnn's CPU per decision before any feature is computed.

Each figure: the lowest of 5 means over ``--calls`` calls, after 2,000 warm-up calls.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import onnxruntime as ort

from dmv_sched.learning.surrogate import default_model_path


def session(path: str, **entries: str) -> ort.InferenceSession:
    """A session with the package's options plus config ``entries``."""
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    for key, value in entries.items():
        opts.add_session_config_entry(key, value)
    return ort.InferenceSession(path, opts, providers=['CPUExecutionProvider'])


def bare_call_us(sess: ort.InferenceSession, rows: int, calls: int) -> float:
    """Microseconds per ``run_with_iobinding`` call on ``rows`` candidates."""
    inp = sess.get_inputs()[0]
    x = np.zeros((rows, inp.shape[1]), dtype=np.float32)
    y = np.zeros((rows, 1), dtype=np.float32)
    binding = sess.io_binding()
    binding.bind_ortvalue_input(inp.name, ort.OrtValue.ortvalue_from_numpy(x))
    binding.bind_ortvalue_output(sess.get_outputs()[0].name, ort.OrtValue.ortvalue_from_numpy(y))
    run, raw, opts = sess._sess.run_with_iobinding, binding._iobinding, ort.RunOptions()
    for _ in range(2000):
        run(raw, opts)
    best = float('inf')
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(calls):
            run(raw, opts)
        best = min(best, (time.perf_counter() - t0) / calls * 1e6)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--rows', type=int, default=4, help='candidates per call (default 4)')
    ap.add_argument('--calls', type=int, default=5000, help='calls per timed block')
    args = ap.parse_args()
    path = str(default_model_path())
    print(f'model {path}, {args.rows} rows, onnxruntime {ort.__version__}')
    variants = {
        'package options': {},
        'no spinning': {'session.intra_op.allow_spinning': '0'},
        'no prepacking': {'session.disable_prepacking': '1'},
    }
    for label, entries in variants.items():
        us = bare_call_us(session(path, **entries), args.rows, args.calls)
        print(f'{label:16s} {us:6.2f} us per call, {2 * us:6.2f} us per decision (2 calls)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
