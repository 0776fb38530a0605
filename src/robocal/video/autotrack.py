"""The autotracker: follow marker points through a video with sub-pixel precision.

Two modes, several points in one decoding pass (:func:`track_frames`, :func:`track_video`):

``template``
    Normalised cross-correlation (``cv2.matchTemplate``, ``TM_CCOEFF_NORMED``) of a square
    template in a small search window placed by an α–β motion predictor; the integer peak is
    refined by a 3 × 3 quadratic fit and then by Gauss–Newton registration on the frame's cubic
    B-spline interpolant (:func:`~robocal.video.subpixel.refine_translation`), which removes
    the quadratic fit's pixel-locking bias. The template evolves
    (``T ← (1 − e)·T + e·aligned patch``, outlier pixels excluded) and is tethered to the
    first one (``T ← (1 − τ)·T + τ·T₀``) so it cannot drift away.
``centroid``
    For high-contrast blob markers: threshold in the window (Otsu, or a given level; dark or
    light marker), the connected component of plausible area nearest the prediction, and its
    background-subtracted intensity-weighted centroid in a disc around it.

Every frame from a target's start frame on gets a row: ``ok`` (score ≥ ``ok_score``),
``uncertain`` (a position, but ``lost_score`` ≤ score < ``ok_score``; or a mismatch
``1 − score`` more than 5 times the running typical one and above 0.005, as when something
covers part of the marker; or the refinement did not converge) or ``lost`` (no position).
Only ``ok`` frames evolve the template. A lost target is searched for in a window that doubles on
every following frame, up to the whole frame, and re-acquired when the score reaches
``ok_score`` again. The score is the NCC between the current template (centroid mode: the first
patch) and the frame resampled at the result.

Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the top-left pixel. Times are the
frames' presentation timestamps.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError, TrackingError
from robocal.video.decode import Frame, iter_frames, probe_video
from robocal.video.subpixel import (
    SPLINE_MARGIN,
    RefineResult,
    SplineImage,
    disc_weights,
    quadratic_peak,
    refine_translation,
    spline_margin,
    weighted_ncc,
)
from robocal.video.tracks import Track

__all__ = ["TrackTarget", "track_frames", "track_video"]

TrackMode = Literal["template", "centroid"]
Polarity = Literal["auto", "dark", "light"]
ProgressCallback = Callable[[int], None]

_ALPHA, _BETA = 1.0, 0.5  # α–β predictor gains (α = 1: the measurement is precise)
_MAX_SHIFT = 2.0  # px the refinement may move away from the NCC peak
_ANOMALY = 5.0  # a frame whose 1 − score exceeds this × the typical one is uncertain …
_MISMATCH_FLOOR = 0.005  # … and exceeds this
_MISMATCH_RATE = 0.05  # update rate of the typical 1 − score (ok frames)
_MISMATCH_RATE_ANOMALY = 0.02  # … and on frames only the anomaly rule made uncertain
_NEVER_FOUND = 2  # more frames than this after the start, all lost: the target was never found
_REFINE_TOL = 0.05  # px: the error left after a Gauss–Newton step of this size is ≈ 0.001 px


@dataclass(frozen=True)
class TrackTarget:
    """One point to track.

    Attributes
    ----------
    start : tuple of float
        ``(u, v)`` of the point in the start frame — px.
    name : str
        Name of the point (``marker``, ``stick_a``, ...).
    frame : int
        Start frame (the first row of the track); earlier frames are not tracked.
    radius : float
        Template half size (``template``) or the largest blob radius (``centroid``) — px.
        Make the template a little larger than the marker.
    mode : {"template", "centroid"}
    search : float, optional
        How far from the predicted position the point is searched for — px (default
        ``max(8, radius)``). Doubled on each frame while the point is lost.
    ok_score, lost_score : float
        Score thresholds in (0, 1], ``lost_score ≤ ok_score``: ``ok`` at or above
        ``ok_score``, ``lost`` below ``lost_score``, ``uncertain`` between.
    evolve : float
        Template evolution rate ``e`` in [0, 1] (0: a fixed template).
    tether : float
        Pull ``τ`` in [0, 1] of the evolved template toward the first one on each update.
    polarity : {"auto", "dark", "light"}
        Centroid mode: a marker darker or lighter than its surroundings (``auto``: decided
        from the start frame).
    threshold : float, optional
        Centroid mode: gray level in (0, 255) that separates marker and background
        (default: Otsu's threshold in each search window).
    robust : bool
        Template mode: Tukey reweighting in the refinement (thin occluders do not pull).
    smooth : float
        Template mode: standard deviation of a Gaussian applied to frame and template before
        the refinement — px (0: none). A sharp, aliased marker edge otherwise leaves a
        position bias of a few hundredths of a pixel that depends on the sub-pixel phase;
        0.7 px removes most of it at almost no cost in noise.

    Notes
    -----
    The tracks' ``sigma`` is formal: template mode, the Gauss–Newton covariance with the
    residual variance, scaled by √(4π)·smooth for the pixel correlation the smoothing
    creates; centroid mode, pixel noise (from the background ring) propagated through the
    weighted mean. Neither knows about noise correlated by video compression, so expect the
    real scatter to be up to ~2× larger.
    """

    start: tuple[float, float]
    name: str = "marker"
    frame: int = 0
    radius: float = 10.0
    mode: TrackMode = "template"
    search: float | None = None
    ok_score: float = 0.85
    lost_score: float = 0.5
    evolve: float = 0.2
    tether: float = 0.1
    polarity: Polarity = "auto"
    threshold: float | None = None
    robust: bool = True
    smooth: float = 0.7

    def __post_init__(self) -> None:
        src = f"target '{self.name}'"
        try:
            u, v = (float(x) for x in self.start)
        except (TypeError, ValueError):
            raise InputError(
                f"expected a start point (u, v) in px, got {self.start!r}", source=src
            ) from None
        if not (math.isfinite(u) and math.isfinite(v)):
            raise InputError(f"expected a finite start point, got ({u}, {v})", source=src)
        object.__setattr__(self, "start", (u, v))
        if not self.name or any(c in self.name for c in "/\\,"):
            raise InputError(
                f"expected a non-empty name without '/', '\\' or ',', got {self.name!r}", source=src
            )
        if isinstance(self.frame, bool) or int(self.frame) != self.frame or self.frame < 0:
            raise InputError(f"expected a start frame >= 0, got {self.frame!r}", source=src)
        if self.mode not in ("template", "centroid"):
            raise InputError(
                f"expected mode 'template' or 'centroid', got {self.mode!r}", source=src
            )
        if not (math.isfinite(self.radius) and 2.0 <= self.radius <= 200.0):
            raise InputError(f"expected a radius in [2, 200] px, got {self.radius}", source=src)
        if self.search is not None and not (math.isfinite(self.search) and self.search >= 1.0):
            raise InputError(f"expected a search radius >= 1 px, got {self.search}", source=src)
        if not (0.0 < self.lost_score <= self.ok_score <= 1.0):
            raise InputError(
                f"expected 0 < lost_score <= ok_score <= 1, got lost_score "
                f"{self.lost_score}, ok_score {self.ok_score}",
                source=src,
            )
        for what, value in (("evolve", self.evolve), ("tether", self.tether)):
            if not 0.0 <= value <= 1.0:
                raise InputError(f"expected {what} in [0, 1], got {value}", source=src)
        if self.polarity not in ("auto", "dark", "light"):
            raise InputError(
                f"expected polarity 'auto', 'dark' or 'light', got {self.polarity!r}", source=src
            )
        if not (math.isfinite(self.smooth) and 0.0 <= self.smooth <= 3.0):
            raise InputError(f"expected smooth in [0, 3] px, got {self.smooth}", source=src)
        if self.threshold is not None and not 0.0 < self.threshold < 255.0:
            raise InputError(
                f"expected a threshold in (0, 255) gray levels, got {self.threshold}", source=src
            )

    @property
    def half(self) -> int:
        """Template half size — px (the template is ``2·half + 1`` px square)."""
        return max(round(self.radius), 2)

    @property
    def search_radius(self) -> float:
        """Search radius around the prediction — px."""
        return max(8.0, self.radius) if self.search is None else float(self.search)


# --------------------------------------------------------------------------- motion predictor
class _Predictor:
    """α–β filter on (u, v): position and velocity (px/s) from the last measurements."""

    def __init__(self, uv: NDArray, t: float) -> None:
        self.x = np.array(uv, dtype=float)
        self.vel = np.zeros(2)
        self.t = t
        self.dt = math.nan  # last positive frame interval — s

    def _step(self, t: float) -> float:
        dt = t - self.t
        if dt > 0.0 and math.isfinite(dt):
            return dt
        return self.dt if math.isfinite(self.dt) else 0.0

    def predict(self, t: float) -> NDArray[np.float64]:
        return self.x + self.vel * self._step(t)

    def update(self, uv: NDArray, t: float) -> None:
        dt = self._step(t)
        xp = self.x + self.vel * dt
        resid = np.asarray(uv, dtype=float) - xp
        self.x = xp + _ALPHA * resid
        if dt > 0.0:
            self.vel = self.vel + (_BETA / dt) * resid
            self.dt = t - self.t if t > self.t else self.dt
        self.t = t


# --------------------------------------------------------------------------- per-target state
@dataclass
class _Rows:
    frame: list[int]
    t: list[float]
    uv: list[tuple[float, float]]
    score: list[float]
    status: list[str]
    sigma: list[float]

    @classmethod
    def empty(cls) -> _Rows:
        return cls([], [], [], [], [], [])

    def add(
        self, frame: Frame, uv: tuple[float, float] | None, score: float, status: str, sigma: float
    ) -> None:
        self.frame.append(frame.index)
        self.t.append(float(frame.t))
        self.uv.append((math.nan, math.nan) if uv is None else uv)
        self.score.append(score)
        self.status.append(status)
        self.sigma.append(sigma)


_NAN = math.nan


class _TargetTracker:
    """Shared part of both modes: start validation, prediction, lost handling, rows."""

    def __init__(self, target: TrackTarget) -> None:
        self.target = target
        self.rows = _Rows.empty()
        self.started = False
        self.n_lost = 0
        self.predictor = _Predictor(np.zeros(2), 0.0)  # replaced in _start
        self.shape: tuple[int, int] = (0, 0)
        self.typical: float | None = None  # running mean of 1 − score over ok frames

    # ---- helpers
    def _status(self, score: float) -> str:
        """``lost`` / ``uncertain`` / ``ok`` from the score and the typical mismatch."""
        if not math.isfinite(score) or score < self.target.lost_score:
            return "lost"
        if score < self.target.ok_score:
            return "uncertain"
        if self.typical is not None and 1.0 - score > max(_MISMATCH_FLOOR, _ANOMALY * self.typical):
            return "uncertain"  # far worse than usual: a partial occlusion, a reflection, ...
        return "ok"

    def _check_start(self, frame: Frame, margin: int) -> None:
        h, w = frame.gray.shape
        u, v = self.target.start
        name = self.target.name
        if not (0.0 <= u <= w - 1 and 0.0 <= v <= h - 1):
            raise TrackingError(
                f"target '{name}': start point ({u:g}, {v:g}) px is outside the frame "
                f"({w} × {h} px, u in [0, {w - 1}], v in [0, {h - 1}]) of frame {frame.index}"
            )
        gap = min(u, v, w - 1 - u, h - 1 - v)
        if gap < margin:
            raise TrackingError(
                f"target '{name}': start point ({u:g}, {v:g}) px is {gap:.1f} px from the "
                f"border of the {w} × {h} px frame; the {self.target.mode} of radius "
                f"{self.target.radius:g} px needs at least {margin} px (use a smaller --radius)"
            )

    def _window(self, centre: NDArray, reach: float) -> tuple[int, int, int, int]:
        """Integer rectangle [x0, x1) × [y0, y1) of half size ``reach`` around ``centre``."""
        h, w = self.shape
        r = math.ceil(reach)
        if not (math.isfinite(centre[0]) and math.isfinite(centre[1])):
            return 0, 0, w, h
        # a prediction that left the image (coasting while lost) is pulled back onto it
        cu = min(max(round(float(centre[0])), 0), w - 1)
        cv = min(max(round(float(centre[1])), 0), h - 1)
        return max(cu - r, 0), max(cv - r, 0), min(cu + r + 1, w), min(cv + r + 1, h)

    def _search_reach(self) -> float:
        h, w = self.shape
        return min(self.target.search_radius * 2.0**self.n_lost, float(max(h, w)))

    # ---- driving
    def step(self, frame: Frame) -> None:
        if not self.started:
            if frame.index < self.target.frame:
                return
            if frame.index > self.target.frame:
                raise TrackingError(
                    f"target '{self.target.name}': start frame {self.target.frame} was not "
                    f"decoded (the first frame given is {frame.index})"
                )
            self.shape = frame.gray.shape
            self._start(frame)
            self.started = True
            return
        if frame.gray.shape != self.shape:
            raise TrackingError(
                f"frame {frame.index} is {frame.gray.shape[1]} × "
                f"{frame.gray.shape[0]} px, the start frame was "
                f"{self.shape[1]} × {self.shape[0]} px"
            )
        self._track(frame)

    def record(
        self, frame: Frame, uv: NDArray | None, score: float, status: str, sigma: float
    ) -> None:
        if status == "lost" or uv is None:
            self.rows.add(frame, None, score, "lost", _NAN)
            self.n_lost += 1
            return
        self.rows.add(frame, (float(uv[0]), float(uv[1])), score, status, sigma)
        self.n_lost = 0
        self.predictor.update(uv, frame.t)
        if math.isfinite(score) and score >= self.target.ok_score:
            # ok frames set the typical mismatch; frames made uncertain only by the anomaly
            # rule pull it slowly, so a lasting change of appearance is accepted after ~10
            # frames instead of leaving the track uncertain for good
            rate = _MISMATCH_RATE if status == "ok" else _MISMATCH_RATE_ANOMALY
            mismatch = 1.0 - score
            old = mismatch if self.typical is None else self.typical
            self.typical = old + rate * (mismatch - old)

    def _start(self, frame: Frame) -> None:
        raise NotImplementedError

    def _track(self, frame: Frame) -> None:
        raise NotImplementedError

    def result(self, source: str) -> Track:
        r = self.rows
        return Track(
            frame=np.asarray(r.frame, dtype=np.int64),
            t=np.asarray(r.t),
            uv=np.asarray(r.uv, dtype=float).reshape(-1, 2),
            score=np.asarray(r.score),
            status=tuple(r.status),
            sigma=np.asarray(r.sigma),
            name=self.target.name,
            source=source,
        )


_EDGE = 0.5  # px of blurred edge kept around the marker's thresholded support (weights)
_VAR_RATE = 0.1  # update rate of the per-pixel residual variance (template weights)


def _marker_weights(tpl: NDArray, half: int) -> NDArray[np.float64]:
    """Pixel weights of a template: the marker's support and its edge, or the whole disc.

    When the template is a blob (Otsu's threshold splits it and the part under the centre
    pixel does not reach the template's border), the weights are 1 on that blob and
    :data:`_EDGE` px around it, falling to 0 over 1.5 px: background texture, which moves
    relative to the marker, then does not bias the match. Otherwise the disc weights.

    Returns
    -------
    ndarray of shape (2·half + 1, 2·half + 1)
    """
    disc = disc_weights(half)
    t8 = np.clip(np.round(tpl), 0, 255).astype(np.uint8)
    _, mask = cv2.threshold(t8, 0, 1, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    if mask[half, half] == 0:
        mask = 1 - mask
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    blob = (labels == labels[half, half]).astype(np.uint8)
    n = 2 * half + 1
    touches = blob[0].any() or blob[-1].any() or blob[:, 0].any() or blob[:, -1].any()
    if touches or blob.sum() < 5 or blob.sum() > 0.8 * n * n:
        return np.array(disc)
    dist = cv2.distanceTransform(1 - blob, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return disc * np.clip(1.0 - (dist - _EDGE) / 1.5, 0.0, 1.0)


class _TemplateTracker(_TargetTracker):
    """Template mode: NCC search, quadratic peak, spline Gauss–Newton refinement."""

    def _spline(self, gray: NDArray, iu: int, iv: int) -> SplineImage:
        m = self.target.half + spline_margin(self.target.smooth) + math.ceil(_MAX_SHIFT)
        return SplineImage(gray, iu - m, iv - m, iu + m + 1, iv + m + 1, smooth=self.target.smooth)

    def _start(self, frame: Frame) -> None:
        half = self.target.half
        self._check_start(frame, half + 3)
        u, v = self.target.start
        cu, cv = round(u), round(v)
        # the template: the (smoothed) frame at whole pixels around the start point
        tpl = self._spline(frame.gray, cu, cv).sample(float(cu), float(cv), half)[0]
        spread = float(tpl.std())
        if spread < 2.0:
            raise TrackingError(
                f"target '{self.target.name}': the {2 * half + 1} × {2 * half + 1} px template "
                f"around ({u:g}, {v:g}) px in frame {frame.index} has no contrast (std "
                f"{spread:.2f} gray levels, expected >= 2): pick the marker's centre"
            )
        self.t0 = tpl.astype(np.float32)
        self.tpl = self.t0.copy()
        self.prior = _marker_weights(tpl, half)
        self.weights = self.prior
        self.var: NDArray[np.float64] | None = None
        self.offset = np.array([u - cu, v - cv])  # start point relative to the template centre
        self.predictor = _Predictor(np.array([float(cu), float(cv)]), frame.t)
        self.rows.add(frame, (u, v), 1.0, "ok", 0.0)

    def _match(self, gray: NDArray, centre: NDArray, reach: float) -> _Match | None:
        """Best NCC in a window around ``centre``; ``None`` when the window is too small."""
        half = self.target.half
        x0, y0, x1, y1 = self._window(centre, reach + half)
        if x1 - x0 < 2 * half + 3 or y1 - y0 < 2 * half + 3:
            return None
        win = gray[y0:y1, x0:x1].astype(np.float32)
        surface = cv2.matchTemplate(win, self.tpl, cv2.TM_CCOEFF_NORMED)
        _, peak, _, (col, row) = cv2.minMaxLoc(surface)
        inner = 0 < row < surface.shape[0] - 1 and 0 < col < surface.shape[1] - 1
        du, dv = quadratic_peak(surface, row, col) if inner else (0.0, 0.0)
        return _Match(float(peak), x0 + col + half, y0 + row + half, du, dv, inner)

    def _track(self, frame: Frame) -> None:
        gray = frame.gray
        target = self.target
        reach = self._search_reach()
        match = self._match(gray, self.predictor.predict(frame.t), reach)
        if match is not None and not match.inner and self.n_lost == 0:
            # the peak is on the window's edge: look again around it
            match = self._match(gray, np.array([match.iu, match.iv], dtype=float), reach)
        if match is None or not (math.isfinite(match.peak) and match.peak >= target.lost_score):
            self.record(frame, None, _NAN if match is None else match.peak, "lost", _NAN)
            return
        uq, vq = match.iu + match.du, match.iv + match.dv
        res = refine_translation(
            self._spline(gray, match.iu, match.iv),
            self.tpl,
            uq,
            vq,
            weights=self.weights,
            robust=target.robust,
            tol=_REFINE_TOL,
            max_shift=_MAX_SHIFT,
        )
        if res is None:  # at the image border, flat, or running away: the NCC peak only
            status = self._status(match.peak)
            status = "lost" if self.n_lost or status == "lost" else "uncertain"
            uv = None if status == "lost" else np.array([uq, vq]) + self.offset
            self.record(frame, uv, match.peak, status, _NAN)
            return
        status = self._status(res.score)
        if self.n_lost and status != "ok":
            status = "lost"  # re-acquisition needs a good score
        elif status == "ok" and not res.converged:
            status = "uncertain"
        sigma = res.sigma * max(1.0, math.sqrt(4.0 * math.pi) * target.smooth)
        self.record(frame, np.array([res.u, res.v]) + self.offset, res.score, status, sigma)
        if status == "ok" and abs(res.gain) > 1e-6:
            self._update_template(res)

    def _update_template(self, res: RefineResult) -> None:
        """Evolve and tether the template; re-weight pixels whose residual varies.

        ``T ← T + e·inlier·(P − T)`` with ``P`` the aligned, photometrically normalised patch
        (pixels the robust fit rejected are not blended), then ``T ← (1 − τ)·T + τ·T₀``.
        Per pixel, ``var ← (1 − ρ)·var + ρ·(P − T)²`` and the weights become
        ``prior / (1 + var / median var)`` (median over the marker's support): background
        moving behind the marker loses weight.
        """
        aligned = ((res.patch - res.offset) / res.gain).astype(np.float32)
        r2 = (aligned - self.tpl).astype(float) ** 2
        self.var = r2 if self.var is None else (1.0 - _VAR_RATE) * self.var + _VAR_RATE * r2
        support = self.prior > 0.5
        nu = float(np.median(self.var[support])) if support.any() else 0.0
        if nu > 0.0:
            self.weights = self.prior / (1.0 + self.var / nu)
        e, tau = self.target.evolve, self.target.tether
        if e > 0.0:
            tpl = self.tpl + (e * res.inlier).astype(np.float32) * (aligned - self.tpl)
            self.tpl = ((1.0 - tau) * tpl + tau * self.t0).astype(np.float32)


@dataclass(frozen=True)
class _Match:
    peak: float  # best NCC
    iu: int  # its template-centre position — px
    iv: int
    du: float  # quadratic sub-pixel offset — px
    dv: float
    inner: bool  # the peak is not on the edge of the NCC surface


class _CentroidTracker(_TargetTracker):
    """Centroid mode: threshold, nearest plausible component, weighted centroid."""

    _EDGE = 2  # px of blurred edge around the thresholded blob inside the centroid
    _RING = 2  # px of background ring beyond that, for the background level and the noise

    def _start(self, frame: Frame) -> None:
        t = self.target
        self._check_start(frame, 2)
        gray = frame.gray
        u, v = t.start
        self.light = self._polarity(gray, u, v)
        reach = t.search_radius + t.radius
        max_area = math.pi * (2.0 * t.radius) ** 2
        found = self._find(gray, np.array([u, v]), reach, (3.0, max_area))
        if found is None:
            kind = "light" if self.light else "dark"
            raise TrackingError(
                f"target '{t.name}': no {kind} blob of 3 … {max_area:.0f} px² (with a "
                f"uniform surround) within {reach:g} px of ({u:g}, {v:g}) px in frame "
                f"{frame.index}: set --radius to about the marker's radius, pick its centre"
            )
        uv, area, sigma = found
        self.area0 = area
        self.half = max(math.ceil(math.sqrt(area / math.pi)) + self._EDGE + 1, 3)
        self.t0 = self._patch(gray, uv)
        if not np.all(np.isfinite(self.t0)):
            raise TrackingError(
                f"target '{t.name}': the blob at ({uv[0]:.1f}, {uv[1]:.1f}) px is too near "
                f"the border of frame {frame.index}"
            )
        self.predictor = _Predictor(uv, frame.t)
        self.rows.add(frame, (float(uv[0]), float(uv[1])), 1.0, "ok", sigma)

    def _polarity(self, gray: NDArray, u: float, v: float) -> bool:
        """Whether the marker is lighter than its surroundings (``polarity`` or the start)."""
        if self.target.polarity != "auto":
            return self.target.polarity == "light"
        r = max(int(self.target.radius), 2)
        iu, iv = round(u), round(v)
        win = gray[max(iv - 2 * r, 0) : iv + 2 * r + 1, max(iu - 2 * r, 0) : iu + 2 * r + 1]
        core = gray[max(iv - r // 2, 0) : iv + r // 2 + 1, max(iu - r // 2, 0) : iu + r // 2 + 1]
        return bool(np.median(core) >= np.median(win))

    def _patch(self, gray: NDArray, uv: NDArray) -> NDArray[np.float64]:
        """The frame resampled around ``uv`` (for the score); NaN when it leaves the frame."""
        m = self.half + SPLINE_MARGIN
        iu, iv = round(float(uv[0])), round(float(uv[1]))
        spline = SplineImage(gray, iu - m, iv - m, iu + m + 1, iv + m + 1)
        if not spline.contains(float(uv[0]), float(uv[1]), self.half):
            return np.full((2 * self.half + 1,) * 2, np.nan)
        return spline.sample(float(uv[0]), float(uv[1]), self.half)[0]

    def _find(
        self, gray: NDArray, centre: NDArray, reach: float, area_range: tuple[float, float]
    ) -> tuple[NDArray, float, float] | None:
        """Centroid (px), thresholded area (px²) and sigma (px) of the blob nearest ``centre``."""
        x0, y0, x1, y1 = self._window(centre, reach)
        win = np.ascontiguousarray(gray[y0:y1, x0:x1])
        if win.shape[0] < 5 or win.shape[1] < 5:
            return None
        kind = cv2.THRESH_BINARY if self.light else cv2.THRESH_BINARY_INV
        if self.target.threshold is None:
            _, mask = cv2.threshold(win, 0, 1, kind | cv2.THRESH_OTSU)
        else:
            _, mask = cv2.threshold(win, self.target.threshold, 1, kind)
        n, labels, stats, cents = cv2.connectedComponentsWithStats(mask, connectivity=8)
        if n <= 1:
            return None
        area = stats[1:, cv2.CC_STAT_AREA].astype(float)
        left, top = stats[1:, cv2.CC_STAT_LEFT], stats[1:, cv2.CC_STAT_TOP]
        right = left + stats[1:, cv2.CC_STAT_WIDTH]
        bottom = top + stats[1:, cv2.CC_STAT_HEIGHT]
        h, w = self.shape
        # a component cut by the window's edge (where that edge is not the image's) is partial
        cut = ((left == 0) & (x0 > 0)) | ((top == 0) & (y0 > 0))
        cut |= ((right == win.shape[1]) & (x1 < w)) | ((bottom == win.shape[0]) & (y1 < h))
        ok = (area >= area_range[0]) & (area <= area_range[1]) & ~cut
        if not np.any(ok):
            return None
        c = cents[1:] + np.array([x0, y0])
        dist = np.hypot(c[:, 0] - centre[0], c[:, 1] - centre[1])
        dist[~ok] = np.inf
        k = int(np.argmin(dist))
        found = self._centroid(win, labels, k + 1)
        if found is None:
            return None
        return found[0] + np.array([x0, y0]), float(area[k]), found[1]

    def _centroid(
        self, win: NDArray, labels: NDArray, label: int
    ) -> tuple[NDArray[np.float64], float] | None:
        """Background-subtracted intensity-weighted centroid of one component (window px).

        The weights ``I − b`` (light marker; ``b − I`` dark) are taken over the component
        grown by :attr:`_EDGE` px (its blurred edge) and are not clipped, so pixels of a
        uniform surround add no bias; ``b`` is the median of a :attr:`_RING` px ring beyond
        (background pixels only). Returns the centroid and its sigma (px, for independent
        pixel noise estimated in the ring), or ``None``.
        """
        comp = (labels == label).astype(np.uint8)
        inner = cv2.dilate(comp, _ellipse(self._EDGE))
        outer = cv2.dilate(comp, _ellipse(self._EDGE + self._RING))
        ring = (outer > inner) & (labels == 0)
        if np.count_nonzero(ring) < 8:
            return None
        bg_pixels = win[ring].astype(float)
        bg = float(np.median(bg_pixels))
        sel = (inner > 0) & ((labels == 0) | (labels == label))
        ys, xs = np.nonzero(sel)
        vals = win[ys, xs].astype(float)
        wts = vals - bg if self.light else bg - vals
        total = float(wts.sum())
        if not total > 0.0:
            return None
        cu, cv = float(wts @ xs) / total, float(wts @ ys) / total
        # pixel noise from differences of horizontal neighbours in the ring: robust to the
        # ring's own shading and edges (var of a difference = 2σ²)
        pair = ring[:, 1:] & ring[:, :-1]
        diff = (win[:, 1:].astype(float) - win[:, :-1])[pair]
        noise = 1.4826 / math.sqrt(2.0) * float(np.median(np.abs(diff))) if diff.size else _NAN
        # var(Σ w x / Σ w) for independent pixel noise σ: σ² Σ (x − c)² / (Σ w)², per axis
        spread = float(((xs - cu) ** 2 + (ys - cv) ** 2).sum()) / 2.0
        return np.array([cu, cv]), noise * math.sqrt(spread) / total

    def _track(self, frame: Frame) -> None:
        gray = frame.gray
        reach = self._search_reach() + self.half
        found = self._find(
            gray, self.predictor.predict(frame.t), reach, (self.area0 / 4.0, self.area0 * 4.0)
        )
        if found is None:
            self.record(frame, None, _NAN, "lost", _NAN)
            return
        uv, _, sigma = found
        score = weighted_ncc(self._patch(gray, uv), self.t0, disc_weights(self.half))
        status = self._status(score)
        if self.n_lost and status != "ok":
            status = "lost"
        self.record(frame, uv, score, status, sigma)


@lru_cache(maxsize=16)
def _ellipse(radius: int) -> NDArray[np.uint8]:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _tracker(target: TrackTarget) -> _TargetTracker:
    return _TemplateTracker(target) if target.mode == "template" else _CentroidTracker(target)


# --------------------------------------------------------------------------- public API
def track_frames(
    frames: Iterable[Frame],
    targets: Sequence[TrackTarget],
    *,
    progress: ProgressCallback | None = None,
    source: str = "<frames>",
) -> dict[str, Track]:
    """Track several points through frames in one pass.

    Parameters
    ----------
    frames : iterable of Frame
        Frames in presentation order (e.g. from :func:`~robocal.video.decode.iter_frames`).
    targets : sequence of TrackTarget
        The points; names must be unique.
    progress : callable, optional
        Called with each frame's index once it has been tracked.
    source : str
        Name of the video, for messages and the tracks' ``source``.

    Returns
    -------
    dict of str to Track
        One track per target name, from its start frame to the last frame: ``uv`` (px), the
        score, the status and the formal ``sigma`` (px) of each coordinate.

    Raises
    ------
    InputError
        No targets, or two with one name.
    TrackingError
        A start point outside the frame or too near its border, a start frame never reached,
        a target not found in its start frame, or lost on every frame after it (more than
        two).
    """
    if not targets:
        raise InputError("expected at least one target to track", source=source)
    names = [t.name for t in targets]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"expected unique target names, got {dup} more than once", source=source)
    trackers = [_tracker(t) for t in targets]
    last = -1
    for frame in frames:
        for tracker in trackers:
            tracker.step(frame)
        last = frame.index
        if progress is not None:
            progress(frame.index)
    for tracker in trackers:
        if (
            tracker.started
            and len(tracker.rows.status) > _NEVER_FOUND
            and all(s == "lost" for s in tracker.rows.status[1:])
        ):
            u, v = tracker.target.start
            raise TrackingError(
                f"target '{tracker.target.name}' was never found after its start frame "
                f"{tracker.target.frame} ({len(tracker.rows.status) - 1} frames lost): is "
                f"({u:g}, {v:g}) px on the marker, and is --radius about its size?"
            )
        if not tracker.started:
            seen = "no frame was given" if last < 0 else f"the last frame is {last}"
            raise TrackingError(
                f"target '{tracker.target.name}': start frame "
                f"{tracker.target.frame} is beyond the video ({seen})"
            )
    return {tracker.target.name: tracker.result(source) for tracker in trackers}


def track_video(
    path: str | os.PathLike[str],
    targets: Sequence[TrackTarget],
    *,
    start: int = 0,
    stop: int | None = None,
    progress: ProgressCallback | None = None,
) -> dict[str, Track]:
    """Decode a video once and track several points (see :func:`track_frames`).

    Parameters
    ----------
    path : path-like
        The video file.
    targets : sequence of TrackTarget
        The points; each starts at its own ``frame`` (>= ``start``).
    start, stop : int
        Frame range ``start <= index < stop`` to decode (``stop=None``: to the end). Decoding
        begins at the earliest target start frame.
    progress : callable, optional
        Called with each frame's index once it has been tracked.

    Returns
    -------
    dict of str to Track

    Raises
    ------
    VideoError
        Unreadable video or a frame range outside it.
    TrackingError
        As :func:`track_frames`; also a target start frame outside ``[start, stop)``.
    """
    source = str(path)
    if not targets:
        raise InputError("expected at least one target to track", source=source)
    for t in targets:
        if t.frame < start or (stop is not None and t.frame >= stop):
            end = "end" if stop is None else str(stop)
            raise TrackingError(
                f"target '{t.name}': start frame {t.frame} is outside the "
                f"frame range [{start}, {end})"
            )
    n_frames = probe_video(path).n_frames
    for t in targets:
        if n_frames is not None and t.frame >= n_frames:
            raise TrackingError(
                f"target '{t.name}': start frame {t.frame} is beyond the video, which has "
                f"{n_frames} frames (0 … {n_frames - 1})"
            )
    first = max(int(start), min(t.frame for t in targets))
    frames = iter_frames(path, first, stop)
    return track_frames(frames, targets, progress=progress, source=source)
