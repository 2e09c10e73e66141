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


def team(procs, tmp_path, *args: str) -> dict:
    """Run ``dmv-sched team --netns --scheduler sg --duration 30 ARGS``; its JSON report."""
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
            *args,
            '--json',
            str(out),
            '--log-dir',
            str(tmp_path / 'logs'),
        ]
    )
    stdout, stderr = p.communicate(timeout=400)
    assert p.returncode == 0, stdout + stderr  # the run completes
    return json.loads(out.read_text())


@pytest.mark.flaky(reruns=1)
def test_team_across_network_namespaces_matches_offline(procs, tmp_path):
    before = leftovers()
    rep = team(procs, tmp_path, '--rate', '5', '--compare')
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


@pytest.mark.skipif(shutil.which('nft') is None, reason='lossy links need nftables (nft)')
@pytest.mark.parametrize('loss', [10, 30])
def test_team_over_lossy_links_completes_and_reports(procs, tmp_path, loss):
    rep = team(procs, tmp_path, '--loss', str(loss), '--rate', '2')
    assert rep['loss_percent'] == loss
    dropped = sum(rep['dropped_packets'].values())
    received = sum(t['tx_packets'] for t in rep['netns_traffic'].values())  # bridge -> host
    # the links really lost about that share of the packets
    assert dropped / received == pytest.approx(loss / 100, abs=0.05)
    ros = rep['ros']
    # it kept localizing and deciding, with the failures reported by reason
    assert ros['rmse_position_m'] is not None and ros['rmse_position_m'] < 1.0
    assert ros['decisions'] > 0
    assert 'failed_requests' in ros
    assert leftovers() == []
