"""Bad input: missing files, bad lines, inconsistent datasets, bad bags, CLI exit codes."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from dmv_sched.cli import main
from dmv_sched.errors import DmvSchedError
from dmv_sched.io.bag import bag_info, iter_raw, read_bag, write_bag
from dmv_sched.io.errors import BagError, DatasetError
from dmv_sched.io.utias import Reason, load_dataset


def _insert(path: Path, after: int, text: str) -> int:
    """Insert ``text`` as a line after line ``after``; returns its 1-based line number."""
    lines = path.read_text().split('\n')
    lines.insert(after, text)
    path.write_text('\n'.join(lines))
    return after + 1


def test_error_classes():
    assert issubclass(DatasetError, DmvSchedError) and issubclass(BagError, DmvSchedError)


def test_small_copy_loads_cleanly(small_dir):
    dataset = load_dataset(small_dir)
    assert dataset.robot_ids == (1, 2, 3, 4, 5)
    assert dataset.report.count(Reason.MALFORMED_LINE) == 0
    assert dataset.robots[3].odom_t_ns.size == 196


def test_not_a_directory(tmp_path):
    with pytest.raises(DatasetError, match='does not exist or is not a directory'):
        load_dataset(tmp_path / 'nope')


@pytest.mark.parametrize('name', ['Barcodes.dat', 'Landmark_Groundtruth.dat'])
def test_missing_common_file(small_dir, name):
    (small_dir / name).unlink()
    with pytest.raises(DatasetError, match=f'missing file .*{name}.*restore it'):
        load_dataset(small_dir)


@pytest.mark.parametrize('kind', ['Odometry', 'Measurement', 'Groundtruth'])
def test_robot_file_absent(small_dir, kind):
    (small_dir / f'Robot3_{kind}.dat').unlink()
    with pytest.raises(DatasetError, match=f'lacks Robot3_{kind}.dat: robot 3 has other'):
        load_dataset(small_dir)


def test_robot_listed_in_barcodes_without_files(small_dir):
    for kind in ('Odometry', 'Measurement', 'Groundtruth'):
        (small_dir / f'Robot5_{kind}.dat').unlink()
    with pytest.raises(DatasetError, match='lacks Robot5_Odometry.dat, .*lists subject 5'):
        load_dataset(small_dir)


def test_fewer_robots_are_fine_when_consistent(small_dir):
    for kind in ('Odometry', 'Measurement', 'Groundtruth'):
        (small_dir / f'Robot5_{kind}.dat').unlink()
    lines = (small_dir / 'Barcodes.dat').read_text().split('\n')
    (small_dir / 'Barcodes.dat').write_text('\n'.join(x for x in lines if x.split()[:1] != ['5']))
    dataset = load_dataset(small_dir)
    assert dataset.robot_ids == (1, 2, 3, 4)
    # Robot 5's barcode (23) is unknown now: sightings of it are counted, not kept.
    sightings = sum(
        line.split()[1:2] in (['23'], ['43'], ['34'], ['50'])
        for rid in range(1, 5)
        for line in (small_dir / f'Robot{rid}_Measurement.dat').read_text().split('\n')
        if not line.startswith('#')
    )
    assert sightings > 0
    assert dataset.report.count(Reason.UNKNOWN_BARCODE) == sightings
    assert 5 not in np.concatenate([r.meas_subject for r in dataset.robots.values()])


def test_truncated_and_garbage_lines_are_counted(small_dir):
    odom = small_dir / 'Robot2_Odometry.dat'
    truncated = _insert(odom, 50, '1248444190.1')
    garbage = _insert(odom, 120, '\x00\x17 garbage \xff')
    odom.write_bytes(odom.read_bytes().replace(b'\xc3\xbf', b'\xff'))  # a raw non-UTF-8 byte
    dataset = load_dataset(small_dir)
    assert dataset.report.count(Reason.MALFORMED_LINE) == 2
    where = [x.location for x in dataset.report.examples if x.reason == 'malformed_line']
    assert where == [f'Robot2_Odometry.dat:{truncated}', f'Robot2_Odometry.dat:{garbage}']
    assert dataset.robots[2].odom_t_ns.size == 196  # 200 lines - 4 header lines
    with pytest.raises(DatasetError, match=rf'Robot2_Odometry.dat:{truncated}: malformed_line'):
        load_dataset(small_dir, strict=True)


def test_truncated_file_end(small_dir):
    gt = small_dir / 'Robot1_Groundtruth.dat'
    gt.write_bytes(gt.read_bytes().rstrip(b'\n')[:-12])  # last line cut mid-number
    dataset = load_dataset(small_dir)
    assert dataset.report.count(Reason.MALFORMED_LINE) == 1
    assert dataset.report.examples[0].location == 'Robot1_Groundtruth.dat:200'


def test_self_unknown_and_bad_range_measurements(small_dir):
    meas = small_dir / 'Robot1_Measurement.dat'
    self_line = _insert(meas, 10, '1248444190.000 \t 5 \t 2.0 \t 0.1')  # barcode 5 is robot 1
    unknown_line = _insert(meas, 11, '1248444190.000 \t 99 \t 2.0 \t 0.1')
    bad_range = _insert(meas, 12, '1248444190.000 \t 14 \t 0.0 \t 0.1')
    dataset = load_dataset(small_dir)
    report = dataset.report
    assert report.count(Reason.SELF_MEASUREMENT) == 1
    assert report.count(Reason.INVALID_RANGE) == 1
    at = {x.reason: x.location for x in report.examples}
    assert at['self_measurement'] == f'Robot1_Measurement.dat:{self_line}'
    assert at['invalid_range'] == f'Robot1_Measurement.dat:{bad_range}'
    assert f'Robot1_Measurement.dat:{unknown_line}' in [
        x.location for x in report.examples if x.reason == 'unknown_barcode'
    ]
    assert 1 not in dataset.robots[1].meas_subject


def test_non_monotonic_stamps_are_counted_and_sorted(small_dir):
    odom = small_dir / 'Robot4_Odometry.dat'
    late = _insert(odom, 30, '1248444000.000 \t 0.5 \t 0.25')
    dataset = load_dataset(small_dir)
    assert dataset.report.count(Reason.NON_MONOTONIC_STAMP) == 1
    assert dataset.report.examples[0].location == f'Robot4_Odometry.dat:{late}'
    robot = dataset.robots[4]
    assert (np.diff(robot.odom_t_ns) >= 0).all()
    assert robot.odom_t_ns[0] == 1_248_444_000_000_000_000 and robot.odom_v[0] == 0.5


def test_ambiguous_barcodes(small_dir):
    _insert(small_dir / 'Barcodes.dat', 6, ' 21 \t 5')
    with pytest.raises(DatasetError, match='barcode 5 is given to subjects 1 and 21'):
        load_dataset(small_dir)


def test_no_robot_files(tmp_path, small_dir):
    bare = tmp_path / 'bare'
    bare.mkdir()
    lines = (small_dir / 'Barcodes.dat').read_text().split('\n')
    (bare / 'Barcodes.dat').write_text(
        '\n'.join(x for x in lines if not x.strip()[:1].isdigit() or int(x.split()[0]) > 5)
    )
    shutil.copy(small_dir / 'Landmark_Groundtruth.dat', bare)
    with pytest.raises(DatasetError, match='is it an MRCLAM dataset directory'):
        load_dataset(bare)


def _foreign_bag(path: Path) -> None:
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg('float64 value\n', 'foo_msgs/msg/Bar'))
    msg = store.types['foo_msgs/msg/Bar'](value=1.5)
    with Writer(path, version=8) as writer:
        conn = writer.add_connection('/robot1/odom_input', 'foo_msgs/msg/Bar', typestore=store)
        writer.write(conn, 10**18, store.serialize_cdr(msg, 'foo_msgs/msg/Bar'))


def test_bag_with_unknown_type(tmp_path):
    bag = tmp_path / 'foreign'
    _foreign_bag(bag)
    pattern = r"topic '/robot1/odom_input' has message type 'foo_msgs/msg/Bar'.*does not know"
    with pytest.raises(BagError, match=pattern):
        read_bag(bag)
    with pytest.raises(BagError, match=pattern):
        iter_raw(bag)  # checked at the call, before anything is played
    with pytest.raises(BagError, match="has no topic '/nope'"):
        iter_raw(bag, topics=['/nope'])
    assert len(list(iter_raw(bag, check_types=False))) == 1
    assert bag_info(bag).topics['/robot1/odom_input'].msgtype == 'foo_msgs/msg/Bar'


def test_bag_with_wrong_type_on_a_layout_topic(tmp_path):
    store = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / 'wrong', version=8) as writer:
        conn = writer.add_connection(
            '/robot1/ground_truth', 'std_msgs/msg/Float64', typestore=store
        )
        writer.write(
            conn,
            1,
            store.serialize_cdr(
                store.types['std_msgs/msg/Float64'](data=1.0), 'std_msgs/msg/Float64'
            ),
        )
    with pytest.raises(BagError, match="has type 'std_msgs/msg/Float64', expected .*PoseStamped"):
        read_bag(tmp_path / 'wrong')


def test_missing_or_broken_bag(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        read_bag(tmp_path / 'none')
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: {version: 8}\n')
    with pytest.raises(BagError, match='cannot open bag'):
        list(iter_raw(broken))


def test_write_refusals(tmp_path, small_dir):
    dataset = load_dataset(small_dir)
    with pytest.raises(BagError, match="storage 'rosbag1' is not supported"):
        write_bag(dataset, tmp_path / 'a', storage='rosbag1')
    with pytest.raises(BagError, match='range_sigma -1.0 is invalid'):
        write_bag(dataset, tmp_path / 'a', range_sigma=-1.0)
    keep = tmp_path / 'precious'
    keep.mkdir()
    (keep / 'notes.txt').write_text('mine')
    with pytest.raises(BagError, match='exists; choose another path'):
        write_bag(dataset, keep)
    with pytest.raises(BagError, match='not a rosbag2 directory .* refusing to delete'):
        write_bag(dataset, keep, overwrite=True)
    assert (keep / 'notes.txt').read_text() == 'mine'


def test_cli_exit_codes(tmp_path, small_dir, capsys):
    out = tmp_path / 'out'
    assert main(['utias2bag', str(tmp_path / 'missing'), str(out)]) == 1
    assert 'ERROR: dataset directory' in capsys.readouterr().err
    (small_dir / 'Robot2_Groundtruth.dat').unlink()
    assert main(['utias2bag', str(small_dir), str(out)]) == 1
    assert 'lacks Robot2_Groundtruth.dat' in capsys.readouterr().err
    assert not out.exists()


def test_cli_bad_lines_warn_or_stop(tmp_path, small_dir, capsys):
    line = _insert(small_dir / 'Robot5_Measurement.dat', 40, '1248444190.000 \t 14 \t oops')
    out = tmp_path / 'out'
    assert main(['utias2bag', str(small_dir), str(out), '--no-progress']) == 0
    captured = capsys.readouterr()
    assert f'Robot5_Measurement.dat:{line}' in captured.out
    assert 'WARNING: 1 malformed line(s)' in captured.err
    assert main(['utias2bag', str(small_dir), str(out), '--strict', '--force']) == 1
    assert f'Robot5_Measurement.dat:{line}: malformed_line' in capsys.readouterr().err
    assert out.exists()  # the earlier bag is untouched by the failed run
    assert main(['utias2bag', str(small_dir), str(out), '--sensing-range', '3']) == 1
    assert '--sensing-range only applies' in capsys.readouterr().err
    assert main(['utias2bag', str(small_dir), str(out), '--force', '--start', '9999']) == 1
    assert 'past the end' in capsys.readouterr().err
