"""Long runs: 10^5 randomized propagation/update steps stay PD and finite, memory flat.

10^5 steps at 1-40 ms each are about 34 min of data time, 5,000 measurement steps and
about 10,000 updates: long enough for the bounded history to be full (2 s) 1,000 times
over and for any growth per step to show between 10% and the end (it was 10^6 steps,
414 s of the suite on a loaded machine, ten times this one's steps, for the same assertions).
"""

import resource

import numpy as np
import pytest

from dmv_sched.core.agent import AgentConfig, AgentCore, Metadata, RelativeMeasurement
from dmv_sched.core.belief import Belief
from dmv_sched.core.measurement import range_bearing
from dmv_sched.core.scheduling import make_scheduler

pytestmark = pytest.mark.slow


def rss_mb() -> float:
    with open('/proc/self/status') as f:
        for line in f:
            if line.startswith('VmRSS:'):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_long_run_stays_symmetric_pd_finite_and_memory_flat():
    rng = np.random.default_rng(20261213)
    steps = 100_000
    team = (1, 2, 3)
    a = AgentCore(
        AgentConfig(1, team, q=2, history_ns=2_000_000_000),
        Belief(np.zeros(3), np.eye(3) * 0.01, 1_000_000_000),
    )
    sched = make_scheduler('sg')
    t = 1_000_000_000
    rss = {}
    updates = 0
    checked = 0
    for k in range(steps):
        t += int(rng.integers(1_000_000, 40_000_000))  # 1-40 ms
        # randomized readouts, including standing still and spinning fast
        v = float(rng.choice([0.0, rng.uniform(-0.5, 1.0)]))
        w = float(rng.uniform(-3.0, 3.0))
        a.on_odometry(t, v, w)
        if k % 20 == 19:  # a measurement step with two random teammates
            meas, meta, beliefs = [], {}, {}
            for j in (2, 3):
                xj = a.belief.x + np.array([*rng.uniform(-6, 6, 2), 0.0])
                Pj = np.diag(rng.uniform(1e-4, 5.0, 3))
                if np.hypot(*(xj[:2] - a.belief.x[:2])) < 0.2:
                    continue
                z = range_bearing(a.belief.x, xj) + rng.normal(0, [0.147, 0.1])
                z[0] = abs(z[0]) + 1e-3
                meas.append(RelativeMeasurement(j, z, np.diag([0.147**2, 0.01])))
                meta[j] = Metadata(j, t, float(np.trace(Pj)))
                beliefs[j] = Belief(xj, Pj, t)
            step = a.begin_step(t, meas, meta, sched)
            while not step.done:
                for j in step.take_requests():
                    step.provide(j, beliefs[j], floats=12)
            rep = step.finish()
            updates += len(rep.chosen)
        if k % 997 == 0:
            P = a.belief.P
            assert np.all(np.isfinite(a.belief.x)) and np.all(np.isfinite(P))
            assert np.array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0.0
            checked += 1
        if k in (steps // 10, steps - 1):
            rss[k] = rss_mb()
        if a.belief.trace > 1e6:  # keep the random walk in a sane range
            a.reset(Belief(a.belief.x, np.eye(3) * 0.01, t), 'test')
    assert updates > 5_000
    assert checked > 100
    # bounded history: no growth between 10% and the end of the run
    assert rss[steps - 1] - rss[steps // 10] < 8.0, rss
    assert len(a._hist_t) < 2_000_000_000 / 1_000_000 + 2
