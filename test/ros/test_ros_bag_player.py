"""bag_player replays a short bag into a subscriber process: counts, order, /clock."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from ament_index_python.packages import get_package_prefix
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

HERE = Path(__file__).resolve().parent
PLAYER = Path(get_package_prefix('dmv_sched')) / 'lib' / 'dmv_sched' / 'bag_player'

pytestmark = pytest.mark.ros

T0 = 1_248_444_175_000_000_000
HZ = 50
SECONDS = 2.0


def write_bag(path: Path, storage: StoragePlugin) -> int:
    """Two TwistStamped topics at HZ for SECONDS; linear.x carries the record index."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    Twist = ts.types['geometry_msgs/msg/TwistStamped']
    Header = ts.types['std_msgs/msg/Header']
    Time = ts.types['builtin_interfaces/msg/Time']
    V3 = ts.types['geometry_msgs/msg/Vector3']
    T = ts.types['geometry_msgs/msg/Twist']
    n = 0
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = [
            writer.add_connection(f'/robot{k}/odom_input', Twist.__msgtype__, typestore=ts)
            for k in (1, 2)
        ]
        for i in range(int(HZ * SECONDS)):
            for k, conn in enumerate(conns):
                t = T0 + i * (1_000_000_000 // HZ) + k * 1_000_000
                sec, nsec = divmod(t, 1_000_000_000)
                msg = Twist(
                    Header(Time(sec, nsec), f'robot{k + 1}/base_link'),
                    T(V3(float(n), 0.0, 0.0), V3(0.0, 0.0, 0.0)),
                )
                writer.write(conn, t, ts.serialize_cdr(msg, Twist.__msgtype__))
                n += 1
    return n


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_player_counts_order_and_clock(procs, tmp_path, storage):
    bag = tmp_path / 'bag'
    total = write_bag(bag, storage)
    topics = ['/robot1/odom_input', '/robot2/odom_input']
    rec = procs.start([sys.executable, str(HERE / 'peer_recorder.py'), str(total), *topics])
    assert rec.stdout.readline().strip() == 'READY'
    rate = 2.0
    player = procs.start(
        [
            str(PLAYER),
            '--ros-args',
            '-p',
            f'bag:={bag}',
            '-p',
            f'rate:={rate}',
            '-p',
            'wait_subscribers:=1',
            '-p',
            'wait_ready:=false',
            '-p',
            'wait_end_subscribers:=0',
            '-p',
            'drain_time:=0.5',
        ]
    )
    out, err = rec.communicate(timeout=60)
    pout, perr = player.communicate(timeout=60)
    assert player.returncode == 0, perr
    summary = json.loads(pout.strip().splitlines()[-1])['bag_player']
    assert summary['messages'] == total
    data = json.loads(out.strip().splitlines()[-1])
    records = data['records']
    assert len(records) == total
    # every record once, per topic in bag order
    for topic in topics:
        idx = [r[2] for r in records if r[0] == topic]
        assert idx == sorted(idx) and len(idx) == total // 2
    assert sorted(r[2] for r in records) == [float(i) for i in range(total)]
    # the replay speed is a wall-clock figure, measured by bench/bench_player.py (achieved
    # speed, worst lag), not asserted here: on a shared machine it says more about the load
    stamps = np.array([r[1] for r in records], dtype=np.int64)
    # /clock: monotone sim time covering the bag
    clocks = np.array([c[0] for c in data['clocks']], dtype=np.int64)
    assert len(clocks) > 10
    assert np.all(np.diff(clocks) >= 0)
    assert clocks.min() <= stamps.min() + 20_000_000 and clocks.max() >= stamps.max() - 20_000_000


def test_player_rejects_missing_bag(tmp_path, procs):
    player = procs.start([str(PLAYER), '--ros-args', '-p', f'bag:={tmp_path / "nope"}'])
    _, err = player.communicate(timeout=60)
    assert player.returncode == 1
    assert 'is not a rosbag2 bag' in err and 'nope' in err


def test_player_rejects_unknown_message_type(tmp_path, procs):
    bag = tmp_path / 'bag'
    from rosbags.typesys import get_types_from_msg

    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(get_types_from_msg('float64 value', 'unknown_pkg/msg/Mystery'))
    Mystery = ts.types['unknown_pkg/msg/Mystery']
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/mystery', 'unknown_pkg/msg/Mystery', typestore=ts)
        writer.write(conn, T0, ts.serialize_cdr(Mystery(1.0), 'unknown_pkg/msg/Mystery'))
    player = procs.start([str(PLAYER), '--ros-args', '-p', f'bag:={bag}'])
    _, err = player.communicate(timeout=60)
    assert player.returncode == 1
    assert "'/mystery'" in err and 'unknown_pkg/msg/Mystery' in err


def test_player_help_lists_parameters():
    import subprocess

    res = subprocess.run([str(PLAYER), '--help'], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0
    for name in ('bag', 'rate', 'start_offset', 'loops', 'publish_clock'):
        assert f'  {name} (' in res.stdout


def test_start_offset_still_publishes_the_latched_landmark_map(procs, tmp_path, ds6):
    # the map is recorded once, at the bag's first stamp; a window starting 1 s later
    # carried no map before (landmark-aided robots then ran without aiding, silently)
    from dmv_sched.io.bag import stored_landmarks, write_bag

    window = ds6.slice(300.0, 3.0)
    bag = tmp_path / 'bag'
    write_bag(window, bag)
    t_first = window.time_range()[0]
    peer = procs.start([sys.executable, str(HERE / 'peer_landmarks.py'), '/robot1/odom_input'])
    assert peer.stdout.readline().strip() == 'READY'
    player = procs.start(
        [
            str(PLAYER),
            '--ros-args',
            '-p',
            f'bag:={bag}',
            '-p',
            'start_offset:=1.0',
            '-p',
            'rate:=2.0',
            '-p',
            'topics:=["/landmarks","/robot1/odom_input"]',
            '-p',
            'wait_ready:=false',
            '-p',
            'wait_end_subscribers:=0',
            '-p',
            'drain_time:=0.5',
        ]
    )
    out, _ = peer.communicate(timeout=90)
    pout, perr = player.communicate(timeout=60)
    assert player.returncode == 0, perr
    got = json.loads(out.strip().splitlines()[-1])
    # exactly one map, the bag's (and the window's odometry, all of it)
    assert [c['stamp_ns'] for c in got['clouds']] == [t_first]
    assert (
        got['clouds'][0]['ids'] == sorted(stored_landmarks(window.landmarks)) == list(range(6, 21))
    )
    assert got['clouds'][0]['frame_id'] == 'map'
    odom = window.robots[1].odom_t_ns
    start = t_first + 1_000_000_000
    assert got['odom'] == odom[odom >= start].tolist()
    summary = json.loads(pout.strip().splitlines()[-1])['bag_player']
    assert summary['latched_before_start'] == {'/landmarks': t_first}
    assert summary['per_topic'].get('/landmarks', 0) == 0  # not in the window itself
