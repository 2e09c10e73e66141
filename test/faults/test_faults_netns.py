"""Separate hosts: every process in its own network namespace, DDS through real interfaces."""

import json
import os
import shutil
import subprocess
import sys

import pytest

pytestmark = [
    pytest.mark.netns,
    pytest.mark.slow,
    pytest.mark.skipif(
        os.geteuid() != 0 or shutil.which('ip') is None,
        reason='network namespaces need root and iproute2',
    ),
]


def leftovers() -> list[str]:
    ns = subprocess.run(['ip', 'netns', 'list'], capture_output=True, text=True).stdout
    links = subprocess.run(['ip', '-o', 'link', 'show'], capture_output=True, text=True).stdout
    return [ln for ln in (ns + links).splitlines() if 'dmv' in ln]


@pytest.mark.flaky(reruns=1)
def test_team_across_network_namespaces_matches_offline(procs, tmp_path):
    before = leftovers()
    out = tmp_path / 'team.json'
    p = procs.start(
        [
            sys.executable,
            '-m',
            'dmv_sched.cli',
            'team',
            '--netns',
            '--scheduler',
            'sg',
            '--duration',
            '30',
            '--rate',
            '5',
            '--compare',
            '--json',
            str(out),
            '--log-dir',
            str(tmp_path / 'logs'),
        ]
    )
    stdout, stderr = p.communicate(timeout=400)
    assert p.returncode == 0, stdout + stderr
    rep = json.loads(out.read_text())
    # every host's traffic went through its own veth, both ways
    traffic = rep['netns_traffic']
    assert set(traffic) == {'evaluator', 'bag_player', *(f'agent{r}' for r in range(1, 6))}
    for host, t in traffic.items():
        assert t['rx_bytes'] > 50_000 and t['tx_bytes'] > 50_000, (host, t)
    # the estimate is the offline engine's, the requests all answered
    assert rep['rmse_relative_difference'] < 0.05
    assert rep['ros']['failed_requests'] == 0
    # nothing left behind: namespaces, veths, bridge
    assert leftovers() == before
