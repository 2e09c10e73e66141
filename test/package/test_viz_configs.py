"""The shipped rviz2 config and Foxglove layout: they parse, name real topics, are installed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import yaml
from ament_index_python.packages import get_package_share_directory

REPO = Path(__file__).resolve().parents[2]
RVIZ = REPO / 'config' / 'dmv_sched.rviz'
FOXGLOVE = REPO / 'config' / 'foxglove_layout.json'
#: what the nodes publish per robot (agent: pose, schedule, path, markers; evaluator:
#: ground_truth_path) and for the team; rviz2's pose tool publishes /initialpose
PER_ROBOT = {'pose', 'schedule', 'path', 'markers', 'ground_truth_path'}


def _topics(obj) -> set[str]:
    found: set[str] = set()
    if isinstance(obj, dict):
        for k, v in obj.items():
            if (
                k in ('Value', 'topicPath', 'poseTopic')
                and isinstance(v, str)
                and v.startswith('/')
            ):
                found.add(v)
            if k == 'topics' and isinstance(v, dict):
                found |= set(v)
            if k == 'paths' and isinstance(v, list):
                found |= {p['value'].split('.')[0] for p in v}
            found |= _topics(v)
    elif isinstance(obj, list):
        for v in obj:
            found |= _topics(v)
    return found


def _check(topics: set[str]) -> None:
    for t in topics:
        m = re.fullmatch(r'/robot(\d)/(\w+)', t)
        assert t in ('/landmarks', '/initialpose') or (m and m.group(2) in PER_ROBOT), t
    for r in range(1, 6):
        assert {f'/robot{r}/path', f'/robot{r}/markers', f'/robot{r}/ground_truth_path'} <= topics


def test_rviz_config_names_the_real_topics_in_the_map_frame():
    cfg = yaml.safe_load(RVIZ.read_text())
    assert cfg['Visualization Manager']['Global Options']['Fixed Frame'] == 'map'
    _check(_topics(cfg))
    # the nodes really publish those names (relative to the robot's namespace)
    src = (REPO / 'dmv_sched' / 'ros' / 'viz.py').read_text()
    assert "Path, 'path'" in src and "MarkerArray, 'markers'" in src
    assert "f'{ns}/ground_truth_path'" in src


def test_foxglove_layout_names_the_real_topics():
    layout = json.loads(FOXGLOVE.read_text())
    panel = layout['configById']['3D!dmvsched']
    assert panel['followTf'] == 'map' and layout['layout']['first'] == '3D!dmvsched'
    _check(_topics(layout))


def test_both_are_installed_with_the_package():
    share = Path(get_package_share_directory('dmv_sched')) / 'config'
    for f in (RVIZ, FOXGLOVE):
        assert (share / f.name).read_text() == f.read_text()
