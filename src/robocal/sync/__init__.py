"""Time synchronisation of a joint log and a video's plane track (``robocal sync``).

The two run on different clocks: ``t_log = rate · t_video + offset``. See
:func:`synchronise` for the method (speed-profile correlation, sub-frame position fit,
stop-and-go dwell averaging) and :func:`read_plane_track` for PLANE.csv.
"""

from robocal.sync.align import SyncMode, SyncResult, synchronise
from robocal.sync.joints import JointLog, interpolate_joints, joint_log
from robocal.sync.samples import PlaneSamples, read_plane_track

__all__ = [
    "JointLog",
    "PlaneSamples",
    "SyncMode",
    "SyncResult",
    "interpolate_joints",
    "joint_log",
    "read_plane_track",
    "synchronise",
]
