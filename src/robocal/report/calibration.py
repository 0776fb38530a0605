"""The sections of a calibration report, built from a :class:`~robocal.pipeline.CalibrationRun`.

Parameter table (nominal, identified, std — and the truth when it is known, as in the demo),
identifiability figures, per-plane synchronisation and path/residual plots, a video frame with
the track and the calibration points, validation tables and histograms, and the error budget
of the method with what this run corrected.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robocal.errors import RobocalError
from robocal.identify.parameters import file_unit_factor, is_measurement_name
from robocal.measure.plane import PlaneCalibration
from robocal.model.chain import SerialChain
from robocal.observations import AXES, Observations
from robocal.pipeline import CalibrationRun, PlaneRun
from robocal.report.camera import camera_section
from robocal.report.document import Figure, Report, Section, TableBlock, Text
from robocal.report.plots import (
    plot_error_histogram,
    plot_frame_overlay,
    plot_paths,
    plot_residuals,
)
from robocal.validate import prediction_errors
from robocal.video.decode import iter_frames
from robocal.video.tracks import read_track_csv

__all__ = ["calibration_report", "calibration_sections", "metrics_table", "parameter_table"]


def _f(v: float | None, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}f}"


def parameter_table(
    run: CalibrationRun, truth: SerialChain | None = None, caption: str = ""
) -> TableBlock:
    """Nominal, identified, difference, std (and true, error) per parameter, mm / degrees.

    ``std`` is the honest one (:meth:`~robocal.identify.result.IdentificationResult.std_note`);
    when it includes the misfit, the noise-only std is shown beside it.

    Parameters
    ----------
    run : CalibrationRun
        Supplies the identification result.
    truth : SerialChain, optional
        The true robot (known in the demo): adds ``true``, ``error`` (mm or degrees) and
        ``|error|/std`` columns.
    caption : str
        Table caption; default ``"identified parameters (mm, degrees)"``.

    Returns
    -------
    TableBlock
        One row per identified parameter, values in file units (mm, degrees), 4 decimals.
    """
    res = run.result
    n = res.robot.n_joints
    noise = res.std_sigma is not None and res.std_from == "misfit"
    header = ["parameter", "nominal", "identified", "difference", "std"]
    header += ["std (noise only)"] if noise else []
    if truth is not None:
        header += ["true", "error", "|error|/std"]
    rows = []
    for r in res.file_units():
        row = [
            r["name"],
            _f(r["nominal"]),
            _f(r["value"]),
            f"{r['value'] - r['nominal']:+.4f}",
            _f(r["std"]),
        ]
        if noise:
            row.append(_f(r["std_sigma"]))
        if truth is not None and is_measurement_name(r["name"]):
            row += ["—", "—", "—"]  # a camera or plane nuisance: no true robot value
        elif truth is not None:
            t = truth.get(r["name"]) * file_unit_factor(r["name"], n)
            err = r["value"] - t
            row += [_f(t), f"{err:+.4f}", f"{abs(err) / r['std']:.2f}" if r["std"] > 0 else "—"]
        rows.append(row)
    return TableBlock(header, rows, caption=caption or "identified parameters (mm, degrees)")


def metrics_table(validation: dict[str, Any], caption: str) -> TableBlock:
    """VALIDATION.json as a table: one row per metric, nominal and calibrated columns.

    Parameters
    ----------
    validation : dict
        ``{"nominal": METRICS, "calibrated": METRICS or None}`` (see
        :func:`robocal.validate.compare_models`); lengths mm.
    caption : str
        Table caption.

    Returns
    -------
    TableBlock
        Rows RMS, mean and max |error| per measured axis, mean and max 3-D error (mm) and
        relative error (%); a ``calibrated`` column only when that model was scored.
    """
    models = [k for k in ("nominal", "calibrated") if validation.get(k) is not None]
    first = validation["nominal"]
    rows = [["RMS (mm)", *(_f(validation[m]["rms"]) for m in models)]]
    for axis in first["mean_abs"]:
        rows.append(
            [f"mean |e{axis}| (mm)", *(_f(validation[m]["mean_abs"][axis]) for m in models)]
        )
        rows.append([f"max |e{axis}| (mm)", *(_f(validation[m]["max_abs"][axis]) for m in models)])
    rows.append(["mean 3-D error (mm)", *(_f(validation[m]["mean_3d"]) for m in models)])
    rows.append(["max 3-D error (mm)", *(_f(validation[m]["max_3d"]) for m in models)])
    rows.append(
        ["relative error (%)", *(_f(validation[m]["relative_error_percent"]) for m in models)]
    )
    return TableBlock(["metric", *models], rows, caption=caption)


def _calibration_points(cal: PlaneCalibration) -> dict[str, NDArray[np.float64]]:
    """Pixels of a calibration's stick ends, axes points and reference or check points."""
    pts: dict[str, NDArray[np.float64]] = {}
    stick = cal.stick or {}
    for k in ("a", "b"):
        if k in stick:
            pts[f"stick {k}"] = np.asarray(stick[k], dtype=float)
    axes = cal.axes or {}
    if "origin" in axes:
        pts["origin"] = np.asarray(axes["origin"], dtype=float)
    if "axis_point" in axes:
        pts["axis point"] = np.asarray(axes["axis_point"], dtype=float)
    for name, px in zip(cal.point_names, cal.points_px, strict=False):
        pts[str(name)] = np.asarray(px, dtype=float)
    return pts


def _first_frame(plane: PlaneRun) -> NDArray[np.uint8] | None:
    if plane.video is None:
        return None
    try:
        return next(iter_frames(plane.video, 0, 1)).gray
    except (RobocalError, StopIteration):
        return None


def _plane_errors(
    nominal: SerialChain, calibrated: SerialChain, obs: Observations
) -> tuple[NDArray, NDArray, list[int]]:
    cols = [i for i in range(3) if np.all(obs.measured[:, i])]
    en = prediction_errors(nominal, obs)[:, cols]
    ec = prediction_errors(calibrated, obs)[:, cols]
    return en, ec, cols


def _plane_section(run: CalibrationRun, plane: PlaneRun, name_prefix: str) -> Section:
    chain = run.project.robot
    obs = plane.observations
    en, ec, cols = _plane_errors(chain, run.result.robot, obs)
    axes = tuple(AXES[i] for i in cols)
    meas = obs.position[:, cols]
    sec = Section(f"plane {plane.name} ({plane.plane})")
    s = plane.sync
    sec.add(
        TableBlock(
            ["synchronisation", "value"],
            [
                ["time offset (s)", f"{s['offset_s']:.5f} ± {s['offset_std_s']:.5f}"],
                ["clock rate", f"{s['rate']:.6f}"],
                ["residual RMS after alignment (mm)", f"{s['residual_rms_mm']:.4f}"],
                ["frames used / in track", f"{s['n_used']} / {s['n_frames']}"],
                ["frames outside the joint log (dropped)", str(s["n_outside"])],
                ["mode", str(s["mode"])],
            ],
            caption="video ↔ joint log",
            numeric=False,
        )
    )
    desc = plane.calibration.describe()
    rows = [
        [k, str(v if not isinstance(v, float) else f"{v:.6g}")]
        for k, v in desc.items()
        if not isinstance(v, (list, dict))
    ]
    sec.add(TableBlock(["plane calibration", "value"], rows, caption="pixels → mm", numeric=False))
    t = obs.t if obs.t is not None else np.arange(obs.n_rows, dtype=float)
    sec.add(
        Figure(
            plot_paths(meas, meas + en, meas + ec, axes, f"{plane.name}: tool path"),
            "Measured path with the nominal and calibrated models' predictions at the "
            "same joint angles; right: the in-plane error along the path.",
            f"{name_prefix}{plane.name}-path.png",
        )
    )
    sec.add(
        Figure(
            plot_residuals(t, en, ec, axes, f"{plane.name}: residuals per axis"),
            "Model minus measurement on each measured axis, before and after.",
            f"{name_prefix}{plane.name}-residuals.png",
        )
    )
    frame = _first_frame(plane)
    if frame is not None:
        track = read_track_csv(plane.track_csv)
        png = plot_frame_overlay(
            frame,
            {"marker": (track.uv, track.status)},
            _calibration_points(plane.calibration),
            f"{plane.name}: first frame, track and calibration points",
        )
        sec.add(
            Figure(
                png,
                "The video's first frame with the whole track (green ok, yellow "
                "uncertain) and the calibration points.",
                f"{name_prefix}{plane.name}-frame.png",
            )
        )
    return sec


def calibration_sections(
    run: CalibrationRun, truth: SerialChain | None = None, name_prefix: str = ""
) -> list[Section]:
    """The report sections of one calibration run (see the module docstring).

    Parameters
    ----------
    run : CalibrationRun
        The run to report (its identification result, planes and validation).
    truth : SerialChain, optional
        The true robot, when known (the demo): added to the parameter table.
    name_prefix : str
        Prefix of the figure file names, so several runs can share one figure folder.

    Returns
    -------
    list of Section
        Identified parameters and conditioning, one section per plane, and the validation
        section when the run has validation data.
    """
    res = run.result
    sections = []
    head = Section("identified parameters")
    warning = ((run.validation or {}).get("verdict") or {}).get("warning")
    if warning:
        head.add(Text(warning[0].upper() + warning[1:] + ".", kind="warning"))
    head.add(parameter_table(run, truth))
    conds = [
        ["condition number (unscaled, the paper's figure)", _f(res.condition_number, 3)],
        ["condition number (scaled, decides identifiability)", _f(res.scaled_condition_number, 3)],
        [f"residual RMS ({res.residual_unit})", _f(res.rms_residual)],
        ["equations", str(res.n_equations)],
        ["uncertainty", res.std_note()],
    ]
    if res.reduced_chi2 is not None:
        conds.append(["reduced χ²", _f(res.reduced_chi2, 3)])
    exc = getattr(res, "excitation", None) or {}
    for k in ("o1", "o2", "o3", "o4", "o5"):
        if isinstance(exc.get(k), float):
            conds.append([f"{k.upper()} (scaled Jacobian)", f"{exc[k]:.4g}"])
    head.add(TableBlock(["figure", "value"], conds, caption="conditioning and fit", numeric=False))
    if res.std_from == "misfit":
        head.add(
            Text(
                f"The fit leaves more than the measurement noise ({res.std_note()}): something "
                "systematic is left (plane calibration, camera tilt, the marker leaving the plane, "
                "lens, sync, parameters not modelled). The std includes it; the noise-only std "
                "would be too small.",
                kind="note",
            )
        )
    held = res.held_note()
    if held:
        head.add(Text(held[0].upper() + held[1:] + " (std_held in result.json).", kind="note"))
    fixed = getattr(res, "fixed", ())
    if fixed:
        rows = [[f.name, f.reason] for f in fixed]
        head.add(
            TableBlock(
                ["fixed at nominal", "reason"],
                rows,
                caption="parameters the data cannot identify",
                numeric=False,
            )
        )
    corr = np.abs(res.correlation - np.eye(len(res.names)))
    if len(res.names) > 1:
        i, j = np.unravel_index(np.argmax(corr), corr.shape)
        head.add(
            Text(
                f"Largest correlation between estimates: {res.names[i]} and "
                f"{res.names[j]}, {res.correlation[i, j]:+.3f}."
            )
        )
    sections.append(head)
    sections += [_plane_section(run, p, name_prefix) for p in run.planes]
    camera = camera_section(run, name_prefix)
    if camera is not None:
        sections.append(camera)
    if run.validation is not None and run.validation_observations is not None:
        val = Section("validation on other data")
        val.add(metrics_table(run.validation, "hold-out data: nominal vs calibrated model"))
        vo = run.validation_observations
        en = prediction_errors(run.project.robot, vo)
        ec = prediction_errors(res.robot, vo)
        mag = lambda e: np.sqrt(np.nansum(e**2, axis=1))  # noqa: E731
        val.add(
            Figure(
                plot_error_histogram(mag(en), mag(ec), "validation: position error"),
                "Distribution of the position error over the validation poses.",
                f"{name_prefix}validation-histogram.png",
            )
        )
        sections.append(val)
    return sections


def calibration_report(run: CalibrationRun, truth: SerialChain | None = None) -> Report:
    """A whole report for ``robocal calibrate``.

    Parameters
    ----------
    run : CalibrationRun
        The run to report; its project supplies the title and the subtitle (robot, number of
        planes, parameters, loss).
    truth : SerialChain, optional
        The true robot, when known: added to the parameter table.

    Returns
    -------
    Report
        With the sections of :func:`calibration_sections`.
    """
    r = Report(
        run.project.data.title,
        f"robot {run.project.robot.name} · {len(run.planes)} plane(s) · parameters "
        f"{run.project.data.parameters} · loss {run.project.data.loss}",
    )
    r.sections.extend(calibration_sections(run, truth))
    return r
