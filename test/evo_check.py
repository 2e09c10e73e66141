"""Run the real ``evo_ape`` on a robot's TUM files and read its RMSE (tests only)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path


def evo_ape_exe() -> str:
    """The venv's evo_ape (beside the interpreter), else the one on PATH."""
    here = Path(sys.executable).parent / 'evo_ape'
    found = str(here) if here.is_file() else shutil.which('evo_ape')
    if not found:
        raise RuntimeError('evo_ape not found: pip install -r requirements/dev.txt (evo)')
    return found


def evo_ape_rmse(gt: Path, est: Path, out_zip: Path) -> float:
    """``evo_ape tum GT EST -r trans_part --save_results ZIP``: the RMSE in its stats [m]."""
    res = subprocess.run(
        [
            evo_ape_exe(),
            'tum',
            str(gt),
            str(est),
            '-r',
            'trans_part',
            '--no_warnings',
            '--save_results',
            str(out_zip),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    with zipfile.ZipFile(out_zip) as z:
        return float(json.loads(z.read('stats.json'))['rmse'])
