"""A reader with STREAM_QOS keeps what its depth promises, also when far behind.

Fast DDS caps a reader's history at its resource limits (default 5000 samples) whatever
depth the ROS QoS asks for; the package's profile (config/fastdds.xml) lifts the cap to
STREAM_QOS's depth. The reader here reads nothing until the writer has gone, so it counts
exactly what its history kept (with the cap: 5000 of 7000).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dmv_sched.ros.qos import STREAM_QOS
from dmv_sched.ros.team.install import fastdds_profile

pytestmark = pytest.mark.ros

REPRO = Path(__file__).resolve().parents[2] / 'bench' / 'repro_stream_loss.py'


def test_reader_far_behind_keeps_every_sample_up_to_depth():
    count = 7000  # above Fast DDS's default cap (5000), below STREAM_QOS's depth
    assert count < STREAM_QOS.depth
    env = dict(os.environ, FASTRTPS_DEFAULT_PROFILES_FILE=str(fastdds_profile()))
    args = ['--count', str(count), '--rate', '20000', '--delay-ms', '0', '--linger', '1']
    out = subprocess.run(
        [sys.executable, str(REPRO), *args, '--hold'],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result == {'sent': count, 'received': count}
