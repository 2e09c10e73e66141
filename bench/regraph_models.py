"""Convert row-graph models of the earlier layout (23 nodes, summed excess) to the per-row one.

Usage (from the repository root; seconds):

    python bench/regraph_models.py [STEM ...]   # default: the two shipped held-out models

The weights are read from the old graph's initializers and written into the layout of
:func:`dmv_sched.learning.training.rowgraph.graph_from_parts` (the guard's gates and the first
hidden layer in one Gemm, a per-row ``excess``, the prior through the hidden layers): the
predicted traces agree to rounding and the guard flags the same rows. Prints the check on
2,000 random rows, rewrites the .onnx and the card's sha256 and ``onnx`` fields.
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from dmv_sched.learning.errors import LearningError  # noqa: E402
from dmv_sched.learning.rowfeatures import rows_from  # noqa: E402
from dmv_sched.learning.rowmodel import RowSurrogate  # noqa: E402
from dmv_sched.learning.training.rowgraph import graph_from_parts  # noqa: E402

STEMS = ('surrogate_trace_heldout', 'surrogate_position_cov_heldout')


def regraph(blob: bytes) -> bytes:
    """The graph of the earlier layout (summed ``excess`` (1, 1)) in today's, same weights."""
    import onnx
    from onnx import numpy_helper

    model = onnx.load_from_string(blob)
    init = {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
    if 'e_prior' not in init or 'g_sum' in init:
        raise LearningError('regraph reads the earlier row-graph layout (a summed excess) only')
    K = int(model.graph.input[0].type.tensor_type.shape.dim[1].dim_value)
    n_hidden = sum(1 for k in init if k.startswith('W') and k[1:].isdigit())
    layers = [(init[f'W{k}'], init[f'b{k}']) for k in range(n_hidden)]
    layers.append((init['W_out'], init['b_out']))
    e = init['e_prior'][:, 0]
    prior = int(np.flatnonzero(e)[0]) if e.any() else None
    front = {k: init[k] for k in ('Wk', 'ck', 'S', 'Gp', 'Gx', 'H')}
    return graph_from_parts(front, init['Wg'], init['bg'], layers, prior, K, model.graph.name)


def _rows(metadata: str, n: int = 2000) -> np.ndarray:
    rng = np.random.default_rng(0)
    A = rng.normal(size=(n, 3, 3))
    P = A @ A.transpose(0, 2, 1) * 10 ** rng.uniform(-4, 0, (n, 1, 1)) + 1e-5 * np.eye(3)
    x = rng.normal(size=(n, 3))
    z = np.c_[rng.uniform(0.3, 12, n), rng.uniform(-3, 3, n)]
    R = np.broadcast_to(np.diag([0.147**2, 0.1**2]), (n, 2, 2))
    if metadata == 'trace':
        meta = 10 ** rng.uniform(-4, 1, n)
    else:
        meta = np.c_[10 ** rng.uniform(-4, 1, n), np.zeros(n), 10 ** rng.uniform(-4, 1, n)]
    return rows_from(x, P, R, meta, z)


def main(argv=None) -> int:
    """Convert, check, write."""
    stems = (argv if argv is not None else sys.argv[1:]) or STEMS
    for stem in stems:
        path = ROOT / 'dmv_sched' / 'models' / f'{stem}.onnx'
        card_path = path.with_suffix('.json')
        card = json.loads(card_path.read_text())
        old = RowSurrogate.load(path)
        blob = regraph(path.read_bytes())
        sha = hashlib.sha256(blob).hexdigest()
        with tempfile.TemporaryDirectory() as tmp:
            (Path(tmp) / f'{stem}.onnx').write_bytes(blob)
            (Path(tmp) / f'{stem}.json').write_text(json.dumps({**card, 'sha256': sha}))
            new = RowSurrogate.load(Path(tmp) / f'{stem}.onnx')
            rows = _rows(old.metadata)
            t_old, _ = old.run(rows)
            t_new, ex = new.run_rows(rows)
        same = np.array_equal(old.outside(rows), ex > 0)
        diff = float(np.max(np.abs(t_new / t_old - 1.0)))
        print(
            f'{stem}: max rel. trace difference {diff:.1e}, outside rows equal: {same} '
            f'({int((ex > 0).sum())} of {len(rows)})'
        )
        if not (same and diff < 1e-12):
            print(f'ERROR: {stem}: the converted graph differs; not written')
            return 1
        path.write_bytes(blob)
        card['sha256'] = sha
        card['onnx']['guard'] = (
            'excess (N, 1): per row, the sum over features of max(0, |f - centre| / half-width - 1)'
        )
        card['onnx']['layout'] = 'per-row guard, 20 nodes (converted by bench/regraph_models.py)'
        card_path.write_text(json.dumps(card, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
