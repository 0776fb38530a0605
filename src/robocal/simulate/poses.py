"""Closed-form IRB 120 joint trajectories used by tests, benchmarks and studies.

Smooth, analytic paths — no planner involved — so tests of identification and excitation do
not depend on the IK and path planner of :mod:`robocal.plan`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["irb120_plane_joints", "irb120_validation_joints"]


def irb120_plane_joints(plane: str, n: int, *, phase: float = 0.0) -> NDArray[np.float64]:
    """A smooth IRB 120 trajectory in the XZ (y = 0) or YZ (x = 0) plane, constant orientation.

    With q4 = q6 = 0 the axes of joints 2, 3 and 5 are parallel, so the tool stays in the
    vertical plane of joint 1 and keeps its orientation when q5 = −(q2 + q3) (the tool
    horizontal, as at HOME). q1 = 0 gives the XZ plane, q1 = 90° the YZ plane.

    Parameters
    ----------
    plane : {"xz", "yz"}
    n : int
        Number of poses.
    phase : float
        Phase shift (radians) to make a different trajectory of the same family.

    Returns
    -------
    ndarray of shape (n, 6)
        Radians.
    """
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    q = np.zeros((n, 6))
    q[:, 0] = 0.0 if plane == "xz" else np.pi / 2
    q[:, 1] = np.radians(5.0 + 30.0 * np.sin(s + phase))
    q[:, 2] = np.radians(-20.0 + 28.0 * np.sin(2.0 * s + 0.7 + phase))
    q[:, 4] = -(q[:, 1] + q[:, 2])
    return q


def irb120_validation_joints(n: int) -> NDArray[np.float64]:
    """A 3-D validation trajectory that moves every joint (the role of the paper's Fig. 10).

    Returns
    -------
    ndarray of shape (n, 6)
        Radians.
    """
    s = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    mid = np.radians([0.0, 10.0, -15.0, 0.0, 30.0, 0.0])
    amp = np.radians([40.0, 25.0, 25.0, 60.0, 40.0, 90.0])
    freq = np.array([1.0, 2.0, 3.0, 1.0, 2.0, 1.0])
    phase = np.array([0.0, 0.4, 1.1, 2.0, 0.3, 1.5])
    return mid + amp * np.sin(freq * s[:, None] + phase)
