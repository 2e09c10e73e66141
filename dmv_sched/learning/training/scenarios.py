"""Scenario families of the surrogate's training data and of its held-out protocol.

This module owns *which situations* the learned scheduler is trained, selected and tested
on: named families of team runs (windows of the embedded UTIAS Dataset 6, synthetic teams
of :mod:`dmv_sched.sim.world`), each a seeded distribution of instances (a dataset plus the
filter's settings), and the engine decisions recorded from them (:func:`family_samples`).
It must not train or rank anything: :mod:`dmv_sched.learning.train` and the schedulers do.

Roles (:data:`ROLES`): ``train`` families give the training data; ``val`` families select
the model (architecture, features, hyper-parameters); ``test`` families are touched only by
the final report, never by training or selection. The families of one role differ from
those of the others in what a deployment changes: the time range and the landmark-aided
robots of Dataset 6, the team size, the sensing range and field of view, the speeds, the
noise levels and the measurement rate.

A family instance is drawn from ``np.random.default_rng([family index, seed])``: the same
(family, seed) gives the same dataset and settings.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from dmv_sched.core.measurement import MeasurementNoise
from dmv_sched.core.motion import MotionNoise
from dmv_sched.learning.errors import LearningError

ROLES = ('train', 'val', 'test')
#: the odometry noise the filter and the world share by default (the seed paper's figures)
BASE_MOTION = MotionNoise()
BASE_MEAS = MeasurementNoise()
UTIAS_FOV_RAD = 1.2  # Dataset 6: |bearing| <= 0.59 rad in all 19,371 sightings
#: the part of Dataset 6 [s after its first record] training families draw windows from; the
#: rest (630-900 s) is held out (``dmv-sched evaluate``'s default window starts after it)
DS6_TRAIN_SPAN_S = (0.0, 630.0)
DS6_HELD_OUT_SPAN_S = (630.0, 900.0)


@dataclass(frozen=True)
class Instance:
    """One team run of a family: the data and the filter's settings.

    Attributes:
        family: the family's name.
        seed: the instance seed.
        dataset: a :class:`~dmv_sched.io.utias.Dataset` (measurements included).
        landmarks_for: robots that fuse landmark sightings.
        motion_noise, meas_noise: the filter's models (those the data was made with).
        describe: the drawn parameters, for reports.
    """

    family: str
    seed: int
    dataset: object
    landmarks_for: tuple[int, ...]
    motion_noise: MotionNoise
    meas_noise: MeasurementNoise
    describe: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Family:
    """A named distribution of team runs.

    Attributes:
        name: key in :data:`FAMILIES`.
        role: 'train', 'val' or 'test'.
        summary: one line for reports.
        draw: (rng, seed) -> Instance.
    """

    name: str
    role: str
    summary: str
    draw: Callable[[np.random.Generator, int], Instance]

    def instance(self, seed: int) -> Instance:
        """The instance of ``seed`` (deterministic)."""
        index = list(FAMILIES).index(self.name)
        return self.draw(np.random.default_rng([index, int(seed)]), int(seed))


# -- Dataset 6 windows ---------------------------------------------------------------------
_DS6_CACHE: dict = {}


def _ds6():
    if 'ds' not in _DS6_CACHE:
        from dmv_sched.io.utias import load_default_dataset

        _DS6_CACHE['ds'] = load_default_dataset()
    return _DS6_CACHE['ds']


def _ds6_family(name, span_s, landmark_sets, rate_hz=(1.0, 1.0), ranges=(None,), length_s=240):
    def draw(rng: np.random.Generator, seed: int) -> Instance:
        from dmv_sched.io.synthetic import synthesize_measurements

        lo, hi = span_s
        start = float(rng.uniform(lo, hi - length_s))
        lms = landmark_sets[int(rng.integers(len(landmark_sets)))]
        rate = float(np.exp(rng.uniform(math.log(rate_hz[0]), math.log(rate_hz[1]))))
        rng_m = ranges[int(rng.integers(len(ranges)))]
        window = _ds6().slice(start, length_s)
        data = synthesize_measurements(window, rate, rng_m, seed=seed)
        desc = {
            'window_s': [round(start, 1), round(start + length_s, 1)],
            'landmarks_for': list(lms),
            'rate_hz': round(rate, 3),
            'sensing_range_m': rng_m,
        }
        return Instance(name, seed, data, tuple(lms), BASE_MOTION, BASE_MEAS, desc)

    return draw


# -- synthetic worlds ----------------------------------------------------------------------
def _world_family(
    name,
    *,
    robots,
    speed,
    noise_scale=(1.0, 1.0),
    meas_scale=(1.0, 1.0),
    ranges=(math.inf,),
    fovs=(2 * math.pi,),
    rate_hz=(1.0, 1.0),
    aided=(1, 2),
    landmarks=(6, 15),
    density=(0.6, 1.2),
    duration_s=200.0,
):
    """A family of worlds; tuples are ranges (low, high) or choice lists as documented."""

    def draw(rng: np.random.Generator, seed: int) -> Instance:
        from dmv_sched.sim.world import WorldConfig, generate_world

        n = int(rng.choice(robots))
        # arena: about ``density`` robots per 10 m^2, aspect 1..1.6
        area = n * 10.0 / float(rng.uniform(*density))
        aspect = float(rng.uniform(1.0, 1.6))
        w = math.sqrt(area / aspect)
        v_hi = float(rng.uniform(*speed))
        ns = float(np.exp(rng.uniform(math.log(noise_scale[0]), math.log(noise_scale[1]))))
        ms = float(np.exp(rng.uniform(math.log(meas_scale[0]), math.log(meas_scale[1]))))
        motion = MotionNoise(alpha_v=BASE_MOTION.alpha_v * ns, sigma_w=BASE_MOTION.sigma_w * ns)
        meas = MeasurementNoise(BASE_MEAS.sigma_range * ms, BASE_MEAS.sigma_bearing * ms)
        k_aided = int(rng.integers(aided[0], min(aided[1], n - 1) + 1))
        lms = tuple(sorted(int(v) for v in rng.choice(np.arange(1, n + 1), k_aided, replace=False)))
        cfg = WorldConfig(
            robots=n,
            duration_s=duration_s,
            arena_m=(round(w * aspect, 2), round(w, 2)),
            speed_mps=(0.3 * v_hi, v_hi),
            max_turn_rate=float(np.clip(6.0 * v_hi, 0.4, 1.0)),
            motion_noise=motion,
            meas_noise=meas,
            meas_rate_hz=float(np.exp(rng.uniform(math.log(rate_hz[0]), math.log(rate_hz[1])))),
            sensing_range_m=float(rng.choice(ranges)),
            fov_rad=float(rng.choice(fovs)),
            landmarks=int(rng.integers(landmarks[0], landmarks[1] + 1)),
            landmark_robots=lms,
            seed=int(rng.integers(2**31)),
        )
        data = generate_world(cfg)
        desc = {
            'robots': n,
            'arena_m': list(cfg.arena_m),
            'speed_mps': [round(v, 3) for v in cfg.speed_mps],
            'odometry_noise_scale': round(ns, 3),
            'meas_noise_scale': round(ms, 3),
            'sensing_range_m': None if math.isinf(cfg.sensing_range_m) else cfg.sensing_range_m,
            'fov_rad': round(cfg.fov_rad, 3),
            'rate_hz': round(cfg.meas_rate_hz, 3),
            'landmarks': cfg.landmarks,
            'landmarks_for': list(lms),
        }
        return Instance(name, seed, data, lms, motion, meas, desc)

    return draw


_FULL = 2 * math.pi
FAMILIES: dict[str, Family] = {}


def _add(name: str, role: str, summary: str, draw) -> None:
    FAMILIES[name] = Family(name, role, summary, draw)


# training: Dataset 6's first half, small and mid teams at Dataset 6's speeds and a bit faster
_add(
    'ds6-early',
    'train',
    'Dataset 6, 240 s windows in 0-630 s, synthetic 0.5-2 Hz, landmarks for 1-2 robots',
    _ds6_family(
        'ds6-early', DS6_TRAIN_SPAN_S, [(1, 2), (1,), (2,), (2, 5), (1, 5), (5,)], (0.5, 2.0)
    ),
)
_add(
    'world-small',
    'train',
    'worlds of 3-6 robots, Dataset 6 speeds, all-round view, 1-2 aided robots',
    _world_family('world-small', robots=(3, 4, 5, 6), speed=(0.06, 0.12), rate_hz=(0.5, 2.0)),
)
_add(
    'world-camera',
    'train',
    'worlds of 4-8 robots, camera view 1.2 rad, sensing 5-8 m, noise x0.5-2',
    _world_family(
        'world-camera',
        robots=(4, 5, 6, 8),
        speed=(0.06, 0.2),
        noise_scale=(0.5, 2.0),
        meas_scale=(0.7, 1.5),
        ranges=(5.0, 8.0),
        fovs=(UTIAS_FOV_RAD,),
        rate_hz=(1.0, 3.0),
        aided=(1, 3),
    ),
)
_add(
    'world-mixed',
    'train',
    'worlds of 3-8 robots, any view, sensing 4 m-unlimited, speeds to 0.2 m/s',
    _world_family(
        'world-mixed',
        robots=(3, 5, 6, 8),
        speed=(0.06, 0.2),
        noise_scale=(0.5, 2.0),
        meas_scale=(0.5, 2.0),
        ranges=(4.0, 6.0, math.inf),
        fovs=(UTIAS_FOV_RAD, math.pi, _FULL),
        rate_hz=(0.5, 2.0),
        aided=(1, 3),
    ),
)
# validation: selection only
_add(
    'val-ds6-lm45',
    'val',
    'Dataset 6, 240 s windows in 0-630 s, 1 Hz, landmarks for robots 3 and 4, or 4',
    _ds6_family('val-ds6-lm45', DS6_TRAIN_SPAN_S, [(3, 4), (4,)]),
)
_add(
    'val-world7',
    'val',
    'worlds of 7 robots, view pi or all-round, sensing 5 m or unlimited',
    _world_family(
        'val-world7',
        robots=(7,),
        speed=(0.08, 0.16),
        ranges=(5.0, math.inf),
        fovs=(math.pi, _FULL),
        aided=(2, 2),
    ),
)
# test: never used for training or selection
_add(
    'test-ds6-late',
    'test',
    'Dataset 6, 240 s windows in 630-900 s, 1 Hz, landmarks for robots 3 and 4',
    _ds6_family('test-ds6-late', DS6_HELD_OUT_SPAN_S, [(3, 4)]),
)
_add(
    'test-world10-fast',
    'test',
    'worlds of 10 robots at 0.25-0.35 m/s, all-round view, 2 aided robots',
    _world_family(
        'test-world10-fast', robots=(10,), speed=(0.25, 0.35), aided=(2, 2), duration_s=150.0
    ),
)
_add(
    'test-world-short-range',
    'test',
    'worlds of 5-6 robots, sensing 3 m, camera view 1.2 rad, 2 Hz',
    _world_family(
        'test-world-short-range',
        robots=(5, 6),
        speed=(0.06, 0.12),
        ranges=(3.0,),
        fovs=(UTIAS_FOV_RAD,),
        rate_hz=(2.0, 2.0),
        aided=(1, 2),
        density=(1.2, 1.8),
    ),
)
_add(
    'test-world-noisy',
    'test',
    'worlds of 4-5 robots, odometry noise x3, measurement noise x2, 0.5 Hz',
    _world_family(
        'test-world-noisy',
        robots=(4, 5),
        speed=(0.06, 0.12),
        noise_scale=(3.0, 3.0),
        meas_scale=(2.0, 2.0),
        rate_hz=(0.5, 0.5),
        aided=(1, 1),
    ),
)

# the envelope: every setting a deployment changes, drawn over the range any other family
# spans (team sizes 3-10, speeds to 0.4 m/s, odometry noise x0.5-4, measurement noise
# x0.5-3, sensing 2.5 m-unlimited, any view, 0.3-3 Hz), so that a plausible robot of a held-out
# family is inside the training ranges one setting at a time (their combinations stay new).
# Trained on when named (protocol.DEFAULT_TRAIN_FAMILIES are the shipped models').
# Registered last: an instance's seed stream is keyed by the registry index, so the earlier
# families keep their instances
_add(
    'world-wide',
    'train',
    'worlds of 3-10 robots, speeds to 0.4 m/s, odometry noise x0.5-4, measurement x0.5-3, '
    'sensing 2.5 m-unlimited, any view, 0.3-3 Hz',
    _world_family(
        'world-wide',
        robots=(3, 4, 5, 6, 7, 8, 9, 10),
        speed=(0.05, 0.4),
        noise_scale=(0.5, 4.0),
        meas_scale=(0.5, 3.0),
        ranges=(2.5, 3.0, 4.0, 6.0, 8.0, math.inf),
        fovs=(UTIAS_FOV_RAD, math.pi, _FULL),
        rate_hz=(0.3, 3.0),
        aided=(1, 3),
        density=(0.6, 1.8),
        duration_s=150.0,
    ),
)


def families(role: str | None = None) -> list[Family]:
    """The families of ``role`` (all when None), in registry order."""
    if role is not None and role not in ROLES:
        raise LearningError(f'role {role!r} is not one of {ROLES}')
    return [f for f in FAMILIES.values() if role is None or f.role == role]


def get_family(name: str) -> Family:
    """The family called ``name`` (LearningError listing the known ones)."""
    if name not in FAMILIES:
        raise LearningError(f'unknown scenario family {name!r}; known: {", ".join(FAMILIES)}')
    return FAMILIES[name]


def engine_config(instance: Instance, **kwargs):
    """The :class:`~dmv_sched.sim.engine.EngineConfig` of ``instance`` plus ``kwargs``."""
    from dmv_sched.sim.engine import EngineConfig

    return EngineConfig(
        landmarks_for=instance.landmarks_for,
        motion_noise=instance.motion_noise,
        meas_noise=instance.meas_noise,
        **kwargs,
    )


def instance_samples(
    instance: Instance,
    *,
    scheduler: str,
    q: int,
    stages: int,
    seed: int,
    duration_s: float | None = None,
):
    """The ranking groups of one team run of ``instance`` (a SampleSet, ungrouped ids from 0).

    ``duration_s``: run only the instance's first ``duration_s`` seconds (None: all of it).
    """
    from dmv_sched.learning.training.datagen import _engine_part
    from dmv_sched.sim import engine as eng

    rows: list[tuple] = []

    def capture(rid, report, belief_at):
        cands = report.candidate_objs
        bel = [belief_at(c.target_id, report.stamp_ns) for c in cands]
        if all(b is not None for b in bel):
            rows.append((rid, report.stamp_ns, report.pre_update, cands, bel))

    cfg = engine_config(instance, scheduler=scheduler, q=q, seed=seed, oracle=False)
    data = instance.dataset if duration_s is None else instance.dataset.slice(0.0, duration_s)
    eng.run_team(data, cfg, on_decision=capture)
    if not rows:
        return None
    return _engine_part(rows, 0, stages)


def _job(args):
    name, seed, scheduler, q, stages, duration_s = args
    inst = get_family(name).instance(seed)
    part = instance_samples(
        inst, scheduler=scheduler, q=q, stages=stages, seed=seed, duration_s=duration_s
    )
    return name, seed, part


def family_samples(
    names: list[str],
    seeds: range | list[int],
    *,
    schedulers: tuple[str, ...] = ('random', 'metadata'),
    q: int = 2,
    stages: int = 2,
    jobs: int = 1,
    progress: Callable[[int, int], None] | None = None,
    duration_s: float | None = None,
):
    """Engine decisions of every (family, seed), concatenated into one SampleSet.

    ``duration_s``: each run covers only its instance's first ``duration_s`` seconds.

    Run k of (family, seed) uses ``schedulers[seed % len(schedulers)]`` (the states of a
    random policy and of a metadata-driven one), budget ``q`` and ``stages`` rankings of the
    greedy loop per decision (:func:`dmv_sched.learning.training.datagen.engine_samples`). Group ids
    are unique over the result; ``meta['family']`` (n,) names each row's family index into
    ``meta['families']``.
    """
    from dmv_sched.learning.training.datagen import SampleSet

    jobs_list = [
        (n, int(s), schedulers[int(s) % len(schedulers)], q, stages, duration_s)
        for n in names
        for s in seeds
    ]
    for n in names:
        get_family(n)
    parts, fam = [], []
    next_group = 0
    done = 0
    if jobs > 1:
        import multiprocessing as mp

        ctx = mp.get_context('fork')
        with ctx.Pool(jobs) as pool:
            results = []
            for res in pool.imap(_job, jobs_list):
                results.append(res)
                done += 1
                if progress is not None:
                    progress(done, len(jobs_list))
    else:
        results = []
        for job in jobs_list:
            results.append(_job(job))
            done += 1
            if progress is not None:
                progress(done, len(jobs_list))
    for name, _seed, part in results:
        if part is None:
            continue
        part = dataclasses.replace(part, group=part.group + next_group)
        next_group = int(part.group.max()) + 1
        parts.append(part)
        fam.append(np.full(len(part), names.index(name), dtype=np.int64))
    if not parts:
        raise LearningError(f'families {names} with seeds {list(seeds)} made no decision')
    out = SampleSet.concatenate(parts, {})
    out.meta = {
        'families': list(names),
        'family': np.concatenate(fam),
        'seeds': [int(s) for s in seeds],
        'schedulers': list(schedulers),
        'q': q,
        'stages': stages,
        'duration_s': duration_s,
        'source': 'engine',
        'label': 'trace(P_i+) of dmv_sched.core.dmv.dmv_merit_batch at engine decisions',
    }
    return out
