"""The ``dmv-sched`` command: offline tools of the package.

Each subcommand lives in its own module, which provides ``add_parser(subparsers)``
(returning the argparse parser it added) and ``run(args) -> int``. Modules are
imported lazily so that ``dmv-sched --help`` stays fast and a subcommand's heavy
dependencies (matplotlib, scikit-learn, rclpy) load only when it runs.

Errors: a :class:`~dmv_sched.errors.DmvSchedError` is printed as ``ERROR: ...``
and the command exits with status 1; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Sequence

from dmv_sched import __version__
from dmv_sched.errors import DmvSchedError

#: subcommand name -> (module implementing it, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    'utias2bag': ('dmv_sched.io.cli_utias2bag', 'convert a UTIAS MRCLAM dataset to a rosbag2 bag'),
    'synth2bag': ('dmv_sched.sim.cli_synth2bag', 'write a synthetic team world as a rosbag2 bag'),
    'train': ('dmv_sched.learning.training.cli_train', 'train the surrogate MLP and export ONNX'),
    'sweep': (
        'dmv_sched.learning.training.cli_sweep',
        "hyper-parameter sweeps of the paper's Figs. 5-6",
    ),
    'evaluate': ('dmv_sched.evaluation.cli_evaluate', 'compare schedulers with the offline engine'),
    'team': ('dmv_sched.ros.cli_team', 'run player, agents and evaluator over DDS'),
    'render': ('dmv_sched.evaluation.render', 'draw a recorded replay (MCAP) as a PNG'),
    'demo': ('dmv_sched.cli_demo', 'the main job on the embedded default data'),
}


def _available() -> dict[str, tuple[str, str]]:
    """Subcommands whose module exists in this checkout."""
    found = {}
    for name, (module, text) in SUBCOMMANDS.items():
        if importlib.util.find_spec(module) is not None:
            found[name] = (module, text)
    return found


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    """Build the top-level parser; returns it and the loaded subcommand modules."""
    parser = argparse.ArgumentParser(
        prog='dmv-sched',
        description='Learning-based measurement scheduling for loosely-coupled '
        'cooperative localization (offline tools).',
    )
    parser.add_argument('--version', action='version', version=f'dmv-sched {__version__}')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    modules: dict[str, object] = {}
    for name, (module_name, text) in _available().items():
        module = importlib.import_module(module_name)
        module.add_parser(sub, name, text)
        modules[name] = module
    return parser, modules


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``dmv-sched``."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser, modules = build_parser()
    args = parser.parse_args(argv)
    if not args.command:
        parser.print_help()
        return 2
    try:
        return int(modules[args.command].run(args) or 0)
    except DmvSchedError as err:
        print(f'ERROR: {err}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print('ERROR: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
