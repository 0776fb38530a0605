"""Figures of a calibration report, as PNG bytes (matplotlib, Agg canvas, no global state).

Every function takes plain arrays (mm, px, s) and returns the encoded PNG, so reports can be
built from any stage's output and the figures can be tested without a display.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure as MplFigure
from numpy.typing import ArrayLike

__all__ = [
    "plot_error_histogram",
    "plot_frame_overlay",
    "plot_parameter_errors",
    "plot_paths",
    "plot_reprojection",
    "plot_residuals",
]

_COLORS = {"measured": "#1f77b4", "nominal": "#d62728", "calibrated": "#2ca02c"}
_STATUS_COLORS = {"ok": "#2ca02c", "manual": "#1f77b4", "uncertain": "#f0b429", "lost": "#d62728"}


def _png(fig: MplFigure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    return buf.getvalue()


def plot_paths(
    measured: ArrayLike,
    nominal: ArrayLike,
    calibrated: ArrayLike,
    axis_names: Sequence[str],
    title: str,
) -> bytes:
    """Measured vs nominal vs calibrated tool path in a plane, with the errors magnified.

    Parameters
    ----------
    measured, nominal, calibrated : array_like of shape (n_points, 2)
        Positions — mm, on the two axes named by ``axis_names``.
    axis_names : sequence of two str
        E.g. ``("x", "z")``.
    title : str
        Title of the path panel.

    Returns
    -------
    bytes
        The figure encoded as PNG (the path beside the error magnitude along it, mm).
    """
    m, n, c = (np.asarray(a, dtype=float) for a in (measured, nominal, calibrated))
    fig = MplFigure(figsize=(9.6, 4.2))
    ax0, ax1 = fig.subplots(1, 2)
    ax0.plot(m[:, 0], m[:, 1], ".", ms=2.5, color=_COLORS["measured"], label="measured")
    ax0.plot(n[:, 0], n[:, 1], "-", lw=0.8, color=_COLORS["nominal"], label="nominal model")
    ax0.plot(c[:, 0], c[:, 1], "-", lw=0.8, color=_COLORS["calibrated"], label="calibrated")
    ax0.set_aspect("equal", adjustable="datalim")
    ax0.set_xlabel(f"{axis_names[0]} (mm)")
    ax0.set_ylabel(f"{axis_names[1]} (mm)")
    ax0.set_title(title, fontsize=10)
    ax0.legend(fontsize=8, loc="best")
    en = np.linalg.norm(n - m, axis=1)
    ec = np.linalg.norm(c - m, axis=1)
    idx = np.arange(len(m))
    ax1.plot(idx, en, lw=0.8, color=_COLORS["nominal"], label=f"nominal (RMS {_rms(en):.3f})")
    ax1.plot(idx, ec, lw=0.8, color=_COLORS["calibrated"], label=f"calibrated (RMS {_rms(ec):.3f})")
    ax1.set_xlabel("sample")
    ax1.set_ylabel("|model − measured| (mm)")
    ax1.set_title("in-plane error along the path", fontsize=10)
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    return _png(fig)


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2))) if e.size else float("nan")


def plot_residuals(
    t: ArrayLike,
    before: ArrayLike,
    after: ArrayLike,
    axis_names: Sequence[str],
    title: str,
) -> bytes:
    """Residuals per axis before (nominal) and after calibration.

    Parameters
    ----------
    t : array_like of shape (n_points,)
        Time — s (or sample index).
    before, after : array_like of shape (n_points, n_axes)
        Model minus measured — mm; NaN where an axis is not measured.
    axis_names : sequence of str, length n_axes
        Name of each axis (``"x"``, ...), for the panel labels.
    title : str
        Title of the top panel.

    Returns
    -------
    bytes
        The figure encoded as PNG (one panel per axis, mm against s).
    """
    t = np.asarray(t, dtype=float)
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    k = b.shape[1]
    fig = MplFigure(figsize=(9.6, 1.9 * k + 0.6))
    axes = np.atleast_1d(fig.subplots(k, 1, sharex=True))
    for i, ax in enumerate(axes):
        ax.plot(t, b[:, i], lw=0.7, color=_COLORS["nominal"], label="nominal")
        ax.plot(t, a[:, i], lw=0.7, color=_COLORS["calibrated"], label="calibrated")
        ax.axhline(0.0, color="#888", lw=0.5)
        ax.set_ylabel(f"e{axis_names[i]} (mm)")
        ax.grid(alpha=0.3)
    axes[0].set_title(title, fontsize=10)
    axes[0].legend(fontsize=8, ncol=2, loc="upper right")
    axes[-1].set_xlabel("t (s)")
    return _png(fig)


def plot_error_histogram(before: ArrayLike, after: ArrayLike, title: str) -> bytes:
    """Histograms of the position error magnitude before and after calibration.

    Parameters
    ----------
    before, after : array_like of shape (n_points,)
        Error magnitudes — mm; non-finite values are left out.
    title : str
        Figure title.

    Returns
    -------
    bytes
        The figure encoded as PNG (40 shared bins from 0 mm).
    """
    b, a = np.asarray(before, dtype=float), np.asarray(after, dtype=float)
    b, a = b[np.isfinite(b)], a[np.isfinite(a)]
    fig = MplFigure(figsize=(6.4, 3.4))
    ax = fig.subplots()
    hi = max(float(np.max(b)) if b.size else 1.0, float(np.max(a)) if a.size else 1.0)
    bins = np.linspace(0.0, hi * 1.02 + 1e-12, 40)
    ax.hist(
        b,
        bins=bins,
        alpha=0.6,
        color=_COLORS["nominal"],
        label=f"nominal (mean {np.mean(b):.3f} mm)",
    )
    ax.hist(
        a,
        bins=bins,
        alpha=0.7,
        color=_COLORS["calibrated"],
        label=f"calibrated (mean {np.mean(a):.3f} mm)",
    )
    ax.set_xlabel("position error (mm)")
    ax.set_ylabel("poses")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _png(fig)


def plot_frame_overlay(
    gray: ArrayLike,
    tracks: Mapping[str, tuple[ArrayLike, Sequence[str]]],
    points: Mapping[str, ArrayLike],
    title: str,
) -> bytes:
    """A video frame with tracks (coloured by status) and calibration points drawn over it.

    Parameters
    ----------
    gray : array_like of shape (height, width)
        The frame (grey levels).
    tracks : mapping of name → (uv, status)
        ``uv`` of shape (n_frames, 2) px (NaN when lost) and one status per frame.
    points : mapping of label → array_like of shape (2,)
        Calibration points (stick ends, origin, reference markers) — px.
    title : str
        Figure title.

    Returns
    -------
    bytes
        The figure encoded as PNG (the frame at its pixel aspect, axes in px).
    """
    img = np.asarray(gray)
    h, w = img.shape[:2]
    fig = MplFigure(figsize=(9.6, 9.6 * h / w + 0.4))
    ax = fig.subplots()
    ax.imshow(img, cmap="gray", vmin=0, vmax=255, interpolation="nearest")
    for name, (uv, status) in tracks.items():
        uv = np.asarray(uv, dtype=float)
        ax.plot(uv[:, 0], uv[:, 1], "-", lw=0.6, color="#ffffff", alpha=0.6)
        st = np.asarray(status)
        for s, color in _STATUS_COLORS.items():
            sel = st == s
            if np.any(sel) and s != "lost":
                ax.plot(
                    uv[sel, 0],
                    uv[sel, 1],
                    ".",
                    ms=2,
                    color=color,
                    label=f"{name}: {s} ({int(sel.sum())})",
                )
    for label, p in points.items():
        u, v = np.asarray(p, dtype=float)
        ax.plot(u, v, "+", ms=12, mew=1.5, color="#00e5ff")
        ax.annotate(
            label, (u, v), xytext=(6, -6), textcoords="offset points", fontsize=8, color="#00e5ff"
        )
    ax.set_xlim(-0.5, w - 0.5)
    ax.set_ylim(h - 0.5, -0.5)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    if tracks:
        ax.legend(fontsize=7, loc="lower right")
    return _png(fig)


def plot_parameter_errors(
    names: Sequence[str],
    errors: Mapping[str, ArrayLike],
    std: ArrayLike | None,
    title: str,
) -> bytes:
    """Grouped bars of parameter errors (identified − true) per method, with ±2 std.

    Parameters
    ----------
    names : sequence of str, length n_params
    errors : mapping of method label → array_like of shape (n_params,)
        mm (or deg).
    std : array_like of shape (n_params,), optional
        Reported std of the first method, drawn as ±2σ whiskers — mm (or deg).
    title : str
        Figure title.

    Returns
    -------
    bytes
        The figure encoded as PNG (one bar group per parameter).
    """
    fig = MplFigure(figsize=(7.2, 3.4))
    ax = fig.subplots()
    x = np.arange(len(names))
    width = 0.8 / max(len(errors), 1)
    for i, (label, e) in enumerate(errors.items()):
        yerr = 2.0 * np.asarray(std, dtype=float) if (std is not None and i == 0) else None
        ax.bar(
            x + (i - (len(errors) - 1) / 2) * width,
            np.asarray(e, dtype=float),
            width,
            yerr=yerr,
            capsize=3,
            label=label,
        )
    ax.axhline(0.0, color="#555", lw=0.6)
    ax.set_xticks(x, list(names))
    ax.set_ylabel("identified − true (mm)")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    return _png(fig)


def plot_reprojection(
    uv: ArrayLike, residual: ArrayLike, image_size: tuple[int, int] | None, title: str
) -> bytes:
    """Reprojection residuals over the image and their distribution.

    Parameters
    ----------
    uv : array_like of shape (n, 2)
        Tracked pixels — px.
    residual : array_like of shape (n, 2)
        Tracked minus predicted — px.
    image_size : (int, int) or None
        Width and height — px (the frame drawn); the samples' extent when None.
    title : str

    Returns
    -------
    bytes
        PNG: residual vectors (magnified) at the samples, and a histogram of |residual|.
    """
    uv, r = np.asarray(uv, dtype=float), np.asarray(residual, dtype=float)
    mag = np.hypot(r[:, 0], r[:, 1])
    fig = MplFigure(figsize=(9.6, 3.6))
    ax, hx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [2.4, 1]})
    w, h = image_size if image_size is not None else (uv[:, 0].max(), uv[:, 1].max())
    typical = float(np.percentile(mag, 90)) if len(mag) else 1.0
    gain = 0.04 * max(w, h) / max(typical, 1e-9)
    ax.quiver(
        uv[:, 0],
        uv[:, 1],
        gain * r[:, 0],
        -gain * r[:, 1],
        mag,
        angles="xy",
        scale_units="xy",
        scale=1.0,
        width=0.002,
        cmap="viridis",
    )
    ax.set_xlim(0, w)
    ax.set_ylim(h, 0)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.set_title(f"{title}: residuals ×{gain:.0f}", fontsize=10)
    hx.hist(mag, bins=30, color="#1f77b4")
    hx.set_xlabel("|residual| (px)")
    hx.set_ylabel("samples")
    rms = float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) if len(r) else float("nan")
    hx.set_title(f"RMS |residual| {rms:.3f} px", fontsize=10)
    return _png(fig)
