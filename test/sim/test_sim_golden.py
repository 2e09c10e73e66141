"""Golden figures of the offline engine on a 20 s window, for every scheduler (issue 18).

The window: Dataset 6 (embedded) from 600 s, 20 s, synthetic inter-robot measurements at
1 Hz (seed 3), robots 1 and 2 fusing landmarks, q = 2, the default models and gate
(dnn: surrogate_trace_heldout since the held-out default of issue 16).
The figures (team RMSE, NEES, trace ratio to the exhaustive optimum, decision
agreement and counts) were produced by this code and are pinned to 1e-7 relative: any
change to the estimation, the scheduling, the engine's event order or the metrics
moves them. A change that is meant to move them must say so and regenerate the table:

    .venv/bin/python test/sim/test_sim_golden.py

One exception, measured: the decision agreements (agree_sg, agree_optimal) may differ by
one decision across CPUs. On this window 27 of dnn's 100 reference decisions have two
q-subsets of exactly the same trace (a candidate whose update leaves trace(P) where it
is), so which set the exhaustive reference and SG's greedy name is decided by the last
bit of the BLAS kernel's rounding: 0.74 on the machine that made the table, 0.75 on
another with the same packages, every other figure equal to 1e-15. Those two keys are
held to one decision (1/decisions); the rest stays at 1e-7.
"""

from __future__ import annotations

import math

import pytest

from dmv_sched.core.scheduling import SCHEDULER_NAMES
from dmv_sched.sim.engine import EngineConfig, run_team

FLOATS = (
    'rmse_position_m',
    'rmse_heading_rad',
    'nees_mean',
    'nees_in_band',
    'trace_ratio_to_optimal',
    'top1_rate',
    'agree_sg',
    'agree_optimal',
    'payload_floats_per_step',
)
COUNTS = ('decisions', 'gated_decisions', 'measurement_steps')
COUNTERS = ('updates', 'gated', 'landmark_updates')
# set agreements: exact ties between q-subsets make them CPU-dependent by one decision
TIE_SENSITIVE = ('agree_sg', 'agree_optimal')

GOLDEN = {
    'dnn': {
        'rmse_position_m': 0.10852552206290444,
        'rmse_heading_rad': 0.058578226752408195,
        'nees_mean': 1.1941018348985317,
        'nees_in_band': 0.7849246231155779,
        'trace_ratio_to_optimal': 1.0038052723083841,
        'top1_rate': 0.81,
        'agree_sg': 0.74,
        'agree_optimal': 0.71,
        'payload_floats_per_step': 28.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09492038368520862,
            0.13449824922697548,
            0.09799281991702198,
            0.12495566061600136,
            0.08107266207415273,
        ],
    },
    'sg': {
        'rmse_position_m': 0.10283325938441838,
        'rmse_heading_rad': 0.05781560770086867,
        'nees_mean': 1.1478336219219991,
        'nees_in_band': 0.7778894472361809,
        'trace_ratio_to_optimal': 1.0016595986826724,
        'top1_rate': 1.0,
        'agree_sg': 1.0,
        'agree_optimal': 0.93,
        'payload_floats_per_step': 48.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09560641190598716,
            0.1256372888545934,
            0.08949104164027302,
            0.11650563432442737,
            0.07978641780809108,
        ],
    },
    'local_exact': {
        'rmse_position_m': 0.10068394063625108,
        'rmse_heading_rad': 0.056043550928648635,
        'nees_mean': 1.1087875698174734,
        'nees_in_band': 0.7668341708542713,
        'trace_ratio_to_optimal': 1.0029017081477634,
        'top1_rate': 0.83,
        'agree_sg': 0.87,
        'agree_optimal': 0.84,
        'payload_floats_per_step': 36.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.0956360630740201,
            0.13069471421992568,
            0.08325023405206826,
            0.11056995769775813,
            0.07281893716531777,
        ],
    },
    'metadata': {
        'rmse_position_m': 0.11043281341498937,
        'rmse_heading_rad': 0.060671276165520066,
        'nees_mean': 1.1931532278157264,
        'nees_in_band': 0.8060301507537688,
        'trace_ratio_to_optimal': 1.0162843586109669,
        'top1_rate': 0.23,
        'agree_sg': 0.4,
        'agree_optimal': 0.41,
        'payload_floats_per_step': 28.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09517153821792662,
            0.14123557431252004,
            0.10196718193689747,
            0.1250168651969572,
            0.07710641659271365,
        ],
    },
    'random': {
        'rmse_position_m': 0.08225486588156067,
        'rmse_heading_rad': 0.06145600424500506,
        'nees_mean': 0.9244420892512706,
        'nees_in_band': 0.699497487437186,
        'trace_ratio_to_optimal': 1.056920184498553,
        'top1_rate': 0.23,
        'agree_sg': 0.08,
        'agree_optimal': 0.09,
        'payload_floats_per_step': 24.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09516295071486368,
            0.11494587166096694,
            0.06064173284811013,
            0.07638969536392676,
            0.0452544902158175,
        ],
    },
    'optimal': {
        'rmse_position_m': 0.10495101871421883,
        'rmse_heading_rad': 0.05973695096868184,
        'nees_mean': 1.1649239119904606,
        'nees_in_band': 0.7849246231155779,
        'trace_ratio_to_optimal': 1.0,
        'top1_rate': 0.6,
        'agree_sg': 0.97,
        'agree_optimal': 1.0,
        'payload_floats_per_step': 48.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 200,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09560641190598716,
            0.13682908692409707,
            0.08619232451265277,
            0.1162562748160106,
            0.07915907011045509,
        ],
    },
    'all': {
        'rmse_position_m': 0.10462213465846318,
        'rmse_heading_rad': 0.05839378028295745,
        'nees_mean': 1.1302362703569,
        'nees_in_band': 0.7648241206030151,
        'trace_ratio_to_optimal': 1.0048978162597964,
        'top1_rate': 0.44,
        'agree_sg': 0.0,
        'agree_optimal': 0.0,
        'payload_floats_per_step': 48.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 400,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09537895299471894,
            0.13188131514449059,
            0.09073469330373762,
            0.11882972749195574,
            0.07671923252433499,
        ],
    },
    'none': {
        'rmse_position_m': 0.07365785441090077,
        'rmse_heading_rad': 0.08067390650228627,
        'nees_mean': 0.711377173684031,
        'nees_in_band': 0.5025125628140703,
        'trace_ratio_to_optimal': 3.0025134936691877,
        'top1_rate': None,
        'agree_sg': 0.0,
        'agree_optimal': 0.0,
        'payload_floats_per_step': 0.0,
        'decisions': 100,
        'gated_decisions': 0,
        'measurement_steps': 368,
        'updates': 0,
        'gated': 0,
        'landmark_updates': 105,
        'rmse_per_robot': [
            0.09536879956365742,
            0.11288733079129447,
            0.04665224409624368,
            0.04919824263658561,
            0.02630097414445353,
        ],
    },
}


def window():
    from dmv_sched.io.synthetic import synthesize_measurements
    from dmv_sched.io.utias import load_dataset

    return synthesize_measurements(load_dataset('embedded').slice(600, 20), 1.0, seed=3)


def figures(ds, scheduler: str) -> dict:
    s = run_team(ds, EngineConfig(scheduler=scheduler, landmarks_for=(1, 2), seed=5)).summary()
    out = {k: s.get(k) for k in FLOATS + COUNTS}
    out.update({k: s['counters'].get(k, 0) for k in COUNTERS})
    out['rmse_per_robot'] = [s['per_robot'][r]['rmse_position_m'] for r in sorted(s['per_robot'])]
    return out


@pytest.fixture(scope='module')
def golden_window():
    return window()


def test_every_scheduler_has_golden_figures():
    assert set(GOLDEN) == set(SCHEDULER_NAMES)


@pytest.mark.parametrize('scheduler', SCHEDULER_NAMES)
def test_golden_figures(golden_window, scheduler):
    got = figures(golden_window, scheduler)
    want = GOLDEN[scheduler]
    assert got.keys() == want.keys()
    for k, v in want.items():
        if k in TIE_SENSITIVE and v is not None:
            assert abs(got[k] - v) <= 1.0 / want['decisions'] + 1e-12, k
        elif v is None or isinstance(v, int):
            assert got[k] == v, k
        elif isinstance(v, list):
            assert got[k] == pytest.approx(v, rel=1e-7), k
        else:
            assert math.isfinite(got[k]) and got[k] == pytest.approx(v, rel=1e-7), k


if __name__ == '__main__':
    ds = window()
    print('GOLDEN = {')
    for name in SCHEDULER_NAMES:
        print(f'    {name!r}: {figures(ds, name)!r},')
    print('}')
