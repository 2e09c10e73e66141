"""Offline held-out figures of model files: regret, top-1, guard rate, R^2 on fresh decisions.

Usage (from the repository root; the data take ~10-20 min on a loaded machine, run it with
``nice``; they are cached in ``--cache``):

    python bench/offline_regret.py LABEL=MODEL.onnx [LABEL=MODEL.onnx ...] [--roles val,test]

For every family of each role, fresh engine decisions (seeds 100-101, policies ``random`` and
``metadata``, every candidate of every ranking labelled by the exact merit;
``protocol.regression_samples``) are ranked by each model: regret = trace(P_i+) of the
candidate ranked first / the smallest trace(P_i+) of the ranking, minus 1 (the shipped
cards' selection metric), top-1, R^2 of log trace, trace-space R^2, MAPE, the guard's share
of candidates and of rankings, and the regret of the guarded ranking (a guarded ``trace``
ranking is the ``metadata`` heuristic's; a guarded ``position_cov`` candidate gets the exact
local merit). The ``metadata`` heuristic's regret is printed per family.
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def _guarded_scores(s, part, pred, outside):
    from dmv_sched.core.belief import Belief
    from dmv_sched.core.scheduling import Candidate
    from dmv_sched.learning.rowmodel import _local_exact_merit

    grp_out = np.zeros(part.group.max() + 1, bool)
    np.logical_or.at(grp_out, part.group, outside)
    if s.metadata == 'trace':
        return np.where(grp_out[part.group], part.metadata('trace'), pred), grp_out
    score = pred.copy()
    pc = part.metadata('position_cov')
    for i in np.flatnonzero(outside):
        own = Belief.unchecked(part.x_i[i], part.P_i[i], 0)
        score[i] = _local_exact_merit(own, [Candidate(0, part.z[i], part.R[i], None, pc[i])])[0]
    return score, grp_out


def main(argv=None) -> int:
    """Print the figures."""
    from dmv_sched.learning.rowfeatures import rows_from
    from dmv_sched.learning.rowmodel import RowSurrogate
    from dmv_sched.learning.training.protocol import regression_figures, regression_samples
    from dmv_sched.learning.training.train import selection_metrics

    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('models', nargs='+', help='LABEL=path.onnx')
    ap.add_argument('--roles', default='val,test')
    ap.add_argument('--cache', default='out/offline_regret')
    ap.add_argument('--jobs', type=int, default=2)
    args = ap.parse_args(argv)
    models = dict(m.split('=', 1) for m in args.models)
    cache = Path(args.cache)
    cache.mkdir(parents=True, exist_ok=True)
    for role in args.roles.split(','):
        f = cache / f'reg_{role}.pkl'
        if f.exists():
            data = pickle.loads(f.read_bytes())
        else:
            data = regression_samples(role, seeds=2, jobs=args.jobs)
            f.write_bytes(pickle.dumps(data))
        means = {lb: [] for lb in models}
        for k, fam in enumerate(data.meta['families']):
            part = data.subset(data.meta['family'] == k)
            meta = selection_metrics(part.y, part.metadata('trace'), part.group)
            print(f'## {role} {fam} (n {len(part)}): metadata regret {meta["regret_pct"]:.2f} %')
            for lb, path in models.items():
                s = RowSurrogate.load(path)
                args5 = (part.x_i, part.P_i, part.R, part.metadata(s.metadata), part.z)
                pred = s.predict_trace(*args5)
                outside = s.outside(rows_from(*args5))
                score, grp_out = _guarded_scores(s, part, pred, outside)
                r = regression_figures(part.y, pred)
                own = selection_metrics(part.y, pred, part.group)
                guarded = selection_metrics(part.y, score, part.group)
                means[lb].append(own['regret_pct'])
                print(
                    f'  {lb}: regret {own["regret_pct"]:.2f} % (guarded '
                    f'{guarded["regret_pct"]:.2f} %), top-1 {own["top1_accuracy"]:.3f}, R^2 log '
                    f'{r["r2_log"]:.4f}, R^2 {r["r2"]:.4f}, MAPE {r["mape_pct"]:.2f} %, guard '
                    f'{100 * outside.mean():.1f} % of candidates, '
                    f'{100 * grp_out[np.unique(part.group)].mean():.1f} % of rankings'
                )
        for lb, v in means.items():
            print(f'{role}: mean regret of {lb} {np.mean(v):.3f} %')
    return 0


if __name__ == '__main__':
    sys.exit(main())
