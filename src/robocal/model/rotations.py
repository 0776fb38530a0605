"""Fixed-axis roll–pitch–yaw angles ↔ rotation matrices, and rotations about an axis: the one
implementation.

Roll, pitch and yaw are rotations about the *fixed* x, y and z axes, applied in that order, so
``R = Rz(yaw) · Ry(pitch) · Rx(roll)`` — the convention of URDF ``<origin rpy>`` and of the
robot YAML ``base.rpy``. Angles in radians.

Examples
--------
>>> import numpy as np
>>> r = rpy_matrix(0.3, -0.2, 1.1)
>>> np.allclose(matrix_rpy(r), (0.3, -0.2, 1.1))
True
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["axis_rotations", "matrix_rpy", "rpy_matrix"]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """Fixed-axis roll–pitch–yaw rotation ``Rz(yaw) · Ry(pitch) · Rx(roll)``.

    Parameters
    ----------
    roll, pitch, yaw : float
        Rotations about the fixed x, y and z axes, applied in that order — radians.

    Returns
    -------
    ndarray of shape (3, 3)
        The rotation matrix (orthonormal, determinant +1).

    See Also
    --------
    matrix_rpy : the inverse.
    """
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(rotation: ArrayLike) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_matrix`: the fixed-axis roll, pitch and yaw of a rotation.

    Roll is read first, from the last row; pitch and yaw then from ``R · Rx(roll)ᵀ``
    ``= Rz(yaw) · Ry(pitch)``, so the three angles reproduce the matrix to rounding everywhere,
    also near pitch = ±π/2. At gimbal lock (pitch = ±π/2, where only yaw ∓ roll is defined),
    when ``R[2, 1]`` and ``R[2, 2]`` are exactly 0, roll is 0 and yaw carries the rotation.

    Parameters
    ----------
    rotation : array_like of shape (3, 3)
        A rotation matrix.

    Returns
    -------
    roll, pitch, yaw : float
        Radians; roll and yaw in [−π, π], pitch in [−π/2, π/2].

    See Also
    --------
    rpy_matrix : the forward map.
    """
    m = np.asarray(rotation, dtype=np.float64)
    roll = math.atan2(m[2, 1], m[2, 2])
    cr, sr = math.cos(roll), math.sin(roll)
    pitch = math.atan2(-m[2, 0], sr * m[2, 1] + cr * m[2, 2])
    yaw = math.atan2(sr * m[0, 2] - cr * m[0, 1], cr * m[1, 1] - sr * m[1, 2])
    return roll, pitch, yaw


def axis_rotations(axis: ArrayLike, angle: ArrayLike) -> NDArray[np.float64]:
    """Rotations about one unit axis by many angles (Rodrigues' formula).

    Parameters
    ----------
    axis : array_like of shape (3,)
        Unit rotation axis.
    angle : array_like of shape (n,)
        Angles — radians (right-handed about ``axis``).

    Returns
    -------
    ndarray of shape (n, 3, 3)

    Examples
    --------
    >>> np.round(axis_rotations([0.0, 0.0, 1.0], [np.pi / 2])[0] @ [1.0, 0.0, 0.0], 12)
    array([0., 1., 0.])
    """
    x, y, z = np.asarray(axis, dtype=np.float64)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    a = np.asarray(angle, dtype=np.float64).reshape(-1)[:, None, None]
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)
