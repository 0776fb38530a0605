"""Nominal and start values of the nonlinear identification's parameters.

The nominal robot gives the robot parameters; linear fits at the nominal give the free plane
registrations (:func:`~robocal.identify.registration.fit_similarity`), the pivot and offset of
distance measurements (:func:`pivot_start`) and every contact surface
(:func:`contact_plane_start`), which is also the surfaces' nominal.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError
from robocal.identify.parameters import (
    DISTANCE_NAMES,
    SURFACE_FIELDS,
    parse_registration_name,
    parse_surface_name,
)
from robocal.identify.registration import PlaneRegistration, fit_similarity
from robocal.identify.residual_model import MeasurementData, ResidualModel
from robocal.model.chain import BASE_ROTATION_NAMES, SerialChain
from robocal.model.kinematics import walk_chain
from robocal.observations import Observations, PlaneContactObservations

__all__ = ["contact_plane_start", "nominal_values", "pivot_start", "start_values"]

Array = NDArray[np.float64]
#: Smallest accepted ratio of the second to the first singular value of a surface's centred
#: contact points (below it the points lie on a line and span no plane).
_MIN_SURFACE_SPREAD = 1e-6


def contact_plane_start(
    tcp: Array, data: MeasurementData, contacts: PlaneContactObservations | None
) -> tuple[dict[str, int], dict[str, tuple[float, float, float]]]:
    """The plane through each surface's tool points (SVD of the centred points): the
    nominal and start value of its ``surface_*`` parameters.

    Parameters
    ----------
    tcp : ndarray of shape (n_surf, 3)
        Tool points of the plane-contact rows at the nominal robot — mm.
    data : MeasurementData
        Its ``surfaces`` give each surface's rows.
    contacts : PlaneContactObservations or None
        For the source named in errors.

    Returns
    -------
    axes : dict of str to int
        Reference axis of each surface: the base axis closest to its normal.
    angles : dict of str to (a, b, d)
        Tilt angles (rad) and offset (mm) of the fitted plane.

    Raises
    ------
    InputError
        A surface with fewer than three contact rows, or whose points lie on a line.
    """
    axes, angles = {}, {}
    source = contacts.source if contacts is not None else None
    for label, rows in data.surfaces.items():
        pts = tcp[rows]
        centre = pts.mean(axis=0)
        s, vt = (np.zeros(3), np.eye(3))
        if rows.size >= 3:
            _, s, vt = np.linalg.svd(pts - centre, full_matrices=False)
        if rows.size < 3 or not s[1] > _MIN_SURFACE_SPREAD * max(float(s[0]), 1.0):
            raise InputError(
                f"surface '{label}': expected at least 3 contact points spanning a plane, got "
                f"{rows.size} point{'s' if rows.size != 1 else ''}"
                + (" on a line" if rows.size >= 3 else ""),
                source=source,
                column="surface",
            )
        normal = vt[2]
        k = int(np.argmax(np.abs(normal)))
        normal = normal if normal[k] > 0 else -normal
        i, j = (k + 1) % 3, (k + 2) % 3
        a = float(np.arcsin(np.clip(-normal[j], -1.0, 1.0)))
        b = float(np.arctan2(normal[i], normal[k]))
        axes[label] = k
        angles[label] = (a, b, float(normal @ centre))
    return axes, angles


def pivot_start(p: Array, distance: Array) -> tuple[Array, float]:
    """Linear start of a pivot and distance offset: ``‖p‖² − d² = 2 p·c − 2 d o + (o² − ‖c‖²)``.

    Parameters
    ----------
    p : ndarray of shape (n, 3)
        Tool points — mm.
    distance : ndarray of shape (n,)
        Measured distances — mm.

    Returns
    -------
    centre : ndarray of shape (3,)
        mm.
    offset : float
        mm.
    """
    a = np.column_stack([2 * p, -2 * distance, np.ones_like(distance)])
    b = np.sum(p**2, axis=1) - distance**2
    sol = np.linalg.lstsq(a, b, rcond=None)[0]
    return sol[:3], float(sol[3])


def nominal_values(
    chain: SerialChain,
    names: tuple[str, ...],
    registration: Mapping[str, PlaneRegistration],
    surfaces: Mapping[str, tuple[float, float, float]] | None = None,
) -> Array:
    """The nominal value of every parameter of ``names`` — API units (mm, radians).

    Robot parameters: the chain's; registrations: ``registration`` (identity where absent);
    pivot, offset and base rotation corrections: 0; contact surfaces: ``surfaces``.

    Parameters
    ----------
    chain : SerialChain
    names : tuple of str
    registration : mapping of str to PlaneRegistration
    surfaces : mapping of str to (a, b, d), optional
        Tilt angles (rad) and offset (mm) of each contact surface
        (:func:`contact_plane_start`); required when ``names`` holds ``surface_*``.

    Returns
    -------
    ndarray of shape (n_names,)
    """
    out = np.zeros(len(names))
    for k, name in enumerate(names):
        reg = parse_registration_name(name)
        surf = parse_surface_name(name)
        if surf is not None:
            out[k] = (surfaces or {})[surf[0]][SURFACE_FIELDS.index(surf[1])]
        elif reg is not None:
            out[k] = registration.get(reg[0], PlaneRegistration()).get(reg[1])
        elif name in DISTANCE_NAMES or name in BASE_ROTATION_NAMES:
            out[k] = 0.0
        else:
            out[k] = chain.get(name)
    return out


def start_values(model: ResidualModel, nominal: Array, pos: Observations | None) -> Array:
    """The solver's start: nominal, with a linear start for free registrations and the pivot.

    Parameters
    ----------
    model : ResidualModel
    nominal : ndarray of shape (n_names,)
        From :func:`nominal_values`.
    pos : Observations or None
        The position rows of the model's data.

    Returns
    -------
    ndarray of shape (n_names,)
        API units.
    """
    start = nominal.copy()
    tcp = None
    data = model.data
    if data.q.shape[0]:
        tcp = walk_chain(model.chain, data.q, record=False).tcp.T
    if tcp is None:
        return start
    if pos is not None:
        for label, (rows, axes) in data.planes.items():
            free = [f for f in ("rot", "u", "v", "scale") if f"plane_{label}_{f}" in model.col]
            if not free:
                continue
            given = model.registration.get(label, PlaneRegistration())
            fit = fit_similarity(tcp[rows], data.target[rows], axes, with_scale="scale" in free)
            # a rotation/scale held fixed keeps its given value; the offsets follow the fit
            for f in free:
                start[model.col[f"plane_{label}_{f}"]] = fit.get(f)
            if "rot" not in free and "scale" not in free:
                moved = tcp[rows].copy()
                i, j = axes
                c, s, k = np.cos(given.rot), np.sin(given.rot), given.scale
                moved_i = k * (c * moved[:, i] - s * moved[:, j])
                moved_j = k * (s * moved[:, i] + c * moved[:, j])
                if "u" in free:
                    start[model.col[f"plane_{label}_u"]] = np.nanmean(
                        data.target[rows, i] - moved_i
                    )
                if "v" in free:
                    start[model.col[f"plane_{label}_v"]] = np.nanmean(
                        data.target[rows, j] - moved_j
                    )
    if data.distance.size:
        centre, offset = pivot_start(tcp[data.n_pos :], data.distance)
        for k, name in enumerate(DISTANCE_NAMES[:3]):
            start[model.col[name]] = centre[k]
        start[model.col["distance_offset"]] = offset
    return start
