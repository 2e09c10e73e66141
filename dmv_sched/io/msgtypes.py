"""Message types for rosbags: ROS 2 Jazzy's standard types plus ``dmv_sched_interfaces``.

The interface definitions are read from their ``.msg`` files (never duplicated in Python), so
the bags this package writes carry exactly the types the ROS nodes are built with.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

from dmv_sched.io.errors import BagError

if TYPE_CHECKING:
    from rosbags.typesys.store import Typestore

#: The interface package whose .msg files are registered.
INTERFACE_PACKAGE = 'dmv_sched_interfaces'
#: Environment variable naming a directory with the interface .msg files (checked first).
MSG_DIR_ENV = 'DMV_SCHED_MSG_DIR'
#: Messages of the interface package, in dependency order.
INTERFACE_MESSAGES = (
    'RelativeMeasurement',
    'RelativeMeasurementArray',
    'TraceMetadata',
    'Belief',
    'ScheduleDecision',
)

TWIST_STAMPED = 'geometry_msgs/msg/TwistStamped'
POSE_STAMPED = 'geometry_msgs/msg/PoseStamped'
POINT_CLOUD2 = 'sensor_msgs/msg/PointCloud2'
RELATIVE_MEASUREMENT = f'{INTERFACE_PACKAGE}/msg/RelativeMeasurement'
RELATIVE_MEASUREMENT_ARRAY = f'{INTERFACE_PACKAGE}/msg/RelativeMeasurementArray'

_SENTINEL = 'RelativeMeasurementArray.msg'


#: Where the definitions are in a source checkout of the project.
_SOURCE_MSG_DIR = Path(__file__).resolve().parents[2] / 'msg_defs' / 'msg'


def _candidates() -> list[tuple[str, Path]]:
    found: list[tuple[str, Path]] = [('the source checkout', _SOURCE_MSG_DIR)]
    for prefix in filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)):
        found.append(('AMENT_PREFIX_PATH', Path(prefix) / 'share' / INTERFACE_PACKAGE / 'msg'))
    return found


def interface_msg_dir() -> Path:
    """Directory holding the ``.msg`` files of ``dmv_sched_interfaces``.

    Looked up in this order: (1) the directory in ``$DMV_SCHED_MSG_DIR``; (2) ``msg_defs/msg``
    of the source checkout the package runs from; (3) ``share/dmv_sched_interfaces/msg``
    under each prefix of ``$AMENT_PREFIX_PATH``.

    Raises:
        BagError: ``$DMV_SCHED_MSG_DIR`` is set but lacks the files, or no place has them.

    """
    env = os.environ.get(MSG_DIR_ENV)
    if env:
        path = Path(env)
        if not (path / _SENTINEL).is_file():
            msg = (
                f'{MSG_DIR_ENV}={env!r} has no {_SENTINEL}; point it at the msg/ folder of '
                f'{INTERFACE_PACKAGE} or unset it'
            )
            raise BagError(msg)
        return path
    tried = _candidates()
    for _, path in tried:
        if (path / _SENTINEL).is_file():
            return path
    places = '; '.join(f'{str(p)!r} ({why})' for why, p in tried)
    msg = (
        f'cannot find the {INTERFACE_PACKAGE} .msg files; looked in {places}. Set '
        f'{MSG_DIR_ENV} to the msg/ folder, or source the workspace where {INTERFACE_PACKAGE} '
        'is installed'
    )
    raise BagError(msg)


@lru_cache(maxsize=4)
def _typestore_for(msg_dir: str) -> Typestore:
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for name in INTERFACE_MESSAGES:
        path = Path(msg_dir) / f'{name}.msg'
        try:
            text = path.read_text(encoding='utf-8')
        except OSError as err:
            msg = f'cannot read interface definition {str(path)!r}: {err}'
            raise BagError(msg) from err
        try:
            types.update(get_types_from_msg(text, f'{INTERFACE_PACKAGE}/msg/{name}'))
        except Exception as err:  # rosbags raises its own parse errors
            msg = f'interface definition {str(path)!r} does not parse: {err}'
            raise BagError(msg) from err
    store.register(types)
    for name in types:
        try:
            store.generate_msgdef(name, ros_version=2)
        except Exception as err:  # a field type that neither Jazzy nor the package defines
            msg = f'interface definition of {name!r} in {msg_dir!r} does not resolve: {err!r}'
            raise BagError(msg) from err
    return store


def typestore() -> Typestore:
    """ROS 2 Jazzy typestore with the ``dmv_sched_interfaces`` messages registered (cached)."""
    return _typestore_for(str(interface_msg_dir()))
