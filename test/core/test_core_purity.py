"""dmv_sched.core imports neither rclpy nor any *_msgs module (it serves the offline engine too)."""

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]

PROBE = """
import importlib, pkgutil, sys
import dmv_sched.core as core
names = sorted(m.name for m in pkgutil.iter_modules(core.__path__))
for name in names:
    importlib.import_module('dmv_sched.core.' + name)
bad = sorted(n for n in sys.modules
             if n == 'rclpy' or n.startswith('rclpy.') or n.split('.')[0].endswith('_msgs'))
print(','.join(names))
print(','.join(bad))
"""


def test_core_imports_no_ros():
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run(
        [sys.executable, '-c', PROBE], cwd=REPO, env=env, capture_output=True, text=True, timeout=60
    )
    assert out.returncode == 0, out.stderr
    names, bad = out.stdout.splitlines()
    for required in (
        'angles',
        'belief',
        'dmv',
        'gating',
        'measurement',
        'motion',
        'omega',
        'sequential',
    ):
        assert required in names.split(',')
    assert bad == ''
