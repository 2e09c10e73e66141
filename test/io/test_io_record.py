"""The MCAP recorder: CDR bytes in, a rosbag2 MCAP bag out that rosbags (and render) read."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from dmv_sched.evaluation.render import read_replay
from dmv_sched.io.bag import _landmark_cloud
from dmv_sched.io.errors import BagError
from dmv_sched.io.msgtypes import typestore
from dmv_sched.io.record import BagRecorder, cdr_sequence_length, cdr_stamp_ns
from dmv_sched.io.utias import Landmark

T0 = 1_248_444_175_000_000_000
POSE = 'geometry_msgs/msg/PoseWithCovarianceStamped'
DECISION = 'dmv_sched_interfaces/msg/ScheduleDecision'


def _header(store, t: int):
    T = store.types
    stamp = T['builtin_interfaces/msg/Time'](sec=t // 10**9, nanosec=t % 10**9)
    return T['std_msgs/msg/Header'](stamp=stamp, frame_id='map')


def _pose(store, t: int, x: float, y: float) -> bytes:
    T = store.types
    cov = np.zeros(36)
    cov[0] = cov[7] = 0.04
    cov[1] = cov[6] = 0.01
    pose = T['geometry_msgs/msg/Pose'](
        position=T['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
        orientation=T['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    msg = T[POSE](
        header=_header(store, t),
        pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
    )
    return store.serialize_cdr(msg, POSE)


def _decision(store, t: int, robot: int, chosen: list[int]) -> bytes:
    u16 = np.array(chosen, dtype=np.uint16)
    none16, none64 = np.zeros(0, np.uint16), np.zeros(0)
    msg = store.types[DECISION](
        header=_header(store, t),
        agent_id=robot,
        scheduler='sg',
        candidates=u16,
        candidate_trace=none64,
        merit=none64,
        requested=u16,
        chosen=u16,
        achieved_trace=none64,
        prior_trace=0.1,
        failed=none16,
        failed_reasons=[],
        gated=none16,
        payload_floats=0,
        payload_bytes=0,
        overhead_bytes=0,
        sched_cpu_us=0.0,
        step_wall_ms=0.0,
    )
    return store.serialize_cdr(msg, DECISION)


def test_recorder_writes_an_mcap_that_read_replay_reads(tmp_path):
    store = typestore()
    bag = tmp_path / 'run.mcap'
    rec = BagRecorder(bag)
    for k in range(5):
        t = T0 + k * 100_000_000
        rec.write('/robot1/pose', POSE, t, _pose(store, t, 0.1 * k, 0.0))
        rec.write('/robot2/pose', POSE, t, _pose(store, t, 2.0, 0.1 * k))
    t = T0 + 200_000_000
    rec.write('/robot1/schedule', DECISION, t, _decision(store, t, 1, [2]))
    cloud = _landmark_cloud(store, {6: Landmark(1.5, -0.5, 0.01, 0.01)}, T0)
    rec.write(
        '/landmarks',
        'sensor_msgs/msg/PointCloud2',
        T0,
        store.serialize_cdr(cloud, 'sensor_msgs/msg/PointCloud2'),
    )
    assert rec.close() == {
        '/robot1/pose': 5,
        '/robot2/pose': 5,
        '/robot1/schedule': 1,
        '/landmarks': 1,
    }
    assert rec.close() == rec.counts  # idempotent
    assert 'storage_identifier: mcap' in (bag / 'metadata.yaml').read_text()
    assert sorted(f.suffix for f in bag.iterdir()) == ['.mcap', '.yaml']
    with Reader(bag) as reader:
        assert reader.message_count == 12
    replay = read_replay(bag)
    assert sorted(replay.poses) == [1, 2] and replay.poses[1].shape == (5, 6)
    assert replay.poses[1][:, 3:].tolist() == [[0.04, 0.01, 0.04]] * 5
    assert replay.decisions == [(T0 + 200_000_000, 1, [2])]
    assert replay.position_at(2, T0 + 250_000_000).tolist() == pytest.approx([2.0, 0.2])
    assert replay.landmarks == {6: pytest.approx((1.5, -0.5))}


def test_recorder_refuses_an_existing_path(tmp_path):
    (tmp_path / 'x').mkdir()
    with pytest.raises(BagError, match=r"bag output '.*x' exists; remove it or choose another"):
        BagRecorder(tmp_path / 'x')


def test_the_stamp_of_recorded_bytes_is_read_without_deserializing():
    store = typestore()
    t = T0 + 123_456_789
    raw = bytes(_pose(store, t, 1.0, 2.0))
    assert cdr_stamp_ns(raw) == t
    # big-endian encapsulation (kind 0): the same stamp
    be = b'\x00\x00\x00\x00' + (t // 10**9).to_bytes(4, 'big') + (t % 10**9).to_bytes(4, 'big')
    assert cdr_stamp_ns(be) == t
    # a sequence of stamped messages: its length, then the first element's stamp at 4
    seq = raw[:4] + (2).to_bytes(4, 'little') + raw[4:]
    assert (cdr_sequence_length(seq), cdr_stamp_ns(seq, 4)) == (2, t)
    with pytest.raises(BagError, match='CDR message of 8 bytes has no stamp at offset 0'):
        cdr_stamp_ns(raw[:8])
