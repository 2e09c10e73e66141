"""Export of a trained surrogate as a *row graph*: features, guard, MLP and decoder in ONNX.

This module owns the version-2 model graph (training side; it needs the ``onnx`` package of
the ``train`` extra). The graph takes raw belief rows (:mod:`dmv_sched.learning.rowfeatures`)
and gives, in one onnxruntime call:

- ``trace`` (N, 1) float64: the predicted trace(P_i+) [m^2 + rad^2] of each row;
- ``excess`` (N, 1) float64: per row, the sum over features of how far (in half-widths of
  the training range) a feature lies outside the card's ``feature_ranges``; 0 when the row is
  inside, > 0 when it is outside, NaN or inf when a feature is undefined (a log of a
  non-positive number): the guard's trigger, and which rows the fallback takes.

Nodes (onnxruntime costs ~0.4-0.7 us per node on this machine whatever the tensor size, so
the algebra is folded into as few nodes as the math allows; 20 with three hidden layers):
the harmonics ``Cos(rows Wk + c)``, the linear forms ``rows S``, their product, the positive
quantities and cross terms, one ``Log``, the correlations, then one ``Concat`` of all logs
and correlations (the base). One Gemm and one Relu on the base give both the guard's gates
(both sides of every range) and the first hidden layer (the selection and order of the
spec's features and the ``StandardScaler`` folded into its weights); a MatMul sums each row's
gates (``excess``), the next layer reads the gates with zero weights. The decoder's prior,
log trace(P_i), rides through the hidden layers as relu(v) and relu(-v) (two extra units per
layer; relu(v) - relu(-v) = v exactly), so the output Gemm adds it and ``Exp`` decodes.
(The earlier layout, 23 nodes with a summed (1, 1) ``excess``, still loads;
``bench/regraph_models.py`` converted the shipped models with the same weights.)
Everything runs in float64, so the graph agrees with scikit-learn to rounding. It must not
decide what to train: :mod:`dmv_sched.learning.training.protocol` calls it.
"""

from __future__ import annotations

import numpy as np

from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.rowfeatures import GUARD_TOLERANCE, RowAlgebra, guard_box

#: the graph's input and outputs
ROWS_INPUT = 'rows'
OUTPUTS = ('trace', 'excess')
OPSET = 17


def _mlp_weights(pipe) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W, b) of each layer, the StandardScaler folded into the first (spec feature order)."""
    scaler, mlp = pipe.named_steps['scaler'], pipe.named_steps['mlp']
    if getattr(mlp, 'activation', 'relu') != 'relu' or mlp.out_activation_ != 'identity':
        raise LearningError('the row graph exports ReLU MLPs with a linear output only')
    mu = np.asarray(scaler.mean_, dtype=np.float64)
    sd = np.asarray(scaler.scale_, dtype=np.float64)
    layers = [
        (np.asarray(W, np.float64), np.asarray(b, np.float64))
        for W, b in zip(mlp.coefs_, mlp.intercepts_, strict=True)
    ]
    W1, b1 = layers[0]
    layers[0] = (W1 / sd[:, None], b1 - (mu / sd) @ W1)
    return layers


def base_selection(alg: RowAlgebra) -> np.ndarray:
    """(Np + Nx, F): the spec's features from the base [log Q+, rho] (``base @ B``)."""
    n_pos, n_cross = alg.G_pos.shape[1], alg.G_cross.shape[1]
    n_log = alg.M.shape[1]
    internal = np.zeros((n_pos + n_cross, n_log + n_cross))
    internal[:n_pos, :n_log] = alg.M
    internal[n_pos:, n_log:] = np.eye(n_cross)
    return internal[:, alg.order]


def export_row_graph(
    pipe,
    alg: RowAlgebra,
    ranges: dict[str, list[float]],
    *,
    transform: str = 'log_ratio',
    name: str = 'dmv_sched_surrogate_rows',
) -> bytes:
    """The serialized version-2 graph of the fitted ``Pipeline(StandardScaler, MLPRegressor)``.

    Args:
        pipe: the fitted pipeline; its inputs are ``alg``'s features in spec order.
        alg: the row algebra of the feature set.
        ranges: ``{'min': [...], 'max': [...]}`` per feature (spec order), the card's
            ``feature_ranges``.
        transform: the target transform: ``log_ratio`` (output = log(trace+ / trace-)) or
            ``log`` (output = log trace+).
    """
    if transform not in ('log_ratio', 'log'):
        raise LearningError(f'the row graph decodes log_ratio or log targets; got {transform!r}')
    lo = np.asarray(ranges['min'], dtype=np.float64)
    hi = np.asarray(ranges['max'], dtype=np.float64)
    F = len(alg.names)
    if lo.shape != (F,) or hi.shape != (F,) or not (hi >= lo).all():
        raise LearningError(f'feature ranges must be {F} (min <= max) values; got {ranges!r}')
    B = base_selection(alg)
    centre, half = guard_box(lo, hi)
    # guard: Relu(+-(f - centre) / half - (1 + GUARD_TOLERANCE)) summed; f = base @ B
    edge = 1.0 + GUARD_TOLERANCE
    Wg = np.concatenate([B / half, -B / half], axis=1)
    bg = np.concatenate([-centre / half - edge, centre / half - edge])
    layers = _mlp_weights(pipe)
    W1, b1 = layers[0]
    layers[0] = (B @ W1, b1)
    K = alg.width
    Wk = np.zeros((K, alg.k.size))
    Wk[2] = alg.k  # theta = phi_i + z_bearing
    Wk[13] = alg.k
    prior = alg.trace_index if transform == 'log_ratio' else None
    front = {'Wk': Wk, 'ck': alg.c, 'S': alg.S, 'Gp': alg.G_pos, 'Gx': alg.G_cross, 'H': alg.H}
    return graph_from_parts(front, Wg, bg, layers, prior, K, name)


def graph_from_parts(front, Wg, bg, layers, prior, K, name) -> bytes:
    """The graph of the module docstring from its parts (``layers`` read the base features).

    ``prior``: index of log trace(P_i) in the base (a ``log_ratio`` target adds it to the
    output), None for a ``log`` target.
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    n_gate = Wg.shape[1]
    # the guard's gates and the first hidden layer in one Gemm and one Relu: [over, h0]
    (W0, b0), hidden, (Wo, bo) = layers[0], layers[1:-1], layers[-1]
    W0 = np.concatenate([Wg, W0], axis=1)
    b0 = np.concatenate([bg, b0])
    if prior is not None:
        # log trace(P_i) rides through the hidden layers as relu(v) and relu(-v)
        # (relu(v) - relu(-v) = v exactly), so the output Gemm adds it with its weights
        e = np.zeros((W0.shape[0], 2))
        e[prior] = (1.0, -1.0)
        W0 = np.concatenate([W0, e], axis=1)
        b0 = np.concatenate([b0, np.zeros(2)])
    consts = dict(front)
    consts['W0'], consts['b0'] = W0, b0
    consts['g_sum'] = np.r_[np.ones(n_gate), np.zeros(W0.shape[1] - n_gate)].reshape(-1, 1)
    width_prev = W0.shape[1]
    for k, (W, b) in enumerate(hidden, 1):
        # the previous layer's guard columns are read with zero weights
        Wp = np.zeros((width_prev, W.shape[1] + (2 if prior is not None else 0)))
        start = n_gate if k == 1 else 0
        Wp[start : start + W.shape[0], : W.shape[1]] = W
        bp = np.r_[b, np.zeros(2)] if prior is not None else b
        if prior is not None:
            Wp[-2:, -2:] = np.eye(2)
        consts[f'W{k}'], consts[f'b{k}'] = Wp, bp
        width_prev = Wp.shape[1]
    n_last = Wo.shape[0]
    Wout = np.zeros((width_prev, 1))
    start = n_gate if not hidden else 0
    Wout[start : start + n_last] = Wo
    if prior is not None:
        Wout[-2:, 0] = (1.0, -1.0)
    consts['W_out'], consts['b_out'] = Wout, np.asarray(bo, dtype=np.float64).reshape(1)
    nodes = [
        helper.make_node('Gemm', [ROWS_INPUT, 'Wk', 'ck'], ['angles']),
        helper.make_node('Cos', ['angles'], ['harm']),
        helper.make_node('MatMul', [ROWS_INPUT, 'S'], ['lin']),
        helper.make_node('Mul', ['lin', 'harm'], ['terms']),
        helper.make_node('MatMul', ['terms', 'Gp'], ['qpos']),
        helper.make_node('MatMul', ['terms', 'Gx'], ['qcross']),
        helper.make_node('Log', ['qpos'], ['logq']),
        helper.make_node('MatMul', ['logq', 'H'], ['loginvsd']),
        helper.make_node('Exp', ['loginvsd'], ['invsd']),
        helper.make_node('Mul', ['qcross', 'invsd'], ['rho']),
        helper.make_node('Concat', ['logq', 'rho'], ['base'], axis=1),
        helper.make_node('Gemm', ['base', 'W0', 'b0'], ['z0']),
        helper.make_node('Relu', ['z0'], ['h0']),
        # per row: the sum of the guard's columns of h0
        helper.make_node('MatMul', ['h0', 'g_sum'], ['excess']),
    ]
    prev = 'h0'
    for k in range(1, len(hidden) + 1):
        nodes.append(helper.make_node('Gemm', [prev, f'W{k}', f'b{k}'], [f'z{k}']))
        nodes.append(helper.make_node('Relu', [f'z{k}'], [f'h{k}']))
        prev = f'h{k}'
    nodes += [
        helper.make_node('Gemm', [prev, 'W_out', 'b_out'], ['logtrace']),
        helper.make_node('Exp', ['logtrace'], ['trace']),
    ]
    inits = [numpy_helper.from_array(np.asarray(v, dtype=np.float64), k) for k, v in consts.items()]
    dbl = TensorProto.DOUBLE
    graph = helper.make_graph(
        nodes,
        name,
        [helper.make_tensor_value_info(ROWS_INPUT, dbl, ['N', K])],
        [
            helper.make_tensor_value_info('trace', dbl, ['N', 1]),
            helper.make_tensor_value_info('excess', dbl, ['N', 1]),
        ],
        initializer=inits,
    )
    model = helper.make_model(
        graph,
        opset_imports=[helper.make_opsetid('', OPSET)],
        producer_name='dmv_sched',
        doc_string='trace(P_i+) surrogate of a DMV update from raw belief rows (dmv_sched)',
    )
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model.SerializeToString()
