"""What the autotracker is asked to follow: :class:`TrackTarget`, one point and its settings.

Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the top-left pixel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from robocal.errors import InputError

__all__ = ["Polarity", "TrackMode", "TrackTarget"]

TrackMode = Literal["template", "centroid"]
Polarity = Literal["auto", "dark", "light"]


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
