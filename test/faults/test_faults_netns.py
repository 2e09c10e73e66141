"""Separate hosts: every process in its own network namespace, DDS through real interfaces."""

import json
import os
import shutil
import subprocess
import sys

import pytest
from team_reference import pooled_rmse, references

from dmv_sched.ros.testbed.netns import NetnsHosts
from dmv_sched.ros.testbed.probe import RECEIVER, SENDER

pytestmark = [
    pytest.mark.ros,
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


@pytest.mark.skipif(shutil.which('nft') is None, reason='lossy links need nftables (nft)')
# 30% only: the 10% case (README: 0.08% from the clean figure) asserted the same with a
# milder loss and cost the suite a whole 15 s replay plus start-up
@pytest.mark.parametrize('loss', [30])
def test_team_over_lossy_links_completes_and_reports(procs, tmp_path, loss):
    rep = team(procs, tmp_path, '--loss', str(loss), '--rate', '2')
    assert rep['loss_percent'] == loss
    dropped = sum(rep['dropped_packets'].values())
    received = sum(t['tx_packets'] for t in rep['netns_traffic'].values())  # bridge -> host
    # the links really lost about that share of the packets
    assert dropped / received == pytest.approx(loss / 100, abs=0.05)
    ros = rep['ros']
    # it kept localizing and deciding, with the failures reported by reason; its RMSE
    # against the same window without loss (clean) and without cooperation (none):
    # clean 0.106 m, none 0.122 m on this 30 s window (README: 10% 0.08%, 30% 2.8% from
    # the clean figure), so at least half of the cooperation's gain is kept
    robots = tuple(str(r) for r in range(1, 6))
    fault = pooled_rmse(ros, robots)
    clean, none = references(rep, robots)
    assert none - fault >= 0.5 * (none - clean), (fault, clean, none)
    assert fault <= 1.25 * clean, (fault, clean, none)
    assert ros['decisions'] > 0
    assert 'failed_requests' in ros
    assert leftovers() == []


def test_link_emulator_delays_datagrams_between_namespaces(procs):
    """The hub alone, no ROS: UDP from one namespace to the other, every datagram through it.

    The latency it adds is a wall-clock figure: bench/linkemu_latency.py measures it (median
    and standard deviation of the one-way latency); this test checks counts only.
    """
    n = 300
    before = leftovers()
    hosts = NetnsHosts(['a', 'b'], delay_ms=50.0, jitter_ms=10.0, seed=7)
    try:
        hosts.up()
        assert hosts.hub is not None and hosts.hub.poll() is None
        rx = procs.start([*hosts.prefix('b'), sys.executable, '-c', RECEIVER, str(n)])
        assert rx.stdout.readline().strip() == 'READY'
        tx = procs.start([*hosts.prefix('a'), sys.executable, '-c', SENDER, str(n)])
        assert tx.wait(timeout=30) == 0, tx.stderr.read()
        out, err = rx.communicate(timeout=30)
        assert rx.returncode == 0, err
        traffic = hosts.traffic()
    finally:
        hosts.down()
    lat = json.loads(out.strip().splitlines()[-1])
    assert sorted(int(k) for k in lat) == list(range(n))  # no loss asked, none happened
    # the hub saw every datagram and reported its counters at exit
    summary = hosts.hub_summary
    assert summary is not None and summary['queue_dropped'] == 0
    assert summary['ports'][hosts.taps['a']]['rx_frames'] >= n
    assert summary['ports'][hosts.taps['b']]['tx_frames'] >= n
    assert traffic['a']['rx_packets'] >= n and traffic['b']['tx_packets'] >= n
    assert hosts.hub is None
    assert leftovers() == before


# One rerun, the cause measured but not removed: at load ~12 on 2 cores (2026-12-19) the
# evaluator's host received 6,212 of the 10,293 ground-truth samples (every agent all of
# its odometry), so the 5% RMSE match judged a part of the window and failed without a
# rerun (test_ros_team.py says more). A wrong result fails both runs.
@pytest.mark.flaky(reruns=1)
def test_team_across_network_namespaces_with_delayed_links_matches_offline(procs, tmp_path):
    """Separate hosts and 50 ms +- 10 ms links in one run (they were two runs, the first
    without delay: a link that delays nothing is the same path with 0 ms)."""
    before = leftovers()
    rep = team(procs, tmp_path, '--delay', '50', '--jitter', '10', '--rate', '2', '--compare')
    assert rep['delay_ms'] == 50 and rep['jitter_ms'] == 10
    # every host's traffic went through its own veth and crossed the hub, both ways
    traffic = rep['netns_traffic']
    assert set(traffic) == {'evaluator', 'bag_player', *(f'agent{r}' for r in range(1, 6))}
    for host, t in traffic.items():
        assert t['rx_bytes'] > 50_000 and t['tx_bytes'] > 50_000, (host, t)
    hub = rep['link_emulator']
    assert hub is not None and hub['delay_ms'] == 50 and hub['queue_dropped'] == 0
    ros = rep['ros']
    # the estimate is the offline engine's (measured 2026-12-17 with the delay: 150
    # decisions, 100% identical, 0.00%), every request answered, every agent deciding
    assert rep['rmse_relative_difference'] < 0.05, (ros['rmse_position_m'], rep['offline'])
    assert rep['decision_agreement'] >= 0.9, rep['decision_agreement']
    assert ros['failed_requests'] == 0
    assert {d[1] for d in ros['decisions_detail']} == set(range(1, 6))
    assert set(rep['agents']) == {f'agent{r}' for r in range(1, 6)}
    for name, counters in rep['agents'].items():
        assert counters.get('measurement_steps', 0) > 0, (name, counters)
    # nothing left behind: namespaces, veths, bridge, hub
    assert leftovers() == before
