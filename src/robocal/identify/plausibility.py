"""Is the data what the robot could have produced, and is the result a robot at all?

Checks shared by every identification path (eq. (7), the nonlinear fit, cross-validation),
run before and after solving:

* :func:`check_units` — positions or distances in the wrong unit (metres for mm: the
  tool's motion 1000× smaller than the robot's), joint angles written in radians where
  degrees are expected (the nominal robot then explains the measurements far better with
  the angles read as radians).
* :func:`check_changes` — an estimate further from nominal than a robot can be built
  (:class:`~robocal.identify.identifiability.DeterminabilityRule`: ±50 mm, ±10° by default)
  is refused rather than reported: the model or the data are wrong.
* :func:`outlier_rows` — rows whose residual is many times the typical scatter, to be
  named in a warning or an error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from robocal.errors import IdentifiabilityError, InputError
from robocal.identify.identifiability import DeterminabilityRule
from robocal.identify.parameters import file_unit_factor, parameter_unit
from robocal.identify.uncertainty import robust_std
from robocal.model.chain import SerialChain
from robocal.model.kinematics import tcp_position
from robocal.observations import AXES, DistanceObservations, Observations

__all__ = ["OUTLIER_Z", "check_changes", "check_units", "describe_outliers", "outlier_rows"]

Array = NDArray[np.float64]
#: Ratio of measured to predicted motion beyond which the unit is taken to be wrong.
_UNIT_RATIO = 20.0
#: Robust z-score (residual / (1.4826 · MAD)) above which a row is an outlier.
OUTLIER_Z = 10.0


def _spread(x: Array) -> float:
    x = x[np.isfinite(x)]
    return float(np.std(x)) if x.size > 1 else 0.0


def _unit_hint(ratio: float) -> str:
    """Name the unit whose factor to mm is within 25 % of ``ratio``, if any."""
    for factor, unit in ((1000.0, "metres"), (25.4, "inches"), (10.0, "cm")):
        if abs(np.log(ratio / factor)) < np.log(1.25):
            return f" (the numbers look like {unit})"
    return ""


def _check_position_units(chain: SerialChain, obs: Observations) -> None:
    measured = np.asarray(obs.position)
    _check_angle_units(chain, obs.q, measured, obs.source)  # radians make the robot "still"
    pred = tcp_position(chain, obs.q)
    ratios = []
    for k in range(3):
        col = measured[:, k]
        if np.count_nonzero(np.isfinite(col)) < 3:
            continue
        pred_spread = _spread(pred[np.isfinite(col), k])
        meas_spread = _spread(col)
        if pred_spread > 1.0 and meas_spread > 0:
            ratios.append(pred_spread / meas_spread)
    if not ratios:
        return
    ratio = float(np.median(ratios))
    if ratio > _UNIT_RATIO or ratio < 1.0 / _UNIT_RATIO:
        axes = "".join(a for a, m in zip(AXES, obs.measured.any(axis=0), strict=True) if m)
        raise InputError(
            f"the measured positions ({axes}) move {1 / ratio:.3g} times as far as the robot "
            f"{chain.name} does at these joint angles: expected mm{_unit_hint(ratio)}",
            source=obs.source,
        )


def _check_angle_units(chain: SerialChain, q: Array, measured: Array, source: str) -> None:
    """Refuse joint angles that were written in radians: read as degrees they are tiny."""
    as_radians = np.degrees(q)  # what the file's numbers were, taken as radians
    if np.max(np.abs(as_radians)) > 2.0 * np.pi + 1e-9 or np.ptp(as_radians, axis=0).max() < 0.05:
        return
    mask = np.isfinite(measured)

    def misfit(angles: Array) -> float:
        p = tcp_position(chain, angles)
        err = np.where(mask, measured - p, 0.0)
        cols = mask.any(axis=0)
        err = err[:, cols] - np.nanmean(np.where(mask, err, np.nan)[:, cols], axis=0)
        return float(np.sqrt(np.mean(err[mask[:, cols]] ** 2)))

    read, alternative = misfit(q), misfit(as_radians)
    if alternative < 0.1 * read:
        raise InputError(
            f"the joint angles look like radians: read as degrees the robot misses the "
            f"measured positions by {read:.3g} mm RMS, read as radians by {alternative:.3g} mm. "
            "Expected degrees: multiply the q columns by 180/π",
            source=source,
        )


def _check_distance_units(chain: SerialChain, obs: DistanceObservations) -> None:
    pred = tcp_position(chain, obs.q)
    extent = float(np.linalg.norm(np.ptp(pred, axis=0)))
    reach = float(np.max(np.linalg.norm(pred, axis=1)))
    d = np.asarray(obs.distance)
    if extent < 1.0 or not np.all(np.isfinite(d)):
        return
    if np.ptp(d) < extent / 1000.0 * 5 and np.median(np.abs(d)) < reach / _UNIT_RATIO:
        raise InputError(
            f"the distances (median {np.median(d):.3g}, range {np.ptp(d):.3g}) are far too "
            f"small for a tool that moves over {extent:.0f} mm: expected mm"
            f"{_unit_hint(reach / max(float(np.median(np.abs(d))), 1e-12))}",
            source=obs.source,
        )


def check_units(
    chain: SerialChain,
    positions: Observations | None,
    distances: DistanceObservations | None = None,
) -> None:
    """Refuse measurements in the wrong unit for ``chain``.

    Parameters
    ----------
    chain : SerialChain
        The nominal robot the data claim to come from.
    positions : Observations or None
        Positions (any subset of x, y, z) — mm; compared by their spread with the nominal
        robot's tool motion at the same joint angles (so plane offsets do not matter).
    distances : DistanceObservations or None
        Distances — mm.

    Raises
    ------
    InputError
        Positions moving ≥ 20× more or less than the robot's tool, distances ~1000× too
        small, or joint angles that fit the measurements 10× better read as radians.
    """
    if positions is not None:
        _check_position_units(chain, positions)
    if distances is not None:
        _check_distance_units(chain, distances)


def outlier_rows(residual: Array, row: NDArray[np.intp], *, z: float = OUTLIER_Z) -> NDArray:
    """Data rows whose largest weighted residual exceeds ``z`` robust standard deviations.

    Parameters
    ----------
    residual : ndarray of shape (n_equations,)
        Weighted residuals.
    row : ndarray of int, shape (n_equations,)
        Data row of each equation.
    z : float
        Threshold in units of the robust scatter ``1.4826 · MAD``.

    Returns
    -------
    ndarray of int
        0-based rows, worst first.

    Examples
    --------
    >>> r = np.r_[np.random.default_rng(0).normal(size=99), 50.0]
    >>> outlier_rows(r, np.arange(100)).tolist()
    [99]
    """
    scale = robust_std(residual)
    if not scale > 0:
        return np.zeros(0, dtype=np.intp)
    score = np.abs(residual - np.median(residual)) / scale
    worst = np.zeros(int(row.max(initial=-1)) + 1)
    np.maximum.at(worst, row, score)
    bad = np.flatnonzero(worst > z)
    return bad[np.argsort(-worst[bad])]


def describe_outliers(rows: NDArray, source: str = "") -> str:
    """``'3 rows (17, 4, 250) have residuals over 10 robust std'`` (1-based rows)."""
    shown = ", ".join(str(int(r) + 1) for r in rows[:5]) + (", …" if rows.size > 5 else "")
    where = f" of {source}" if source else ""
    return (
        f"{rows.size} row{'s' if rows.size != 1 else ''}{where} ({shown}) "
        f"{'have' if rows.size != 1 else 'has'} residuals over {OUTLIER_Z:g} robust std: "
        "check them, or use --loss huber"
    )


def check_changes(
    names: Sequence[str],
    value: Array,
    nominal: Array,
    n_joints: int,
    rule: DeterminabilityRule,
    *,
    hint: str = "",
) -> None:
    """Refuse estimates that moved implausibly far from nominal.

    Parameters
    ----------
    names : sequence of str
    value, nominal : ndarray of shape (n_params,)
        Estimate and nominal — API units (mm, radians).
    n_joints : int
    rule : DeterminabilityRule
    hint : str
        Appended to the message (e.g. named outlier rows).

    Raises
    ------
    IdentifiabilityError
        Naming every implausible parameter, its estimate and the bound.
    """
    bounds = rule.change_bounds(names, n_joints)
    change = np.abs(np.asarray(value) - np.asarray(nominal))
    bad = np.flatnonzero(~(change <= bounds))  # NaN counts as implausible
    if not bad.size:
        return
    parts = []
    for k in bad:
        name = names[k]
        f = file_unit_factor(name, n_joints)
        unit = " mm" if parameter_unit(name, n_joints) == "mm" else "°"
        parts.append(
            f"{name} = {value[k] * f:.4g}{unit} (nominal {nominal[k] * f:.4g}{unit}, "
            f"plausible ±{bounds[k] * f:.3g}{unit})"
        )
    raise IdentifiabilityError(
        "implausible estimate, not reported: " + "; ".join(parts) + ". The model cannot "
        "explain these measurements with plausible parameters: check the units, the robot "
        "(--robot) and the observations, or identify more parameters (--params all)"
        + (f"; {hint}" if hint else ""),
        [{names[k]: 1.0} for k in bad],
    )
