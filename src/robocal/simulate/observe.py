"""Simulated measurements: the true robot's tool positions, seen through a plane, with noise."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from robocal.errors import InputError
from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.observations import PLANES, Observations

__all__ = ["simulate_observations"]


def simulate_observations(
    true_robot: SerialChain,
    q: ArrayLike,
    plane: str,
    noise: float,
    rng: np.random.Generator,
    *,
    t: ArrayLike | None = None,
    with_sigma: bool = False,
    outlier_fraction: float = 0.0,
    outlier_scale: float = 5.0,
    source: str = "<simulated>",
) -> Observations:
    """What a measurement of the true robot at joint angles ``q`` would give.

    Parameters
    ----------
    true_robot : SerialChain
        The robot as built (nominal plus errors).
    q : array_like of shape (n_poses, n_joints)
        Commanded joint angles — radians.
    plane : {"xz", "yz", "3d"}
        Which coordinates are measured.
    noise : float
        Standard deviation of the Gaussian noise on each measured coordinate — mm.
    rng : numpy.random.Generator
    t : array_like of shape (n_poses,), optional
        Time of each pose — s.
    with_sigma : bool
        Record ``noise`` as each row's sigma.
    outlier_fraction : float
        Fraction of rows (chosen at random) that get an extra Gaussian error of standard
        deviation ``outlier_scale`` (mm) — a tracker that jumped to another feature.
    outlier_scale : float
        mm.
    source : str
        Name for messages.

    Returns
    -------
    Observations
    """
    if plane not in PLANES:
        raise InputError(f"unknown plane {plane!r}: expected one of {', '.join(PLANES)}")
    if not noise >= 0:
        raise InputError(f"noise must be ≥ 0 mm, got {noise}")
    if not 0.0 <= outlier_fraction <= 1.0:
        raise InputError(f"outlier fraction must be within [0, 1], got {outlier_fraction}")
    p = tcp_position(true_robot, q)
    measured = np.zeros(3, dtype=bool)
    measured[list(PLANES[plane])] = True
    p = p + rng.normal(0.0, noise, size=p.shape) if noise > 0 else p
    if outlier_fraction > 0:
        rows = rng.random(p.shape[0]) < outlier_fraction
        p[rows] += rng.normal(0.0, outlier_scale, size=(int(rows.sum()), 3))
    p[:, ~measured] = np.nan
    sigma = np.full(p.shape[0], noise) if with_sigma and noise > 0 else None
    return Observations(np.asarray(q, dtype=float), p, sigma=sigma, t=t, source=source)
