"""dataset -> bag -> dataset roundtrips (MCAP and sqlite3), layout, metadata, raw iteration."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from dmv_sched.cli import main
from dmv_sched.core.angles import wrap_angle
from dmv_sched.io.bag import (
    LANDMARKS_TOPIC,
    LATCHED_QOS,
    STREAM_QOS,
    bag_info,
    decode_landmarks,
    ground_truth_topic,
    iter_raw,
    measurements_topic,
    odom_topic,
    read_bag,
    stored_landmarks,
    write_bag,
)
from dmv_sched.io.errors import BagError
from dmv_sched.io.msgtypes import typestore
from dmv_sched.io.synthetic import synthesize_measurements
from dmv_sched.io.utias import Dataset


@pytest.fixture(scope='module')
def minute(ds6: Dataset) -> Dataset:
    """One minute of Dataset 6 with the robots moving and seeing each other."""
    return ds6.slice(200.0, 60.0)


def _expected_counts(dataset: Dataset) -> dict[str, int]:
    counts = {LANDMARKS_TOPIC: 1}
    for rid, robot in dataset.robots.items():
        counts[odom_topic(rid)] = robot.odom_t_ns.size
        counts[measurements_topic(rid)] = np.unique(robot.meas_t_ns).size
        counts[ground_truth_topic(rid)] = robot.gt_t_ns.size
    return counts


def _decode_with_rosbags(path) -> dict[str, list]:
    """Read a bag with rosbags alone (independent of read_bag), as plain tuples per topic."""
    store = typestore()
    out: dict[str, list] = {}
    with Reader(path) as reader:
        for conn, t_ns, raw in reader.messages():
            msg = store.deserialize_cdr(raw, conn.msgtype)
            stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            assert stamp == t_ns  # recorded at the header stamp
            rows = out.setdefault(conn.topic, [])
            if conn.topic.endswith('odom_input'):
                assert msg.header.frame_id == conn.topic.split('/')[1] + '/base_link'
                rows.append((stamp, msg.twist.linear.x, msg.twist.angular.z))
            elif conn.topic.endswith('ground_truth'):
                q = msg.pose.orientation
                assert msg.header.frame_id == 'map' and q.x == q.y == 0.0
                rows.append(
                    (stamp, msg.pose.position.x, msg.pose.position.y, 2.0 * np.arctan2(q.z, q.w))
                )
            elif conn.topic.endswith('measurements'):
                observer = int(conn.topic.split('/')[1][5:])
                assert msg.observer_id == observer and msg.measurements
                for m in msg.measurements:
                    assert m.observer_id == observer
                    rows.append((stamp, m.target_id, m.range, m.bearing, tuple(m.covariance)))
            else:
                rows.append(decode_landmarks(msg))
    return out


def _assert_same_records(dataset: Dataset, decoded: dict[str, list], sigmas=(0.147, 0.1)):
    cov = (sigmas[0] ** 2, 0.0, 0.0, sigmas[1] ** 2)
    assert decoded[LANDMARKS_TOPIC] == [stored_landmarks(dataset.landmarks)]
    for rid, robot in dataset.robots.items():
        odom = decoded.get(odom_topic(rid), [])
        assert [r[0] for r in odom] == robot.odom_t_ns.tolist()
        assert np.array_equal([r[1] for r in odom], robot.odom_v)
        assert np.array_equal([r[2] for r in odom], robot.odom_w)
        rows = decoded.get(ground_truth_topic(rid), [])
        assert [r[0] for r in rows] == robot.gt_t_ns.tolist()
        gt = np.array([r[1:] for r in rows]).reshape(-1, 3)
        assert np.array_equal(gt[:, 0], robot.gt_x) and np.array_equal(gt[:, 1], robot.gt_y)
        assert np.allclose(wrap_angle(gt[:, 2] - robot.gt_yaw), 0.0, atol=1e-12)
        meas = decoded.get(measurements_topic(rid), [])
        assert [r[0] for r in meas] == robot.meas_t_ns.tolist()
        assert [r[1] for r in meas] == robot.meas_subject.tolist()
        assert np.array_equal([r[2] for r in meas], robot.meas_range)
        assert np.array_equal([r[3] for r in meas], robot.meas_bearing)
        assert all(np.allclose(r[4], cov) for r in meas)


def _assert_same_dataset(a: Dataset, b: Dataset):
    assert a.name == b.name and a.robot_ids == b.robot_ids
    assert stored_landmarks(a.landmarks) == b.landmarks and a.barcodes == b.barcodes
    for rid in a.robot_ids:
        ra, rb = a.robots[rid], b.robots[rid]
        for name in (
            'odom_t_ns',
            'odom_v',
            'odom_w',
            'meas_t_ns',
            'meas_subject',
            'meas_range',
            'meas_bearing',
            'gt_t_ns',
        ):
            assert np.array_equal(getattr(ra, name), getattr(rb, name)), (rid, name)
        assert np.allclose(ra.gt_x, rb.gt_x, rtol=0, atol=1e-12)
        assert np.allclose(ra.gt_y, rb.gt_y, rtol=0, atol=1e-12)
        assert np.allclose(wrap_angle(ra.gt_yaw - rb.gt_yaw), 0.0, atol=1e-12)
    assert a.report.counts == b.report.counts


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_roundtrip_slice(minute: Dataset, tmp_path, storage):
    bag = tmp_path / f'minute_{storage}'
    counts = write_bag(minute, bag, storage=storage)
    assert counts == _expected_counts(minute)
    info = bag_info(bag)
    assert info.storage == storage
    assert {t: s.count for t, s in info.topics.items()} == counts
    assert info.message_count == sum(counts.values())
    assert info.start_ns == minute.time_range()[0] and info.end_ns == minute.time_range()[1]
    _assert_same_records(minute, _decode_with_rosbags(bag))
    back = read_bag(bag)
    _assert_same_dataset(minute, back)
    assert back.meta['slice_start_s'] == '200.0' and back.meta['bag'] == str(bag)


def test_roundtrip_full_dataset_mcap(ds6: Dataset, tmp_path):
    # conversion time is measured in bench/bench_convert.py, not asserted here
    counts = write_bag(ds6, tmp_path / 'full')
    back = read_bag(tmp_path / 'full')
    assert sum(counts.values()) == 597116
    assert counts == _expected_counts(ds6)
    _assert_same_dataset(ds6, back)


def test_layout_qos_and_metadata(minute: Dataset, tmp_path):
    bag = tmp_path / 'meta'
    write_bag(
        minute,
        bag,
        range_sigma=0.2,
        bearing_sigma=0.05,
        custom_data={'options': json.dumps({'x': 1})},
    )
    info = bag_info(bag)
    assert info.topics[LANDMARKS_TOPIC].msgtype == 'sensor_msgs/msg/PointCloud2'
    assert info.topics[LANDMARKS_TOPIC].qos == (LATCHED_QOS,)
    assert LATCHED_QOS.durability == 'transient_local' and LATCHED_QOS.depth == 1
    assert info.topics['/robot3/odom_input'].msgtype == 'geometry_msgs/msg/TwistStamped'
    assert info.topics['/robot3/odom_input'].qos == (STREAM_QOS,)
    assert info.topics['/robot3/measurements'].msgtype == (
        'dmv_sched_interfaces/msg/RelativeMeasurementArray'
    )
    assert info.topics['/robot3/ground_truth'].msgtype == 'geometry_msgs/msg/PoseStamped'
    custom = info.custom_data
    assert custom['dmv_sched.dataset'] == 'MRCLAM_Dataset6'
    assert custom['dmv_sched.layout'] == '1'
    assert json.loads(custom['dmv_sched.options']) == {'x': 1}
    assert json.loads(custom['dmv_sched.noise']) == {
        'range_sigma_m': 0.2,
        'bearing_sigma_rad': 0.05,
    }
    assert json.loads(custom['dmv_sched.load_report'])['counts']['unknown_barcode'] == 6
    _assert_same_records(minute, _decode_with_rosbags(bag), sigmas=(0.2, 0.05))
    # rosbag2 metadata version 8 is the one ROS 2 Jazzy reads.
    assert 'version: 8' in (bag / 'metadata.yaml').read_text()


def _cloud_fields(bag) -> tuple[object, list[tuple[str, int, int]]]:
    store = typestore()
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == LANDMARKS_TOPIC]
        (_, _, raw), *_ = reader.messages(conns)
        cloud = store.deserialize_cdr(raw, conns[0].msgtype)
    return cloud, [(f.name, int(f.offset), int(f.datatype)) for f in cloud.fields]


def test_landmark_cloud_has_float32_xyz_for_rviz(minute: Dataset, tmp_path):
    # rviz2's PointCloud2 display accepts x, y, z only as FLOAT32 (PointField 7)
    bag = tmp_path / 'lm'
    write_bag(minute, bag)
    cloud, fields = _cloud_fields(bag)
    assert fields == [
        ('x', 0, 7),
        ('y', 4, 7),
        ('z', 8, 7),
        ('id', 12, 6),
        ('sigma_x', 16, 8),
        ('sigma_y', 24, 8),
    ]
    assert cloud.point_step == 32 and cloud.row_step == 32 * cloud.width
    assert cloud.width == len(minute.landmarks) == 15 and cloud.header.frame_id == 'map'
    xyz = np.frombuffer(bytes(cloud.data), dtype='<f4').reshape(-1, 8)[:, :3]
    want = [(lm.x, lm.y, 0.0) for _, lm in sorted(minute.landmarks.items())]
    np.testing.assert_allclose(xyz, want, rtol=0, atol=1e-6)  # float32 rounding only
    # the roundtrip keeps the sigmas exactly and the positions to float32
    back = read_bag(bag).landmarks
    assert back == stored_landmarks(minute.landmarks)
    for lid, lm in minute.landmarks.items():
        assert abs(back[lid].x - lm.x) < 1e-6 and back[lid].sigma_x == lm.sigma_x


def test_landmark_clouds_of_the_former_float64_layout_are_still_read(minute: Dataset):
    # before x, y, z became FLOAT32: six FLOAT64/UINT32 fields at 8-byte offsets, 48 bytes
    store = typestore()
    T = store.types
    ids = sorted(minute.landmarks)
    dt = np.dtype({'names': ['x', 'y', 'z', 's', 't', 'id'],
                   'formats': ['<f8'] * 5 + ['<u4'],
                   'offsets': [0, 8, 16, 24, 32, 40], 'itemsize': 48})  # fmt: skip
    pts = np.zeros(len(ids), dtype=dt)
    for k, lid in enumerate(ids):
        lm = minute.landmarks[lid]
        pts[k] = (lm.x, lm.y, 0.0, lm.sigma_x, lm.sigma_y, lid)
    fields = [
        T['sensor_msgs/msg/PointField'](name=n, offset=8 * k, datatype=8 if k < 5 else 6, count=1)
        for k, n in enumerate(('x', 'y', 'z', 'sigma_x', 'sigma_y', 'id'))
    ]
    cloud = T['sensor_msgs/msg/PointCloud2'](
        header=T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=0, nanosec=0), frame_id='map'
        ),
        height=1,
        width=len(ids),
        fields=fields,
        is_bigendian=False,
        point_step=48,
        row_step=48 * len(ids),
        data=np.frombuffer(pts.tobytes(), dtype=np.uint8),
        is_dense=True,
    )
    assert decode_landmarks(cloud) == minute.landmarks  # exact: the old layout is float64
    cloud.fields[0].datatype = 2  # UINT8 x: refused, naming the field and what it takes
    with pytest.raises(BagError, match=r"field 'x' must have PointField datatype 7 or 8, got 2"):
        decode_landmarks(cloud)


def test_iter_raw_is_time_ordered(minute: Dataset, tmp_path):
    bag = tmp_path / 'raw'
    counts = write_bag(minute, bag, storage='sqlite3')
    raws = list(iter_raw(bag))
    assert len(raws) == sum(counts.values())
    assert raws[0].topic == LANDMARKS_TOPIC
    stamps = [r.t_ns for r in raws]
    assert stamps == sorted(stamps)
    assert Counter(r.topic for r in raws) == counts
    assert all(isinstance(r.rawdata, bytes) for r in raws[:10])
    only = list(iter_raw(bag, topics=['/robot2/measurements'], start_ns=stamps[len(stamps) // 2]))
    assert only and {r.topic for r in only} == {'/robot2/measurements'}
    assert min(r.t_ns for r in only) >= stamps[len(stamps) // 2]


def test_synthetic_roundtrip_and_empty_streams(ds6: Dataset, tmp_path):
    synth = synthesize_measurements(ds6.slice(300.0, 20.0), 5.0, seed=7, noise=(0.0, 0.0))
    write_bag(synth, tmp_path / 'synth')
    _assert_same_dataset(synth, read_bag(tmp_path / 'synth'))
    # A window where a robot has no measurement still keeps the robot and its topics.
    quiet = ds6.slice(0.0, 5.0)
    assert quiet.robots[1].meas_t_ns.size == 0
    counts = write_bag(quiet, tmp_path / 'quiet')
    assert counts['/robot1/measurements'] == 0
    back = read_bag(tmp_path / 'quiet')
    assert back.robot_ids == quiet.robot_ids and back.robots[1].meas_t_ns.size == 0


def test_cli_converts_and_records_options(tmp_path, capsys):
    out = tmp_path / 'cli_bag'
    argv = [
        'utias2bag',
        'embedded',
        str(out),
        '--start',
        '100',
        '--duration',
        '30',
        '--synthetic-rate',
        '2',
        '--sensing-range',
        '4',
        '--seed',
        '11',
        '--storage',
        'sqlite3',
        '--no-progress',
    ]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert '/robot1/measurements' in text and 'unknown_barcode: 6' in text
    info = bag_info(out)
    assert info.storage == 'sqlite3'
    options = json.loads(info.custom_data['dmv_sched.options'])
    assert options['synthetic_rate_hz'] == 2.0 and options['seed'] == 11
    assert options['sensing_range_m'] == 4.0 and options['synthetic_mode'] == 'replace'
    assert info.custom_data['dmv_sched.seed'] == '11'
    meta = json.loads(info.custom_data['dmv_sched.meta'])
    assert meta['synthetic_seed'] == '11' and meta['slice_start_s'] == '100.0'
    assert main(argv) == 1  # exists
    assert 'exists' in capsys.readouterr().err
    assert main([*argv, '--force']) == 0
