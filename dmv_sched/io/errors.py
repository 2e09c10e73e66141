"""Errors of :mod:`dmv_sched.io`.

Lower-level errors (``OSError``, rosbags' ``ReaderError``/``WriterError``) are translated into
these at the boundary of the subpackage, with the path and the value that failed.
"""

from dmv_sched.errors import DmvSchedError


class DatasetError(DmvSchedError):
    """A UTIAS MRCLAM dataset directory cannot be read or is inconsistent."""


class BagError(DmvSchedError):
    """A rosbag2 bag cannot be written or read with the dmv_sched layout."""
