"""A rosbag2 recorder for already-serialized messages (MCAP by default; rosbags, no rclpy).

rosbags writes rosbag2 bags with the ``mcap`` storage plugin itself (the format ``ros2 bag``
records by default on Jazzy, which Foxglove and ``ros2 bag play`` open), so no other MCAP
library is needed. :class:`BagRecorder` takes CDR bytes as rclpy's ``serialize_message``
gives them (the same encoding rosbags writes), opens a connection per topic on first use,
and records each message at the time it is given (the evaluator gives header stamps, so the
bag's time is message time, as in the bags :func:`dmv_sched.io.bag.write_bag` writes).
"""

from __future__ import annotations

import shutil
from collections import Counter
from pathlib import Path

from dmv_sched.io.errors import BagError
from dmv_sched.io.msgtypes import typestore

__all__ = ['BagRecorder', 'cdr_stamp_ns']


def cdr_stamp_ns(raw: bytes, offset: int = 0) -> int:
    """The ``builtin_interfaces/Time`` at ``offset`` of a CDR message's body, in ns.

    For messages recorded as the bytes received (no deserialization): a message that
    starts with a ``std_msgs/Header`` has its stamp at offset 0 (sec int32, nanosec
    uint32); a sequence of such messages (``MarkerArray``) has its first element's at 4,
    after the sequence length. The byte order is the encapsulation's (its second byte:
    1 little-endian, 0 big-endian). BagError if the bytes are too short.
    """
    import struct

    if len(raw) < 4 + offset + 8:
        raise BagError(f'CDR message of {len(raw)} bytes has no stamp at offset {offset}')
    order = '<' if raw[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(f'{order}iI', raw, 4 + offset)
    return sec * 1_000_000_000 + nanosec


def cdr_sequence_length(raw: bytes) -> int:
    """The length of the sequence a CDR message's body starts with (``MarkerArray``)."""
    import struct

    if len(raw) < 8:
        raise BagError(f'CDR message of {len(raw)} bytes has no sequence length')
    return struct.unpack_from('<I' if raw[1] & 1 else '>I', raw, 4)[0]


class BagRecorder:
    """Records (topic, type, time, CDR bytes) into a new bag at ``path``."""

    def __init__(self, path: str | Path, storage: str = 'mcap') -> None:
        """Create the bag (``path`` must not exist); BagError naming the path if it cannot."""
        from rosbags.rosbag2 import StoragePlugin, Writer, WriterError

        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'bag output {str(self.path)!r} exists; remove it or choose another')
        plugins = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
        if storage not in plugins:
            raise BagError(f'bag storage {storage!r} is not one of {sorted(plugins)}')
        self._error = WriterError
        self._store = typestore()
        self._writer = Writer(self.path, version=8, storage_plugin=plugins[storage])
        try:
            self._writer.open()
        except WriterError as err:
            raise BagError(f'cannot create bag {str(self.path)!r}: {err}') from err
        self._conns: dict[str, object] = {}
        self.counts: Counter[str] = Counter()
        self.closed = False

    def write(self, topic: str, msgtype: str, t_ns: int, raw: bytes) -> None:
        """Record one message (``msgtype`` as ``pkg/msg/Type``) at ``t_ns`` [ns]."""
        conn = self._conns.get(topic)
        if conn is None:
            try:
                conn = self._writer.add_connection(topic, msgtype, typestore=self._store)
            except (self._error, KeyError) as err:
                raise BagError(
                    f'bag {str(self.path)!r}: topic {topic!r} ({msgtype}): {err}'
                ) from err
            self._conns[topic] = conn
        self._writer.write(conn, int(t_ns), bytes(raw))
        self.counts[topic] += 1

    def write_poses(self, topic: str, rows, frame_id: str) -> int:
        """Record geometry_msgs/PoseStamped of (stamp ns, x, y, yaw) rows; how many.

        For streams the caller holds as numbers anyway (the evaluator's ground truth): built
        and serialized here, once, instead of re-serializing every message as it arrives.
        """
        import math

        T = self._store.types
        kind = 'geometry_msgs/msg/PoseStamped'
        n = 0
        for t, x, y, yaw in rows:
            t = int(t)
            msg = T[kind](
                header=T['std_msgs/msg/Header'](
                    stamp=T['builtin_interfaces/msg/Time'](sec=t // 10**9, nanosec=t % 10**9),
                    frame_id=frame_id,
                ),
                pose=T['geometry_msgs/msg/Pose'](
                    position=T['geometry_msgs/msg/Point'](x=float(x), y=float(y), z=0.0),
                    orientation=T['geometry_msgs/msg/Quaternion'](
                        x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)
                    ),
                ),
            )
            self.write(topic, kind, t, self._store.serialize_cdr(msg, kind))
            n += 1
        return n

    def write_pose_covariances(self, topic: str, stamps_ns, x, P, frame_id: str) -> int:
        """Record PoseWithCovarianceStamped of states x (n, 3) and covariances P (n, 3, 3).

        The 6x6 layout of the agent's ``pose``: x, y, yaw at rows/columns 0, 1, 5.
        """
        import math

        import numpy as np

        T = self._store.types
        kind = 'geometry_msgs/msg/PoseWithCovarianceStamped'
        idx = (0, 1, 5)
        for t, xs, Ps in zip(stamps_ns, x, P, strict=True):
            t = int(t)
            cov = np.zeros(36)
            for a in range(3):
                for b in range(3):
                    cov[6 * idx[a] + idx[b]] = float(Ps[a][b])
            yaw = float(xs[2])
            pose = T['geometry_msgs/msg/Pose'](
                position=T['geometry_msgs/msg/Point'](x=float(xs[0]), y=float(xs[1]), z=0.0),
                orientation=T['geometry_msgs/msg/Quaternion'](
                    x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)
                ),
            )
            msg = T[kind](
                header=self._header(t, frame_id),
                pose=T['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
            )
            self.write(topic, kind, t, self._store.serialize_cdr(msg, kind))
        return len(stamps_ns)

    def write_decision(
        self,
        topic: str,
        t_ns: int,
        robot: int,
        candidates,
        chosen,
        prior_trace: float,
        achieved_trace: float,
        frame_id: str,
    ) -> None:
        """Record a dmv_sched_interfaces/ScheduleDecision with the fields an engine run has."""
        import numpy as np

        kind = 'dmv_sched_interfaces/msg/ScheduleDecision'
        u16 = np.zeros(0, np.uint16)
        msg = self._store.types[kind](
            header=self._header(int(t_ns), frame_id),
            agent_id=int(robot),
            scheduler='',
            candidates=np.array(candidates, np.uint16),
            candidate_trace=np.zeros(0),
            merit=np.zeros(0),
            requested=np.array(chosen, np.uint16),
            chosen=np.array(chosen, np.uint16),
            achieved_trace=np.array([achieved_trace], float),
            prior_trace=float(prior_trace),
            failed=u16,
            failed_reasons=[],
            gated=u16,
            payload_floats=0,
            payload_bytes=0,
            overhead_bytes=0,
            sched_cpu_us=0.0,
            step_wall_ms=0.0,
        )
        self.write(topic, kind, int(t_ns), self._store.serialize_cdr(msg, kind))

    def write_message(self, topic: str, msgtype: str, t_ns: int, msg) -> None:
        """Record a rosbags message object."""
        self.write(topic, msgtype, int(t_ns), self._store.serialize_cdr(msg, msgtype))

    @property
    def store(self):
        """The typestore messages are built with."""
        return self._store

    def _header(self, t: int, frame_id: str):
        T = self._store.types
        return T['std_msgs/msg/Header'](
            stamp=T['builtin_interfaces/msg/Time'](sec=t // 10**9, nanosec=t % 10**9),
            frame_id=frame_id,
        )

    def close(self) -> dict[str, int]:
        """Finish the bag (metadata.yaml written); messages per topic. Idempotent."""
        if not self.closed:
            self.closed = True
            try:
                self._writer.close()
            except self._error as err:
                shutil.rmtree(self.path, ignore_errors=True)
                raise BagError(f'finishing bag {str(self.path)!r}: {err}') from err
        return dict(self.counts)
