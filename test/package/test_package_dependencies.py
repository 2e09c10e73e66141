"""package.xml against the code: every third-party import has its dependency, and back.

The imports are read from the source (AST, also inside functions) of ``dmv_sched/`` and
``launch/`` (run time) and of ``test/`` (test time); each top-level module that is neither
the standard library nor dmv_sched's own is mapped to its rosdep key. A ROS package
(``rclpy``, ``*_msgs``, ``*_srvs``, ``*_interfaces``, ``launch``...) is its own key. The optional
``train`` extra (scikit-learn, skl2onnx, onnx, matplotlib) is no run dependency: it must be
imported only inside functions or under ``dmv_sched/learning/training``.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

from catkin_pkg.package import parse_package

REPO = Path(__file__).resolve().parents[2]

#: import name -> rosdep key, for the non-ROS Python packages
PYTHON_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'tqdm': 'python3-tqdm',
    'ruamel': 'python3-ruamel.yaml',
    'yaml': 'python3-yaml',
    'onnxruntime': 'python3-onnxruntime-pip',
    'rosbags': 'python3-rosbags-pip',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'catkin_pkg': 'python3-catkin-pkg',
    'sklearn': 'python3-sklearn',
    'matplotlib': 'python3-matplotlib',
}
#: the optional ``train`` extra: not a run dependency (setup.py extras_require['train'])
TRAIN_EXTRA = {'sklearn': 'scikit-learn', 'skl2onnx': 'skl2onnx', 'onnx': 'onnx',
               'matplotlib': 'matplotlib'}  # fmt: skip
#: test-only imports installed with pip (requirements/dev.txt), no rosdep key
PIP_ONLY_TEST = {'onnx'}
#: ROS packages: the import name is the package name
ROS_PACKAGES = {'rclpy', 'launch', 'launch_ros', 'ament_index_python'}
#: the test tree's own helper modules
TEST_LOCAL = {'dmv_reference', 'team_reference', 'evo_check', 'conftest'}


def _is_ros_package(name: str) -> bool:
    return name in ROS_PACKAGES or name.endswith(('_msgs', '_srvs', '_interfaces'))


def third_party_imports(root: Path) -> dict[str, set[tuple[str, bool]]]:
    """module -> {(file, imported at module level)} of every non-stdlib import under root."""
    out: dict[str, set[tuple[str, bool]]] = {}
    for path in sorted(root.rglob('*.py')):
        tree = ast.parse(path.read_text(), str(path))
        top_level = {id(n) for n in tree.body}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top in sys.stdlib_module_names or top in ('dmv_sched', '__future__'):
                    continue
                rel = str(path.relative_to(REPO))
                out.setdefault(top, set()).add((rel, id(node) in top_level))
    return out


def key_of(module: str) -> str | None:
    """The rosdep key of an imported top-level module (None: not known here)."""
    if _is_ros_package(module):
        return module
    return PYTHON_KEYS.get(module)


def _package():
    return parse_package(str(REPO / 'package.xml'))


def test_every_run_time_import_has_a_run_dependency():
    pkg = _package()
    run = {d.name for d in pkg.exec_depends} | {d.name for d in pkg.build_export_depends}
    found = third_party_imports(REPO / 'dmv_sched')
    for module, where in third_party_imports(REPO / 'launch').items():
        found.setdefault(module, set()).update(where)
    missing = []
    for module, where in sorted(found.items()):
        if module in TRAIN_EXTRA:
            eager = sorted(
                f for f, top in where if top and not f.startswith('dmv_sched/learning/training/')
            )
            assert not eager, f'{module} (train extra) imported at module level in {eager}'
            continue
        key = key_of(module)
        if key is None or key not in run:
            missing.append((module, key, sorted(f for f, _ in where)[:3]))
    assert not missing, f'imports without an exec_depend in package.xml: {missing}'


def test_every_test_import_has_a_dependency():
    pkg = _package()
    deps = {d.name for d in pkg.exec_depends} | {d.name for d in pkg.test_depends}
    missing = []
    for module, where in sorted(third_party_imports(REPO / 'test').items()):
        if module in TEST_LOCAL or module in PIP_ONLY_TEST:
            continue
        key = key_of(module)
        if key is None or key not in deps:
            missing.append((module, key, sorted(f for f, _ in where)[:3]))
    assert not missing, f'test imports without a dependency in package.xml: {missing}'


def test_no_run_dependency_is_unused():
    """Each ROS or Python exec_depend is imported by the code (nav_msgs was not)."""
    pkg = _package()
    found = set(third_party_imports(REPO / 'dmv_sched')) | set(third_party_imports(REPO / 'launch'))
    used = {key_of(m) for m in found}
    unused = sorted(d.name for d in pkg.exec_depends if d.name not in used)
    assert unused == [], f'exec_depends no code imports: {unused}'


def test_train_extra_matches_setup_py():
    text = (REPO / 'setup.py').read_text()
    tree = ast.parse(text)
    extras = None
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == 'extras_require':
            extras = ast.literal_eval(node.value)
    assert extras is not None
    assert set(extras['train']) == set(TRAIN_EXTRA.values())


def test_license_maintainer_changelog_and_dataset_terms():
    pkg = _package()
    assert [str(x) for x in pkg.licenses] == ['Apache-2.0']
    license_text = (REPO / 'LICENSE').read_text()
    assert 'Apache License' in license_text and 'Version 2.0, January 2004' in license_text
    assert 'END OF TERMS AND CONDITIONS' in license_text
    for m in pkg.maintainers:
        assert 'example.org' not in m.email and m.name != 'dmv_sched developers'
    changelog = (REPO / 'CHANGELOG.rst').read_text()
    assert 'Changelog for package dmv_sched' in changelog
    assert f'{pkg.version} (' in changelog
    terms = (REPO / 'dmv_sched' / 'data' / 'README.md').read_text()
    assert 'Leung' in terms and '969-974' in terms  # the IJRR 2011 paper
    assert 'Source and terms' in terms
    iface = parse_package(str(REPO / 'msg_defs' / 'package.xml'))
    assert iface.maintainers[0].email == pkg.maintainers[0].email
    assert (REPO / 'msg_defs' / 'LICENSE').read_text() == license_text
