"""The CALIB.yaml schema: the fields of a plane calibration file, checked by pydantic.

The format is described with the calibration it holds, in :mod:`robocal.measure.plane`;
:class:`~robocal.measure.plane.PlaneCalibration` reads it (``from_yaml``, ``from_dict``) and
writes it (``to_yaml``, ``to_dict``). Pairs are (u, v) px or (first, second) mm.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["AxesSpec", "CalibSpec", "Pair", "PointSpec", "StickSpec"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, defer_build=True)


Pair = tuple[float, float]


class StickSpec(_Strict):
    """``stick``: the two ends (px) and the length (mm) of the calibration stick."""

    a: Pair
    b: Pair
    length: float = Field(gt=0)


class AxesSpec(_Strict):
    """``axes``: origin (px) and its plane coordinates (mm), a point on the first axis (px), where
    the second axis points in the image."""

    origin: Pair
    origin_mm: Pair = (0.0, 0.0)
    axis_point: Pair
    second_axis: Literal["up", "down", "left", "right"]


class PointSpec(_Strict):
    """One ``points`` entry: image position (px), plane coordinates (mm), optional name."""

    px: Pair
    mm: Pair
    name: str | None = None


class CalibSpec(_Strict):
    """The whole CALIB.yaml mapping (the format: :mod:`robocal.measure.plane`)."""

    plane: Literal["xz", "yz"]
    method: Literal["stick", "homography"]
    camera: str | dict[str, Any] | None = None
    pixel_sigma: float = Field(default=0.05, gt=0)
    at: float | None = None
    stick: StickSpec | None = None
    axes: AxesSpec | None = None
    points: list[PointSpec] | None = None
