"""The README's "On a normal ROS 2 Jazzy machine" block, run as written (issue 15).

The commands are read from README.md, so the README stays true: a fresh colcon workspace
under a temporary ``$HOME``, the build, the agents, evaluator and player by ``ros2 run``,
``ros2 topic echo`` of the pose, the stop. Only what names this machine is substituted:

- ``source /opt/ros/jazzy/setup.bash``: a stand-in prefix, the project's venv (the ROS 2
  wheels and, from ``../shared/ros2-tools``, the real ``ros2`` and ``launch``) exported the
  way ``/opt/ros/jazzy/setup.bash`` exports its install (``AMENT_PREFIX_PATH``,
  ``CMAKE_PREFIX_PATH``, ``PATH``, ``PYTHONPATH``, ``LD_LIBRARY_PATH``), with a ``rosdep``
  that only checks its arguments (rosdep's database and apt are not on this machine; what
  it would install is in the prefix already);
- ``/path/to/dmv_sched``: a copy of this checkout's files (tracked and new, no ``.venv``
  or build output) in a folder named ``dmv_sched``, as a clone would be;
- ``/path/to/bag``: a 20 s bag of the embedded Dataset 6.

pip runs with ``PIP_NO_INDEX``: the requirements must be met by the prefix, nothing is
downloaded. The commands run in ``bash -m`` on a terminal (util-linux ``script``): job
control as in a user's shell, so ``kill -INT %N`` reaches a job's whole process group.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from dmv_sched.io.bag import read_bag

from .conftest import assert_no_crash

REPO = Path(__file__).resolve().parents[2]
SHARED_TOOLS = REPO.parent / 'shared' / 'ros2-tools'
SECTION = '### On a normal ROS 2 Jazzy machine'

pytestmark = [
    pytest.mark.ros,
    pytest.mark.slow,
    pytest.mark.skipif(
        shutil.which('script') is None,
        reason="util-linux's script (a terminal for the shell's job control) is not installed",
    ),
    pytest.mark.skipif(
        not SHARED_TOOLS.is_dir(),
        reason=f'{SHARED_TOOLS} is absent: the stand-in for /opt/ros/jazzy needs the real '
        'ros2 tools from ../shared/ros2-tools (a user clone has no ../shared)',
    ),
]


def readme_blocks() -> list[str]:
    """The ```bash blocks of the README's section on a normal Jazzy machine."""
    text = (REPO / 'README.md').read_text()
    start = text.index(SECTION) + len(SECTION)
    end = re.search(r'^#{2,3} ', text[start:], flags=re.M)
    section = text[start : start + end.start()] if end else text[start:]
    return re.findall(r'```bash\n(.*?)```', section, flags=re.S)


def substitute(block: str, old: str, new: str) -> str:
    assert block.count(old) == 1, f'the README block no longer has {old!r} once:\n{block}'
    return block.replace(old, new)


def stand_in_prefix(root: Path) -> Path:
    """``root/setup.bash``: the project's venv exported as /opt/ros/jazzy exports its own."""
    venv = Path(sys.prefix)
    site = sysconfig.get_paths()['purelib']
    libs = [str(venv / 'lib'), *sorted(str(p) for p in Path(site).glob('ros_*.libs'))]
    bin_dir = root / 'bin'
    bin_dir.mkdir(parents=True)
    rosdep = bin_dir / 'rosdep'
    rosdep.write_text(
        '#!/bin/sh\n'
        '# stand-in: no rosdep database or apt here; the prefix holds the dependencies\n'
        'case "$*" in\n'
        '  "install --from-paths src --ignore-src -y --skip-keys "*) '
        'echo "#All required rosdeps installed successfully"; exit 0;;\n'
        '  *) echo "rosdep stand-in: unexpected arguments: $*" >&2; exit 2;;\n'
        'esac\n'
    )
    rosdep.chmod(0o755)
    setup = root / 'setup.bash'
    setup.write_text(
        f'export AMENT_PREFIX_PATH={venv}\n'
        f'export CMAKE_PREFIX_PATH={venv}\n'
        f'export PATH={bin_dir}:{venv / "bin"}:$PATH\n'
        f'export PYTHONPATH={site}\n'
        f'export LD_LIBRARY_PATH={":".join(libs)}\n'
    )
    return setup


def checkout_copy(dest: Path) -> Path:
    """The checkout's files (tracked, and new ones not ignored) in ``dest/dmv_sched``."""
    files = subprocess.run(
        ['git', '-C', str(REPO), 'ls-files', '-z', '--cached', '--others', '--exclude-standard'],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split('\0')
    out = dest / 'dmv_sched'
    for name in filter(None, files):
        src = REPO / name
        if src.is_file():
            (out / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, out / name)
    return out


def clean_env(home: Path) -> dict[str, str]:
    """This process's environment without the project venv (the stand-in sets it again)."""
    venv_bin = str(Path(sys.prefix) / 'bin')
    env = {
        k: v
        for k, v in os.environ.items()
        if k
        not in (
            'AMENT_PREFIX_PATH',
            'CMAKE_PREFIX_PATH',
            'PYTHONPATH',
            'LD_LIBRARY_PATH',
            'VIRTUAL_ENV',
            '_ROS_WHEELS_BOOTSTRAP_COMPLETE',
            'COLCON_PREFIX_PATH',
        )
        and not k.startswith('PYTEST')
    }
    env['PATH'] = os.pathsep.join(p for p in env['PATH'].split(os.pathsep) if p != venv_bin)
    env.update(HOME=str(home), PIP_NO_INDEX='1', PIP_DISABLE_PIP_VERSION_CHECK='1')
    return env


def _stat(pid_dir: Path) -> tuple[int, int] | None:
    """(ppid, session) of a /proc/PID entry, None if it is gone."""
    try:
        fields = (pid_dir / 'stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return int(fields[1]), int(fields[3])  # after the name: state ppid pgrp session


def started_by(root: int) -> list[int]:
    """Processes below ``root`` and the sessions they lead (a job that lost its parent)."""
    stats = {int(d.name): st for d in Path('/proc').glob('[0-9]*') if (st := _stat(d))}
    below = {root}
    grew = True
    while grew:
        new = {pid for pid, (ppid, _) in stats.items() if ppid in below} - below
        below |= new
        grew = bool(new)
    sessions = {stats[pid][1] for pid in below if pid in stats} & below
    return sorted(below | {pid for pid, (_, sid) in stats.items() if sid in sessions} - {root})


def test_readme_jazzy_block_builds_runs_and_echoes_the_pose(tmp_path, short_bag, ros_log_dir):
    blocks = readme_blocks()
    assert len(blocks) >= 2, blocks  # the build, then the team by hand
    setup = stand_in_prefix(tmp_path / 'jazzy')
    source = checkout_copy(tmp_path / 'clone')
    build = substitute(blocks[0], 'source /opt/ros/jazzy/setup.bash', f'source {setup}')
    build = substitute(build, '/path/to/dmv_sched', str(source))
    team = substitute(blocks[1], '/path/to/bag', str(short_bag))
    home = tmp_path / 'home'
    home.mkdir()
    script = tmp_path / 'readme.sh'
    script.write_text(
        'set -e\n'
        + build
        + 'set +e\n'  # a user's shell goes on after a failed line: the assertions judge
        + team
        + '# the test: every job has ended; which dmv_sched ros2 ran\n'
        + 'wait\nros2 pkg prefix dmv_sched > prefix.txt\n'
        # the README's `dmv-sched` (not on PATH: through ros2 run) and the launch's arguments
        + 'ros2 run dmv_sched dmv-sched --help > dmv_sched_help.txt\n'
        + 'ros2 launch dmv_sched team.launch.py --show-args > launch_args.txt\n'
    )
    log = tmp_path / 'readme.log'
    env = clean_env(home)
    with open(log, 'w') as f:
        # a terminal (script's pty), so bash -m has job control as in a user's shell
        proc = subprocess.Popen(
            ['script', '-qefc', f'bash -m {script}', '/dev/null'],
            stdin=subprocess.DEVNULL,
            stdout=f,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
        try:
            rc = proc.wait(timeout=900)  # the build: 2.5-5 min at load 8-15
        except subprocess.TimeoutExpired:
            rc = None
        finally:
            for pid in started_by(proc.pid):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
            subprocess.run(
                ['ros2', 'daemon', 'stop'], env={**env, 'PATH': f'{setup.parent / "bin"}:'
                f'{Path(sys.prefix) / "bin"}:{env["PATH"]}'}, capture_output=True, timeout=60,
            )  # fmt: skip
    text = log.read_text(errors='replace')
    assert rc == 0, text[-6000:]
    ws = home / 'dmv_ws'
    # built in the fresh workspace, and that build is what `ros2 run` ran
    assert (ws / 'prefix.txt').read_text().strip() == str(ws / 'install' / 'dmv_sched')
    assert 'Requirement already satisfied: onnxruntime' in text  # nothing downloaded
    assert 'usage: dmv-sched' in (ws / 'dmv_sched_help.txt').read_text()
    args = (ws / 'launch_args.txt').read_text()
    for name in ('robots', 'params_file', 'use_sim_time', 'landmarks_for', 'scheduler', 'q',
                 'rate', 'output'):  # fmt: skip
        assert f"'{name}':" in args, (name, args)
    # the pose on `ros2 topic echo`
    assert 'frame_id: map' in text and 'covariance:' in text, text[-6000:]
    # the player waited for the team and the evaluator (issue 15, item 6): nothing of the bag
    # went out before them, so every agent initialized at its robot's first ground truth
    assert 'playing without' not in text, text[-6000:]
    data = read_bag(short_bag)
    for r in range(1, 6):
        first_gt = int(data.robots[r].gt_t_ns[0])
        line = f'[robot{r}.agent]: initialized at {first_gt * 1e-9:.3f} s from ground truth'
        assert line in text, (r, [x for x in text.splitlines() if 'initialized at' in x])
    # the evaluator read the whole replay and ended by itself after it, with its report
    assert 'replay over and the agents done: final report' in text, text[-6000:]
    rep = json.loads((ws / 'report.json').read_text())['evaluator']
    assert sorted(rep['per_robot']) == ['1', '2', '3', '4', '5']
    assert rep['decisions'] > 50, rep['decisions']
    assert rep['message_time_s'] > 19.0, rep['message_time_s']  # of the bag's 20 s
    # on Ctrl-C: every agent's final report line
    assert text.count('{"agent": ') == 5, text[-6000:]
    assert_no_crash(text, ros_log_dir, ('agent',) * 5 + ('evaluator', 'bag_player'))
