"""The whole team over DDS on the embedded default, against the offline engine.

Player, 5 agent processes and the evaluator, started by ``dmv-sched team`` from the
install layout ``ros2 run`` uses, at 5x real time on a 60 s window of Dataset 6
(the paper's scenario: synthetic 1 Hz inter-robot measurements, landmarks for
robots 1 and 2).
"""

import itertools
import json
import shutil
import sys

import pytest
from rosbags.rosbag2 import Reader
from team_reference import pooled_rmse, references

# One rerun per test, the cause measured but not removed. The agents make the offline
# engine's choices (their waits in a replay are 3.0 / 2.0 / 4.0 s wall, the streams keep
# 20000 samples); what a loaded machine still breaks is the evaluator's view: at load
# ~12 on 2 cores (2026-12-19) the evaluator received 6,353 of the 20,149 ground-truth
# samples the player sent (about 1,250 per robot), while every agent received all of its
# odometry, so the RMSE was judged on a third of the grid times and came out 23% off the
# offline engine's (three match tests and the time-jump test failed without a rerun; the
# evaluator waiting for its ground-truth input did not change the count). A wrong
# estimate fails both runs; the summary prints the number of reruns ('dmv_sched: N
# reruns') and the agreement assertion the wait counters.
pytestmark = [pytest.mark.ros, pytest.mark.slow, pytest.mark.flaky(reruns=1)]

DMV = [sys.executable, '-m', 'dmv_sched.cli']


def team(procs, tmp_path, *extra, timeout=400):
    out = tmp_path / 'team.json'
    p = procs.start(
        [
            *DMV,
            'team',
            '--duration',
            '60',
            '--rate',
            '5',
            '--json',
            str(out),
            '--log-dir',
            str(tmp_path / 'logs'),
            *extra,
        ]
    )
    stdout, stderr = p.communicate(timeout=timeout)
    assert p.returncode == 0, stdout + stderr
    return json.loads(out.read_text())


def waits(rep: dict) -> dict:
    """Per agent: the wall-clock waits that ran out (the cause of a decision mismatch)."""
    keys = ('metadata_wait_timeouts', 'belief_timeouts')
    return {name: {k: c.get(k, 0) for k in keys} for name, c in rep['agents'].items()}


#: the dnn run replays Dataset 6 from its first second (issue 15, item 7): the robots' data
#: start up to 15 s apart and the engine starts all at its start time; each agent holds its
#: inputs until its initializing ground truth, and a step waits up to startup_wait for a
#: running teammate never heard from (its first metadata is stamped at its initialization),
#: so the agents see the engine's candidates from the first step on. Measured: 89-95.5%
#: identical decisions and 2-19% RMSE difference before the start-up rule (2026-12-19),
#: 91.4-92.7% with that wait bounded by metadata_wait (3 s: robot 5 initialized 5.5 s of
#: wall time after the first steps began waiting), 220 of 220 and 0.00% with startup_wait
#: (2026-12-20). The other two play the README's window (630 s on).
FIRST_SECOND = ('--start', '0')


@pytest.mark.parametrize(
    ('scheduler', 'variant'),
    [
        ('dnn', FIRST_SECOND),
        ('sg', ()),
        # issue 7: exact merit from position_cov metadata, compact (5-number) beliefs
        ('local_exact', ('--metadata-variant', 'position_cov', '--belief-form', 'compact')),
    ],
)
def test_team_matches_offline_engine(procs, tmp_path, scheduler, variant):
    # the dnn run also writes what evo reads and the MCAP of its outputs (issue 14)
    outputs = ('--tum-dir', str(tmp_path / 'tum'), '--bag-output', str(tmp_path / 'out.mcap'))
    extra = outputs if scheduler == 'dnn' else ()
    rep = team(procs, tmp_path, '--scheduler', scheduler, *variant, '--compare', *extra)
    ros, off = rep['ros'], rep['offline']
    first_second = variant == FIRST_SECOND
    # accuracy: team position RMSE within 5% (1% from the first second) of the offline
    # engine on the same bag
    assert rep['rmse_relative_difference'] < (0.01 if first_second else 0.05), (
        ros['rmse_position_m'],
        off['rmse_position_m'],
    )
    # the agents saw what the offline robots saw: the same teammates chosen at (nearly)
    # every step (metadata before the stamp, beliefs bel^-(t): independent of DDS timing)
    agreement = 0.99 if first_second else 0.9
    assert rep['decision_agreement'] >= agreement, (rep['decision_agreement'], waits(rep))
    # nominal run: every belief request answered
    assert ros['failed_requests'] == 0
    assert ros['counters'].get('failed_timeout', 0) == 0
    # the same decisions and the same communication accounting (to 5%: a teammate whose
    # metadata arrives late is not a candidate for that one step)
    assert off['decisions'] > 200  # 60 s: every robot's first steps and the end of the bag
    assert ros['decisions'] == pytest.approx(off['decisions'], rel=0.05)
    assert ros['payload_floats_per_step'] == pytest.approx(off['payload_floats_per_step'], rel=0.05)
    assert ros['bytes_per_step'] == pytest.approx(off['bytes_per_step'], rel=0.05)
    with Reader(rep['bag']) as bag:  # the player sent every record of the bag
        assert rep['player']['messages'] == bag.message_count > 30000
    if first_second:
        for name, c in rep['agents'].items():
            # nothing after the initializing ground truth went by unused (at most the
            # odometry between the start and its first ground truth, which the engine skips)
            assert c.get('skipped_before_ground_truth', 0) <= 1, (name, c)
    shutil.rmtree(tmp_path / 'logs', ignore_errors=True)
    if extra:
        evo_agrees_and_the_bag_holds_the_run(tmp_path, ros)


def evo_agrees_and_the_bag_holds_the_run(tmp_path, ros: dict) -> None:
    """evo_ape on the evaluator's TUM files = its rmse_position_m; the MCAP has the run."""
    from collections import Counter

    from evo_check import evo_ape_rmse

    tum = tmp_path / 'tum'
    for rid, figures in sorted(ros['per_robot'].items()):
        theirs = evo_ape_rmse(
            tum / f'robot{rid}_ground_truth.tum',
            tum / f'robot{rid}_estimate.tum',
            tmp_path / f'ape{rid}.zip',
        )
        assert theirs == pytest.approx(figures['rmse_position_m'], rel=0.01), (rid, theirs)
    assert 'storage_identifier: mcap' in (tmp_path / 'out.mcap' / 'metadata.yaml').read_text()
    with Reader(tmp_path / 'out.mcap') as reader:
        counts = Counter(c.topic for c, _, _ in reader.messages())
        types = {c.topic: c.msgtype for c in reader.connections}
    assert counts['/landmarks'] == 1 and types['/landmarks'] == 'sensor_msgs/msg/PointCloud2'
    poses = sum(counts[f'/robot{r}/pose'] for r in range(1, 6))
    assert poses == ros['counters']['poses'] > 2000  # 5 robots, 60 s at 10 Hz: 3000 sent
    decisions = sum(counts[f'/robot{r}/schedule'] for r in range(1, 6))
    assert decisions == ros['decisions'] and types['/robot1/schedule'] == (
        'dmv_sched_interfaces/msg/ScheduleDecision'
    )
    assert (
        sum(counts[f'/robot{r}/ground_truth'] for r in range(1, 6))
        == ros['counters']['ground_truth']
    )
    the_bag_holds_what_a_viewer_saw(tmp_path / 'out.mcap', landmarks_for=(1, 2))


def the_bag_holds_what_a_viewer_saw(bag, landmarks_for) -> None:
    """Each robot's path and markers and its ground_truth_path, as received over DDS.

    The evaluator's ``ground_truth_path`` (issue 14): in ``map``, poses at least 0.1 s
    apart, each one of the ground-truth samples it received (exactly), from the first
    one on and covering the received span; the agent's ``path``: its published poses.
    """
    from collections import defaultdict

    from dmv_sched.io.msgtypes import typestore

    store = typestore()
    last, samples = {}, defaultdict(dict)
    with Reader(bag) as reader:
        for c, t, raw in reader.messages():
            kind = c.topic.rsplit('/', 1)[-1]
            if kind in ('path', 'ground_truth_path', 'markers'):
                if t >= last.get(c.topic, (-1,))[0]:
                    last[c.topic] = (t, c.msgtype, bytes(raw))
            elif kind in ('ground_truth', 'pose'):
                m = store.deserialize_cdr(raw, c.msgtype)
                p = m.pose.position if kind == 'ground_truth' else m.pose.pose.position
                samples[c.topic][m.header.stamp.sec * 10**9 + m.header.stamp.nanosec] = (p.x, p.y)

    def newest(topic):
        t, msgtype, raw = last[topic]
        return store.deserialize_cdr(raw, msgtype)

    def poses(path):
        return [
            (
                p.header.stamp.sec * 10**9 + p.header.stamp.nanosec,
                p.pose.position.x,
                p.pose.position.y,
            )
            for p in path.poses
        ]

    for r in range(1, 6):
        gt = samples[f'/robot{r}/ground_truth']
        path = newest(f'/robot{r}/ground_truth_path')
        got = poses(path)
        assert path.header.frame_id == 'map' and len(got) > 100, (r, len(got))
        assert all(gt[t] == (x, y) for t, x, y in got), r
        stamps = [t for t, _, _ in got]
        assert min(b - a for a, b in itertools.pairwise(stamps)) >= 100_000_000
        assert stamps[0] == min(gt) and stamps[-1] - stamps[0] >= 0.9 * (max(gt) - min(gt))
        # the agent's estimate path: the poses it published (those the evaluator received)
        est = samples[f'/robot{r}/pose']
        got = poses(newest(f'/robot{r}/path'))
        seen = [(t, x, y) for t, x, y in got if t in est]
        assert len(seen) >= 0.8 * len(got) > 100 and all(est[t] == (x, y) for t, x, y in seen)
        drawn = {m.ns for m in newest(f'/robot{r}/markers').markers}
        assert {'ellipse', 'chosen'} <= drawn and ('landmarks' in drawn) == (r in landmarks_for)


def test_killed_agent_is_skipped_then_used_again_once_restarted(procs, tmp_path):
    # One run for both faults (a kill, then the restart 2.5 s later): at 3x the 60 s
    # window plays for 20 s of wall time, so the restarted agent (its Python start-up
    # takes seconds on a loaded machine) is back with most of the replay still to come;
    # at 5x a slow start-up left it a second or less and it saw no ground truth to
    # initialize from before the end (KeyError 'initializations' in CI, 2026-12-19).
    rep = team(
        procs, tmp_path, '--scheduler', 'sg', '--rate', '3', '--kill', '3@4', '--restart', '2.5'
    )
    ros = rep['ros']
    assert rep['faults']['killed_robot'] == 3
    assert rep['faults']['restarted_at_wall_s'] is not None
    # while it was gone the others stopped counting robot 3 as a candidate once its
    # metadata went stale (or timed out on it in between), and kept localizing
    for name in ('agent1', 'agent2', 'agent4', 'agent5'):
        c = rep['agents'][name]
        skipped = c.get('core_rejected_stale_metadata', 0) + c.get('belief_timeouts', 0)
        assert skipped > 0, (name, c)
    # the restarted agent re-initialized from its documented prior (ground truth here)
    assert rep['agents']['agent3_restarted'].get('initializations') == 1, rep['agents']
    detail = ros['decisions_detail']  # [stamp s, robot, candidates, chosen]
    t3 = sorted(d[0] for d in detail if d[1] != 3 and 3 in d[3])
    assert t3, 'robot 3 was never chosen'
    gap, at = max((b - a, a) for a, b in zip(t3, t3[1:], strict=False))
    # while it was gone the others did not choose it (a gap of several seconds of data
    # time while decisions went on) ...
    assert gap >= 5.0, (gap, at)
    others = [d for d in detail if at < d[0] < at + gap and d[1] != 3]
    assert len(others) >= 10
    # ... and once its metadata was fresh again they chose it again, repeatedly
    assert sum(t >= at + gap for t in t3) >= 5, (gap, at, t3[-10:])
    assert ros['decisions'] > 150
    # the survivors' accuracy against the same window without the fault (clean) and
    # without cooperation (none), pooled over robots 1, 2, 4, 5; measured 2026-12-17 for
    # the kill alone: fault 0.123 m, clean 0.111 m, none 0.293 m (0.93 of the gain kept)
    robots = ('1', '2', '4', '5')
    fault = pooled_rmse(ros, robots)
    clean, none = references(rep, robots)
    assert clean < none
    assert none - fault >= 0.5 * (none - clean), (fault, clean, none)  # most of the gain kept
    assert fault <= 1.5 * clean, (fault, clean, none)


def test_time_jump_back_resets_cleanly(procs, tmp_path):
    rep = team(procs, tmp_path, '--scheduler', 'sg', '--loops', '2', timeout=600)
    for name in ('agent1', 'agent2', 'agent3', 'agent4', 'agent5'):
        c = rep['agents'][name]
        assert c.get('time_jump_resets', 0) >= 1, (name, c)
        assert c.get('initializations', 0) == 2, (name, c)
    # the estimate did not diverge: against the same window without the jump (clean) and
    # without cooperation (none), all five robots. The evaluator scores the first loop
    # (the second one's stamps go back), so this asks that the agents process the first
    # loop to its end before they reset, though on a loaded machine the first measurement
    # of the second loop arrives while odometry still delivers seconds of the first.
    # Before the fix (2026-12-20, clean clone): 0.273 m against clean 0.108 m and none
    # 0.271 m, every agent reset twice (the odometry backlog of loop 1, dropped at first,
    # leaked into loop 2 once loop 2 had caught up with its stamps). After (2026-12-20,
    # load ~6 on 2 cores, one reset and two initializations per agent in every run): on
    # the events executor 0.107 m in two runs against clean 0.107 m and none 0.271 m (3 of
    # 5 agents saw the jump on measurements first in one of them); on single_threaded,
    # where odometry lagged 20+ s of data behind at the loop, 0.128 and 0.171 m. That
    # spread is the end of loop 1: an agent that finishes it early finds the metadata of
    # teammates still behind it stale and goes on alone
    robots = ('1', '2', '3', '4', '5')
    fault = pooled_rmse(rep['ros'], robots)
    clean, none = references(rep, robots)
    assert none - fault >= 0.5 * (none - clean), (fault, clean, none)
    assert rep['player']['messages'] > 80000
