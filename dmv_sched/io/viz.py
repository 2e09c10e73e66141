"""What the visualization shows, computed without ROS: ellipses, links, path buffers, rates.

The ROS publishers (:mod:`dmv_sched.ros.viz`) and the replay renderer
(``dmv-sched render``) draw the same geometry from here:

- :func:`ellipse_points`: the k-sigma ellipse of a 2x2 position covariance P around a
  mean m, the points m + k V sqrt(L) (cos t, sin t) with P = V L V^T (eigen-decomposition).
  k = 2 is the contour at Mahalanobis distance 2 (it holds 1 - e^-2 = 86.5% of a 2D
  Gaussian's mass; the 95% contour is k = 2.448).
- :func:`sighted_position`: where a range-bearing measurement z = (r, b) taken from pose
  (x, y, yaw) puts its target: (x + r cos(yaw + b), y + r sin(yaw + b)), the end of a
  "chosen teammate" link (what the robot measured, not what the teammate believes).
- :class:`PathBuffer`: a bounded, decimated pose history (the ``path`` topics), and
  :func:`path_cdr`, its ``nav_msgs/Path`` as CDR bytes built directly (what rclpy's
  ``serialize_message`` gives for the same message, ~20x faster than building and
  converting 2000 PoseStamped objects; the publishers publish the bytes).
"""

from __future__ import annotations

import math
import struct
from collections import deque

import numpy as np
from numpy.typing import NDArray

from dmv_sched.errors import DmvSchedError

__all__ = ['PathBuffer', 'ellipse_points', 'path_cdr', 'sighted_position']


def ellipse_points(
    mean: NDArray[np.float64], cov: NDArray[np.float64], k: float = 2.0, n: int = 36
) -> NDArray[np.float64]:
    """(n + 1, 2) closed polyline of the k-sigma ellipse of ``cov`` (2x2) around ``mean``.

    Raises:
        DmvSchedError: ``cov`` is not a finite symmetric 2x2 matrix with eigenvalues >= 0.

    """
    P = np.asarray(cov, dtype=float)
    if (
        P.shape != (2, 2)
        or not np.all(np.isfinite(P))
        or abs(P[0, 1] - P[1, 0]) > 1e-9 * (1.0 + abs(P[0, 1]))
    ):
        raise DmvSchedError(f'ellipse: covariance must be a finite symmetric 2x2; got {P.tolist()}')
    lam, V = np.linalg.eigh(0.5 * (P + P.T))
    if lam[0] < -1e-12 * max(1.0, abs(lam[1])):
        raise DmvSchedError(f'ellipse: covariance {P.tolist()} has a negative eigenvalue {lam[0]}')
    t = np.linspace(0.0, 2.0 * math.pi, int(n) + 1)
    unit = np.stack([np.cos(t), np.sin(t)])  # (2, n + 1)
    pts = (V * (k * np.sqrt(np.clip(lam, 0.0, None)))) @ unit
    return np.asarray(mean, dtype=float)[:2, None].T + pts.T


def sighted_position(pose: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
    """(2,) position that measurement ``z`` = (range m, bearing rad) from ``pose`` points at."""
    x, y, yaw = (float(v) for v in pose[:3])
    r, b = float(z[0]), float(z[1])
    return np.array([x + r * math.cos(yaw + b), y + r * math.sin(yaw + b)])


class PathBuffer:
    """The last ``max_poses`` poses (stamp ns, x, y, yaw), at least ``min_step_ns`` apart."""

    def __init__(self, max_poses: int = 2000, min_step_ns: int = 100_000_000) -> None:
        """Keep at most ``max_poses``; drop poses closer than ``min_step_ns`` to the last."""
        if max_poses < 2:
            raise DmvSchedError(f'path: max_poses must be >= 2; got {max_poses}')
        self.min_step_ns = int(min_step_ns)
        self.poses: deque[tuple[int, float, float, float]] = deque(maxlen=int(max_poses))
        self.version = 0  # changes whenever the content does

    def add(self, stamp_ns: int, x: float, y: float, yaw: float) -> bool:
        """Append a pose unless it is too close after the last; a stamp going back clears."""
        if self.poses and stamp_ns < self.poses[-1][0]:
            self.poses.clear()  # time jumped back (a replay restarted): a new path
        elif self.poses and stamp_ns - self.poses[-1][0] < self.min_step_ns:
            return False
        self.poses.append((int(stamp_ns), float(x), float(y), float(yaw)))
        self.version += 1
        return True


_POSE = struct.Struct('<7d')  # position x, y, z; orientation x, y, z, w


def path_cdr(poses, frame_id: str) -> bytes:
    """``nav_msgs/Path`` of (stamp ns, x, y, yaw) ``poses`` as CDR bytes (little-endian).

    The message :func:`dmv_sched.ros.viz.path_msg` builds: header stamped with the last
    pose's time (0 without poses), every pose in ``frame_id`` at z = 0 with the
    orientation a rotation about z by yaw. Plain CDR: a 4-byte encapsulation header, then
    each primitive aligned to its size counted from the end of that header; a string is
    its length with the NUL (uint32), the bytes and the NUL.
    """
    fid = frame_id.encode() + b'\0'
    string = struct.pack('<I', len(fid)) + fid
    body = bytearray()

    def stamped(t: int) -> None:  # std_msgs/Header at a 4-aligned offset
        body.extend(struct.pack('<iI', *divmod(int(t), 1_000_000_000)))
        body.extend(string)

    def pad(n: int) -> None:
        body.extend(bytes(-len(body) % n))

    stamped(poses[-1][0] if poses else 0)
    pad(4)
    body.extend(struct.pack('<I', len(poses)))
    for t, x, y, yaw in poses:
        stamped(t)
        pad(8)
        body.extend(_POSE.pack(x, y, 0.0, 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)))
    return b'\x00\x01\x00\x00' + bytes(body)
