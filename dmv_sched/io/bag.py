"""rosbag2 bags of MRCLAM datasets, written and read with the rosbags library (no rclpy).

Bag layout (version 1 of ``dmv_sched.layout``), for every robot N of the dataset:

================================  =============================================  ==========
topic                             type                                           QoS
================================  =============================================  ==========
``/robotN/odom_input``            ``geometry_msgs/msg/TwistStamped``:             stream
                                  ``twist.linear.x`` = v [m/s],
                                  ``twist.angular.z`` = w [rad/s],
                                  frame ``robotN/base_link``
``/robotN/measurements``          ``dmv_sched_interfaces/msg/                     stream
                                  RelativeMeasurementArray``: all measurements
                                  of robot N with one stamp, covariance
                                  ``diag(range_sigma^2, bearing_sigma^2)``,
                                  frame ``robotN/base_link``
``/robotN/ground_truth``          ``geometry_msgs/msg/PoseStamped``, frame        stream
                                  ``map`` (for evaluation only; yaw as a
                                  rotation about z)
``/landmarks``                    ``sensor_msgs/msg/PointCloud2``, once at the    latched
                                  bag start, frame ``map``: one point per
                                  landmark with FLOAT32 ``x y z`` [m] (what
                                  rviz2's PointCloud2 display reads), UINT32
                                  ``id`` (subject number) and FLOAT64
                                  ``sigma_x sigma_y`` [m]; 32-byte points
================================  =============================================  ==========

QoS: *stream* is reliable, volatile, keep-last depth 100; *latched* is reliable,
transient-local, keep-last depth 1, so that a late subscriber still gets the map.

Every message is recorded at its header stamp [ns since epoch]. The bag metadata
(``custom_data``) records what was done: dataset name, barcodes, dataset provenance (slice,
synthesis and seed), load report counts, noise model, dmv_sched version, and any options of
the caller. The metadata file is written in rosbag2 version 8, the one ROS 2 Jazzy reads.
"""

from __future__ import annotations

import json
import re
import shutil
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from dmv_sched import __version__
from dmv_sched.core.measurement import PAPER_SIGMA_BEARING, PAPER_SIGMA_RANGE
from dmv_sched.io.errors import BagError, DatasetError
from dmv_sched.io.msgtypes import (
    POINT_CLOUD2,
    POSE_STAMPED,
    RELATIVE_MEASUREMENT_ARRAY,
    TWIST_STAMPED,
    interface_msg_dir,
    typestore,
)
from dmv_sched.io.utias import (
    Dataset,
    Issue,
    Landmark,
    LoadReport,
    ReportBuilder,
    RobotData,
)

if TYPE_CHECKING:
    from rosbags.interfaces import Connection

__all__ = [
    'LANDMARKS_TOPIC',
    'LATCHED_QOS',
    'STORAGES',
    'STREAM_QOS',
    'WORLD_FRAME',
    'BagInfo',
    'QosSpec',
    'RawMessage',
    'TopicSummary',
    'bag_info',
    'base_frame',
    'decode_landmarks',
    'ground_truth_topic',
    'interface_msg_dir',
    'iter_raw',
    'measurements_topic',
    'odom_topic',
    'read_bag',
    'stored_landmarks',
    'write_bag',
]

#: Storage plugins that can be written: rosbag2's MCAP (default) and sqlite3.
STORAGES = ('mcap', 'sqlite3')
#: Version of the topic layout documented above (``custom_data['dmv_sched.layout']``).
LAYOUT_VERSION = '1'
#: rosbag2 metadata version written (8 is ROS 2 Jazzy's).
BAG_VERSION = 8
LANDMARKS_TOPIC = '/landmarks'
WORLD_FRAME = 'map'
#: Default measurement noise (range [m], bearing [rad]): the seed paper's (core.measurement).
DEFAULT_RANGE_SIGMA = PAPER_SIGMA_RANGE
DEFAULT_BEARING_SIGMA = PAPER_SIGMA_BEARING

_ROBOT_TOPIC_RE = re.compile(r'/robot(\d+)/(odom_input|measurements|ground_truth)')
_KIND_TYPES = {
    'odom_input': TWIST_STAMPED,
    'measurements': RELATIVE_MEASUREMENT_ARRAY,
    'ground_truth': POSE_STAMPED,
}
_KEY = 'dmv_sched.'
_FLOAT32, _FLOAT64, _UINT32 = 7, 8, 6  # sensor_msgs/PointField datatypes
#: Point layout written: (name, offset [bytes], PointField datatype). x, y, z are FLOAT32
#: because rviz2's PointCloud2 display accepts no other type for them; the float32
#: rounding of a surveyed position is below 1 um within 100 m. Clouds written before
#: (every field FLOAT64, 48-byte points) are still read: decode_landmarks follows each
#: field's declared datatype and offset.
_POINT_LAYOUT = (
    ('x', 0, _FLOAT32),
    ('y', 4, _FLOAT32),
    ('z', 8, _FLOAT32),
    ('id', 12, _UINT32),
    ('sigma_x', 16, _FLOAT64),
    ('sigma_y', 24, _FLOAT64),
)
_POINT_FIELDS = tuple(name for name, _, _ in _POINT_LAYOUT)
_POINT_STEP = 32
#: datatypes accepted per field when reading (float fields: either width)
_READ_TYPES = {_FLOAT32: 'f4', _FLOAT64: 'f8', _UINT32: 'u4'}


def odom_topic(robot: int) -> str:
    """Odometry topic of ``robot``: ``/robotN/odom_input``."""
    return f'/robot{robot}/odom_input'


def measurements_topic(robot: int) -> str:
    """Relative measurement topic of ``robot``: ``/robotN/measurements``."""
    return f'/robot{robot}/measurements'


def ground_truth_topic(robot: int) -> str:
    """Ground-truth topic of ``robot``: ``/robotN/ground_truth``."""
    return f'/robot{robot}/ground_truth'


def base_frame(robot: int) -> str:
    """Body frame of ``robot``: ``robotN/base_link`` (REP-105 naming)."""
    return f'robot{robot}/base_link'


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile, spelled as in rosbag2 metadata.

    Attributes:
        reliability: ``'reliable'`` or ``'best_effort'``.
        durability: ``'volatile'`` or ``'transient_local'``.
        history: ``'keep_last'`` or ``'keep_all'``.
        depth: queue depth for ``keep_last``.

    """

    reliability: str = 'reliable'
    durability: str = 'volatile'
    history: str = 'keep_last'
    depth: int = 100

    def to_rosbags(self) -> object:
        """The profile as a ``rosbags.interfaces.Qos`` (default deadline, lifespan, lease)."""
        from rosbags.interfaces import (
            Qos,
            QosDurability,
            QosHistory,
            QosLiveliness,
            QosReliability,
            QosTime,
        )

        zero = QosTime(0, 0)
        return Qos(
            QosHistory[self.history.upper()],
            self.depth,
            QosReliability[self.reliability.upper()],
            QosDurability[self.durability.upper()],
            zero,
            zero,
            QosLiveliness.AUTOMATIC,
            zero,
            False,
        )

    @classmethod
    def from_rosbags(cls, qos: object) -> QosSpec:
        """Spec of a ``rosbags.interfaces.Qos``."""
        return cls(
            qos.reliability.name.lower(),  # type: ignore[attr-defined]
            qos.durability.name.lower(),  # type: ignore[attr-defined]
            qos.history.name.lower(),  # type: ignore[attr-defined]
            int(qos.depth),  # type: ignore[attr-defined]
        )


#: QoS of the data streams (odometry, measurements, ground truth).
STREAM_QOS = QosSpec()
#: QoS of the landmark map: transient local, so late joiners get it.
LATCHED_QOS = QosSpec(durability='transient_local', depth=1)


class _Stream(NamedTuple):
    topic: str
    msgtype: str
    qos: QosSpec
    t_ns: np.ndarray
    make: Callable[[int], object]


def _stamp(store: object, t_ns: int) -> object:
    sec, nanosec = divmod(int(t_ns), 10**9)
    return store.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)  # type: ignore[attr-defined]


def _streams(
    dataset: Dataset, store: object, range_sigma: float, bearing_sigma: float
) -> list[_Stream]:
    types = store.types  # type: ignore[attr-defined]
    Time = types['builtin_interfaces/msg/Time']
    Header = types['std_msgs/msg/Header']
    Vector3 = types['geometry_msgs/msg/Vector3']
    Twist = types['geometry_msgs/msg/Twist']
    TwistStamped = types[TWIST_STAMPED]
    Point = types['geometry_msgs/msg/Point']
    Quaternion = types['geometry_msgs/msg/Quaternion']
    Pose = types['geometry_msgs/msg/Pose']
    PoseStamped = types[POSE_STAMPED]
    Meas = types['dmv_sched_interfaces/msg/RelativeMeasurement']
    MeasArray = types[RELATIVE_MEASUREMENT_ARRAY]
    covariance = np.array([range_sigma**2, 0.0, 0.0, bearing_sigma**2], dtype=np.float64)

    def header(t_ns: int, frame: str) -> object:
        sec, nanosec = divmod(int(t_ns), 10**9)
        return Header(stamp=Time(sec=sec, nanosec=nanosec), frame_id=frame)

    t0 = dataset.time_range()[0]
    streams = [
        _Stream(
            LANDMARKS_TOPIC,
            POINT_CLOUD2,
            LATCHED_QOS,
            np.array([t0], dtype=np.int64),
            lambda _i: _landmark_cloud(store, dataset.landmarks, t0),
        )
    ]
    for rid in dataset.robot_ids:
        robot = dataset.robots[rid]
        frame = base_frame(rid)

        def odom(i: int, r: RobotData = robot, frame: str = frame) -> object:
            return TwistStamped(
                header=header(r.odom_t_ns[i], frame),
                twist=Twist(
                    linear=Vector3(x=float(r.odom_v[i]), y=0.0, z=0.0),
                    angular=Vector3(x=0.0, y=0.0, z=float(r.odom_w[i])),
                ),
            )

        t = robot.meas_t_ns
        starts = np.flatnonzero(np.r_[True, t[1:] != t[:-1]]) if t.size else np.zeros(0, int)
        ends = np.r_[starts[1:], t.size].astype(np.int64)

        def meas(
            g: int,
            r: RobotData = robot,
            frame: str = frame,
            rid: int = rid,
            starts: np.ndarray = starts,
            ends: np.ndarray = ends,
        ) -> object:
            a, b = int(starts[g]), int(ends[g])
            items = [
                Meas(
                    observer_id=rid,
                    target_id=int(r.meas_subject[k]),
                    range=float(r.meas_range[k]),
                    bearing=float(r.meas_bearing[k]),
                    covariance=covariance.copy(),
                )
                for k in range(a, b)
            ]
            return MeasArray(
                header=header(r.meas_t_ns[a], frame), observer_id=rid, measurements=items
            )

        def truth(i: int, r: RobotData = robot) -> object:
            half = 0.5 * float(r.gt_yaw[i])
            return PoseStamped(
                header=header(r.gt_t_ns[i], WORLD_FRAME),
                pose=Pose(
                    position=Point(x=float(r.gt_x[i]), y=float(r.gt_y[i]), z=0.0),
                    orientation=Quaternion(x=0.0, y=0.0, z=np.sin(half), w=np.cos(half)),
                ),
            )

        streams += [
            _Stream(odom_topic(rid), TWIST_STAMPED, STREAM_QOS, robot.odom_t_ns, odom),
            _Stream(
                measurements_topic(rid), RELATIVE_MEASUREMENT_ARRAY, STREAM_QOS, t[starts], meas
            ),
            _Stream(ground_truth_topic(rid), POSE_STAMPED, STREAM_QOS, robot.gt_t_ns, truth),
        ]
    return streams


def _landmark_cloud(store: object, landmarks: Mapping[int, Landmark], t_ns: int) -> object:
    types = store.types  # type: ignore[attr-defined]
    PointField = types['sensor_msgs/msg/PointField']
    ids = sorted(landmarks)
    layout = {name: (off, dt) for name, off, dt in _POINT_LAYOUT}
    points = np.zeros(len(ids), dtype=_point_dtype(False, layout, _POINT_STEP))
    for k, lid in enumerate(ids):
        lm = landmarks[lid]
        points[k] = (lm.x, lm.y, 0.0, lid, lm.sigma_x, lm.sigma_y)
    fields = [
        PointField(name=name, offset=off, datatype=dt, count=1) for name, off, dt in _POINT_LAYOUT
    ]
    return types[POINT_CLOUD2](
        header=types['std_msgs/msg/Header'](stamp=_stamp(store, t_ns), frame_id=WORLD_FRAME),
        height=1,
        width=len(ids),
        fields=fields,
        is_bigendian=False,
        point_step=_POINT_STEP,
        row_step=_POINT_STEP * len(ids),
        data=np.frombuffer(points.tobytes(), dtype=np.uint8),
        is_dense=True,
    )


def _point_dtype(bigendian: bool, layout: Mapping[str, tuple[int, int]], step: int) -> np.dtype:
    """The numpy dtype of a point: ``layout`` maps field name -> (offset, PointField datatype)."""
    order = '>' if bigendian else '<'
    return np.dtype(
        {
            'names': list(_POINT_FIELDS),
            'formats': [f'{order}{_READ_TYPES[layout[n][1]]}' for n in _POINT_FIELDS],
            'offsets': [layout[n][0] for n in _POINT_FIELDS],
            'itemsize': step,
        }
    )


def stored_landmarks(landmarks: Mapping[int, Landmark]) -> dict[int, Landmark]:
    """``landmarks`` as a bag stores them: positions rounded to float32 (the cloud's x, y)."""
    return {
        lid: Landmark(
            float(np.float32(lm.x)), float(np.float32(lm.y)), float(lm.sigma_x), float(lm.sigma_y)
        )
        for lid, lm in landmarks.items()
    }


def decode_landmarks(cloud: object) -> dict[int, Landmark]:
    """Landmarks of a ``/landmarks`` PointCloud2 message (rosbags or rclpy object).

    x, y, z and the sigmas may be FLOAT32 or FLOAT64 (bags written before x, y, z became
    FLOAT32 have FLOAT64 everywhere), ``id`` UINT32; offsets are the message's own.

    Raises:
        BagError: a field is missing or of an unexpected type.

    """
    fields = {f.name: f for f in cloud.fields}  # type: ignore[attr-defined]
    for name in _POINT_FIELDS:
        want = (_UINT32,) if name == 'id' else (_FLOAT32, _FLOAT64)
        if name not in fields or int(fields[name].datatype) not in want:
            got = int(fields[name].datatype) if name in fields else None
            msg = (
                f'landmark cloud: field {name!r} must have PointField datatype '
                f'{" or ".join(map(str, want))}, got {got} (fields {sorted(fields)}); '
                'write it with dmv_sched.io.bag.write_bag'
            )
            raise BagError(msg)
    dtype = _point_dtype(
        bool(cloud.is_bigendian),  # type: ignore[attr-defined]
        {n: (int(fields[n].offset), int(fields[n].datatype)) for n in _POINT_FIELDS},
        int(cloud.point_step),  # type: ignore[attr-defined]
    )
    count = int(cloud.width) * int(cloud.height)  # type: ignore[attr-defined]
    points = np.frombuffer(bytes(cloud.data), dtype=dtype, count=count)  # type: ignore[attr-defined]
    return {
        int(p['id']): Landmark(
            float(p['x']), float(p['y']), float(p['sigma_x']), float(p['sigma_y'])
        )
        for p in points
    }


def _custom_data(
    dataset: Dataset, range_sigma: float, bearing_sigma: float, extra: Mapping[str, str] | None
) -> dict[str, str]:
    data = {
        f'{_KEY}version': __version__,
        f'{_KEY}layout': LAYOUT_VERSION,
        f'{_KEY}dataset': dataset.name,
        f'{_KEY}barcodes': json.dumps({str(k): v for k, v in sorted(dataset.barcodes.items())}),
        f'{_KEY}meta': json.dumps(dict(sorted(dataset.meta.items()))),
        f'{_KEY}load_report': json.dumps(dataset.report.to_dict()),
        f'{_KEY}noise': json.dumps(
            {'range_sigma_m': range_sigma, 'bearing_sigma_rad': bearing_sigma}
        ),
    }
    for key, value in (extra or {}).items():
        if not isinstance(value, str):
            msg = f'custom data {key!r} must be a string, got {value!r}; serialize it first'
            raise BagError(msg)
        data[key if key.startswith(_KEY) else f'{_KEY}{key}'] = value
    return data


def _prepare_output(path: Path, overwrite: bool) -> None:
    if not path.exists():
        return
    if not overwrite:
        msg = f'output {str(path)!r} exists; choose another path or allow overwriting (--force)'
        raise BagError(msg)
    is_bag = path.is_dir() and ((path / 'metadata.yaml').is_file() or not any(path.iterdir()))
    if not is_bag:
        msg = (
            f'output {str(path)!r} exists and is not a rosbag2 directory (no metadata.yaml); '
            'refusing to delete it: remove it yourself or choose another path'
        )
        raise BagError(msg)
    shutil.rmtree(path)


def write_bag(
    dataset: Dataset,
    path: str | Path,
    *,
    storage: str = 'mcap',
    range_sigma: float = DEFAULT_RANGE_SIGMA,
    bearing_sigma: float = DEFAULT_BEARING_SIGMA,
    custom_data: Mapping[str, str] | None = None,
    overwrite: bool = False,
    progress: bool = False,
) -> dict[str, int]:
    """Write ``dataset`` as a rosbag2 bag with the layout of this module.

    Args:
        dataset: the records to write (all of them; slice it first for a window).
        path: bag directory to create.
        storage: ``'mcap'`` or ``'sqlite3'``.
        range_sigma: range noise [m] written into each measurement's covariance.
        bearing_sigma: bearing noise [rad] written into each measurement's covariance.
        custom_data: more text entries for the bag metadata (keys get a ``dmv_sched.`` prefix).
        overwrite: replace an existing bag directory at ``path``.
        progress: show a tqdm progress bar on stderr.

    Returns:
        Messages written per topic.

    Raises:
        BagError: bad storage or sigma, existing output, empty dataset, or a write failure
            (the partial bag is removed).

    """
    from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

    if storage not in STORAGES:
        msg = f'storage {storage!r} is not supported; use one of {", ".join(STORAGES)}'
        raise BagError(msg)
    for name, sigma in (('range_sigma', range_sigma), ('bearing_sigma', bearing_sigma)):
        if not np.isfinite(sigma) or sigma < 0:
            msg = f'{name} {sigma!r} is invalid; give a standard deviation >= 0'
            raise BagError(msg)
    try:
        dataset.time_range()
    except DatasetError as err:
        msg = f'nothing to write to {str(path)!r}: {err}'
        raise BagError(msg) from err
    path = Path(path)
    _prepare_output(path, overwrite)
    store = typestore()
    streams = _streams(dataset, store, range_sigma, bearing_sigma)
    meta = _custom_data(dataset, range_sigma, bearing_sigma, custom_data)

    # Merge all streams into one time order; ties keep the stream order (landmarks first).
    stamps = np.concatenate([s.t_ns for s in streams])
    sids = np.concatenate([np.full(s.t_ns.size, k, dtype=np.int64) for k, s in enumerate(streams)])
    index = np.concatenate([np.arange(s.t_ns.size) for s in streams])
    order = np.lexsort((sids, stamps))

    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    counts = {s.topic: 0 for s in streams}
    bar = _progress_bar(progress, int(order.size), path.name)
    created = False
    try:
        with Writer(path, version=BAG_VERSION, storage_plugin=plugin) as writer:
            created = True
            for key, value in meta.items():
                writer.set_custom_data(key, value)
            conns = [
                writer.add_connection(
                    s.topic, s.msgtype, typestore=store, offered_qos_profiles=[s.qos.to_rosbags()]
                )
                for s in streams
            ]
            serialize = store.serialize_cdr
            done = 0
            for k in order.tolist():
                sid = sids[k]
                stream = streams[sid]
                writer.write(
                    conns[sid],
                    int(stamps[k]),
                    serialize(stream.make(int(index[k])), stream.msgtype),
                )
                done += 1
                if bar is not None and done % 4096 == 0:
                    bar.update(4096)
            for s in streams:
                counts[s.topic] = int(s.t_ns.size)
    except WriterError as err:
        if created:
            shutil.rmtree(path, ignore_errors=True)
        msg = f'writing bag {str(path)!r}: {err}'
        raise BagError(msg) from err
    except BaseException:
        if created:
            shutil.rmtree(path, ignore_errors=True)
        raise
    finally:
        if bar is not None:
            bar.update(bar.total - bar.n)
            bar.close()
    return counts


def _progress_bar(enabled: bool, total: int, name: str) -> object | None:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=total,
        unit='msg',
        unit_scale=True,
        desc=f'writing {name}',
        file=sys.stderr,
        dynamic_ncols=True,
    )


# ---------------------------------------------------------------------------------------------
# Reading


class RawMessage(NamedTuple):
    """One serialized message of a bag.

    Attributes:
        topic: topic name.
        msgtype: message type, e.g. ``'geometry_msgs/msg/TwistStamped'``.
        t_ns: record time [ns since epoch] (the header stamp for bags of this package).
        rawdata: CDR bytes, publishable as they are.

    """

    topic: str
    msgtype: str
    t_ns: int
    rawdata: bytes


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag: type, message count and the QoS profiles it was offered with."""

    topic: str
    msgtype: str
    count: int
    qos: tuple[QosSpec, ...]


@dataclass(frozen=True)
class BagInfo:
    """What a bag holds.

    Attributes:
        path: the bag.
        storage: ``'mcap'`` or ``'sqlite3'``.
        start_ns: first record time [ns since epoch].
        end_ns: last record time [ns since epoch].
        message_count: number of messages.
        topics: topic -> summary.
        custom_data: the metadata's ``custom_data`` (empty if none).

    """

    path: Path
    storage: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, TopicSummary]
    custom_data: dict[str, str] = field(default_factory=dict)


def _open(path: str | Path) -> object:
    from rosbags.rosbag2 import Reader

    path = Path(path)
    try:
        reader = Reader(path)
        reader.open()
    except FileNotFoundError as err:
        msg = f'bag {str(path)!r} does not exist or lacks metadata.yaml: {err}'
        raise BagError(msg) from err
    except Exception as err:  # rosbags ReaderError and storage errors
        msg = f'cannot open bag {str(path)!r}: {err}'
        raise BagError(msg) from err
    return reader


def _read_custom(path: Path) -> dict[str, str]:
    meta = path / 'metadata.yaml'
    if not meta.is_file():
        return {}
    from ruamel.yaml import YAML

    try:
        info = YAML(typ='safe').load(meta.read_text(encoding='utf-8'))
    except Exception as err:  # YAML or OS error; the reader already accepted this file
        msg = f'cannot read {str(meta)!r}: {err}'
        raise BagError(msg) from err
    data = (info or {}).get('rosbag2_bagfile_information', {}).get('custom_data') or {}
    return {str(k): str(v) for k, v in data.items()}


def _check_types(path: Path, connections: list[Connection], store: object) -> None:
    known = store.fielddefs  # type: ignore[attr-defined]
    for conn in connections:
        if conn.msgtype not in known:
            msg = (
                f'bag {str(path)!r}: topic {conn.topic!r} has message type {conn.msgtype!r}, '
                'which dmv_sched does not know (it knows the ROS 2 Jazzy standard types and '
                'dmv_sched_interfaces); convert the data with `dmv-sched utias2bag`, or drop '
                'that topic from the bag'
            )
            raise BagError(msg)


def bag_info(path: str | Path) -> BagInfo:
    """Summary of a bag: storage, times, topics with types, counts and QoS, custom data."""
    path = Path(path)
    reader = _open(path)
    try:
        topics: dict[str, TopicSummary] = {}
        for conn in reader.connections:  # type: ignore[attr-defined]
            qos = tuple(QosSpec.from_rosbags(q) for q in conn.ext.offered_qos_profiles)
            previous = topics.get(conn.topic)
            count = conn.msgcount + (previous.count if previous else 0)
            topics[conn.topic] = TopicSummary(conn.topic, conn.msgtype, count, qos)
        files = [p.suffix for p in path.iterdir()] if path.is_dir() else [path.suffix]
        storage = 'mcap' if '.mcap' in files else 'sqlite3'
        count = int(reader.message_count)  # type: ignore[attr-defined]
        return BagInfo(
            path,
            storage,
            int(reader.start_time) if count else 0,  # type: ignore[attr-defined]
            int(reader.end_time) - 1 if count else 0,  # type: ignore[attr-defined]
            count,
            topics,
            _read_custom(path) if path.is_dir() else {},
        )
    finally:
        reader.close()  # type: ignore[attr-defined]


def iter_raw(
    path: str | Path,
    *,
    topics: list[str] | tuple[str, ...] | None = None,
    start_ns: int | None = None,
    stop_ns: int | None = None,
    check_types: bool = True,
) -> Iterator[RawMessage]:
    """Serialized messages of a bag in time order (for the bag player).

    The bag is opened and checked at the call, so a bad bag fails before anything is
    played; the returned iterator closes the bag when exhausted (or closed).

    Args:
        path: the bag directory (or a single ``.mcap``/``.db3`` file).
        topics: only these topics; None for all.
        start_ns: only records at or after this time [ns since epoch].
        stop_ns: only records before this time [ns since epoch].
        check_types: check that every message type of the selected topics is known.

    Raises:
        BagError: the bag cannot be opened, a requested topic is absent, or (check_types) a
            message type is unknown; later, while iterating, if the storage is corrupt.

    """
    path = Path(path)
    reader = _open(path)
    try:
        conns = list(reader.connections)  # type: ignore[attr-defined]
        if topics is not None:
            present = {c.topic for c in conns}
            missing = [t for t in topics if t not in present]
            if missing:
                msg = f'bag {str(path)!r} has no topic {missing[0]!r}; it has {sorted(present)}'
                raise BagError(msg)
            conns = [c for c in conns if c.topic in set(topics)]
        if check_types:
            _check_types(path, conns, typestore())
    except BaseException:
        reader.close()  # type: ignore[attr-defined]
        raise
    return _iterate(path, reader, conns, start_ns, stop_ns)


def _iterate(
    path: Path, reader: object, conns: list, start_ns: int | None, stop_ns: int | None
) -> Iterator[RawMessage]:
    try:
        if not conns:
            return
        messages = reader.messages(conns, start=start_ns, stop=stop_ns)  # type: ignore[attr-defined]
        for conn, t_ns, raw in messages:
            yield RawMessage(conn.topic, conn.msgtype, int(t_ns), bytes(raw))
    except Exception as err:  # rosbags ReaderError, corrupted storage
        msg = f'reading bag {str(path)!r}: {err}'
        raise BagError(msg) from err
    finally:
        reader.close()  # type: ignore[attr-defined]


def _stamp_ns(header: object) -> int:
    stamp = header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 10**9 + int(stamp.nanosec)


def _report_from(custom: Mapping[str, str]) -> LoadReport:
    text = custom.get(f'{_KEY}load_report')
    if not text:
        return LoadReport()
    data = json.loads(text)
    builder = ReportBuilder()
    for reason, count in data.get('counts', {}).items():
        builder.counts[reason] += int(count)
    for item in data.get('examples', []):
        file, _, line = item['at'].rpartition(':')
        if not file or not line.isdigit():
            file, line = item['at'], '0'
        builder.example(Issue(item['reason'], file, int(line), item['detail']))
    return builder.build()


def read_bag(path: str | Path) -> Dataset:
    """Rebuild the :class:`~dmv_sched.io.utias.Dataset` a bag of this layout was written from.

    Records come back one for one (measurement groups are split again); ground-truth yaw is
    recovered from the quaternion, wrapped into (-pi, pi]. Name, barcodes, provenance and the
    source's load report come from the bag's custom data when present. Topics outside the
    layout are ignored and counted under ``ignored_topic``.

    Raises:
        BagError: unreadable bag, an unknown message type, or a layout topic of the wrong type.

    """
    path = Path(path)
    store = typestore()
    custom = _read_custom(path) if path.is_dir() else {}
    reader = _open(path)
    builder = ReportBuilder()
    robots: dict[int, dict[str, list]] = {}
    landmarks: dict[int, Landmark] = {}
    try:
        conns = list(reader.connections)  # type: ignore[attr-defined]
        _check_types(path, conns, store)
        wanted = []
        for conn in conns:
            match = _ROBOT_TOPIC_RE.fullmatch(conn.topic)
            expected = (
                _KIND_TYPES[match.group(2)]
                if match
                else POINT_CLOUD2
                if conn.topic == LANDMARKS_TOPIC
                else None
            )
            if expected is None:
                builder.add(
                    'ignored_topic',
                    conn.topic,
                    0,
                    f'topic of type {conn.msgtype} is not in the dmv_sched layout',
                )
                continue
            if conn.msgtype != expected:
                msg = (
                    f'bag {str(path)!r}: topic {conn.topic!r} has type {conn.msgtype!r}, '
                    f'expected {expected!r}; was it written by dmv_sched.io.bag.write_bag?'
                )
                raise BagError(msg)
            if match:
                robots.setdefault(int(match.group(1)), {})
            wanted.append(conn)
        deserialize = store.deserialize_cdr
        for conn, _t, raw in reader.messages(wanted) if wanted else ():  # type: ignore[attr-defined]
            msg = deserialize(raw, conn.msgtype)
            if conn.topic == LANDMARKS_TOPIC:
                landmarks = decode_landmarks(msg)
                continue
            match = _ROBOT_TOPIC_RE.fullmatch(conn.topic)
            rows = robots[int(match.group(1))].setdefault(match.group(2), [])
            t = _stamp_ns(msg.header)
            if conn.msgtype == TWIST_STAMPED:
                rows.append((t, msg.twist.linear.x, msg.twist.angular.z))
            elif conn.msgtype == POSE_STAMPED:
                q = msg.pose.orientation
                yaw = np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y**2 + q.z**2))
                rows.append((t, msg.pose.position.x, msg.pose.position.y, float(yaw)))
            else:
                rows.extend((t, m.target_id, m.range, m.bearing) for m in msg.measurements)
    except BagError:
        raise
    except Exception as err:  # rosbags ReaderError, deserialization of corrupt data
        msg = f'reading bag {str(path)!r}: {err}'
        raise BagError(msg) from err
    finally:
        reader.close()  # type: ignore[attr-defined]

    data = {rid: _robot_from_rows(rid, rows) for rid, rows in sorted(robots.items())}
    barcodes = {int(k): int(v) for k, v in json.loads(custom.get(f'{_KEY}barcodes', '{}')).items()}
    meta = json.loads(custom.get(f'{_KEY}meta', '{}'))
    meta['bag'] = str(path)
    report = _report_from(custom).merged(builder.build())
    name = custom.get(f'{_KEY}dataset', path.name)
    return Dataset(name, data, landmarks, barcodes, report, meta)


def _columns(rows: list[tuple], ncols: int) -> list[np.ndarray]:
    if not rows:
        return [np.zeros(0, dtype=np.int64)] + [np.zeros(0) for _ in range(ncols - 1)]
    t = np.array([r[0] for r in rows], dtype=np.int64)
    order = np.argsort(t, kind='stable')
    values = np.array([r[1:] for r in rows], dtype=np.float64)[order]
    return [t[order]] + [values[:, k] for k in range(ncols - 1)]


def _robot_from_rows(rid: int, rows: dict[str, list]) -> RobotData:
    ot, ov, ow = _columns(rows.get('odom_input', []), 3)
    mt, ms, mr, mb = _columns(rows.get('measurements', []), 4)
    gt, gx, gy, gyaw = _columns(rows.get('ground_truth', []), 4)
    return RobotData(rid, ot, ov, ow, mt, ms.astype(np.int64), mr, mb, gt, gx, gy, gyaw)
