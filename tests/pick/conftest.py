"""Fixtures of the pick tests: small videos with a known moving disc, sub-pixel discs and
calibration marks, written with PyAV."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

from tests.video.area_shapes import CROSS_OUT, cross_image, ring_end_image, similarity

WIDTH, HEIGHT, N_FRAMES = 160, 120, 12


def disc_centre(i: int) -> tuple[float, float]:
    """The disc's centre on frame i — px."""
    return 40.0 + 6.0 * i, 50.0 + 2.0 * i


def disc_frame(i: int) -> np.ndarray:
    """Frame i: a light background with a gradient and a dark disc of radius 6 px, (H, W) uint8."""
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH]
    u, v = disc_centre(i)
    img = (150 + 0.4 * xx).astype(np.uint8)
    img[(xx - u) ** 2 + (yy - v) ** 2 < 36] = 30
    return img


@pytest.fixture(scope="session")
def small_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 160×120 H.264 clip of 12 frames at 25 fps (MP4)."""
    path = tmp_path_factory.mktemp("pick-video") / "clip.mp4"
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        stream.options = {"crf": "10"}
        for i in range(N_FRAMES):
            frame = av.VideoFrame.from_ndarray(
                np.repeat(disc_frame(i)[..., None], 3, axis=2), format="rgb24"
            )
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return path


SUBPIXEL_CENTRES = np.array([[61.37, 47.82], [95.61, 70.26], [80.5, 60.13]])  # px, per frame
SUBPIXEL_RADIUS = 7.0  # px


def subpixel_disc_frame(i: int, rng: np.random.Generator) -> np.ndarray:
    """Frame i of the snapping clip: a dark anti-aliased disc (radius 7 px, 8×8 supersampled) at a
    sub-pixel centre on a graded background with grain (σ 1.5 grey levels), (H, W) uint8."""
    ss = 8
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(float)
    u, v = SUBPIXEL_CENTRES[i]
    dx = xx[..., None, None] + offs[None, None, None, :] - u
    dy = yy[..., None, None] + offs[None, None, :, None] - v
    cover = (dx**2 + dy**2 < SUBPIXEL_RADIUS**2).mean(axis=(2, 3))
    background = 170 + 0.3 * xx - 0.2 * yy
    img = background * (1 - cover) + 40 * cover + rng.normal(0, 1.5, cover.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@pytest.fixture(scope="session")
def subpixel_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 160×120 H.264 clip of 3 frames: anti-aliased discs at :data:`SUBPIXEL_CENTRES`."""
    path = tmp_path_factory.mktemp("pick-snap-video") / "discs.mp4"
    rng = np.random.default_rng(20240611)
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=25)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        stream.options = {"crf": "10"}
        for i in range(len(SUBPIXEL_CENTRES)):
            img = subpixel_disc_frame(i, rng)
            frame = av.VideoFrame.from_ndarray(np.repeat(img[..., None], 3, axis=2), format="rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return path


# a calibration frame of exact pixel areas (tests/video/area_shapes.py, not robocal's renderer):
# the renderer's reference cross with arms 1.5 px wide (back square 8 px, arms 6 px from the
# centre) at a sub-pixel phase where the centre of symmetry is biased, and a stick end (ring
# 4.5 mm, dot 2.5 mm, bar to the right) at 1.2 px/mm; grey levels rounded to 8 bits
CROSS_CENTRE = np.array([50.25, 60.1])  # px
CROSS_ARM_WIDTH = 1.5  # px
CROSS_RADIUS = 0.75 * CROSS_ARM_WIDTH / 0.1875  # px: the arms' length from the centre
END_CENTRE = np.array([112.37, 43.62])  # px
END_PX_PER_MM = 1.2
END_RADIUS = 4.5 * END_PX_PER_MM  # px: the end ring's radius


def calibration_frame() -> np.ndarray:
    """The cross and the stick end on a uniform grey (120), (H, W) uint8."""
    cross = cross_image((HEIGHT, WIDTH), similarity(tuple(CROSS_CENTRE), 1.0, 0.0), CROSS_ARM_WIDTH)
    end = ring_end_image((HEIGHT, WIDTH), tuple(END_CENTRE), END_PX_PER_MM, bar_angle=0.3)
    img = cross.astype(float) + end - CROSS_OUT
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


@pytest.fixture(scope="session")
def calibration_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two identical frames of :func:`calibration_frame`, lossless (FFV1, grey, Matroska)."""
    path = tmp_path_factory.mktemp("pick-calib-video") / "marks.mkv"
    img = calibration_frame()
    with av.open(str(path), "w") as container:
        stream = container.add_stream("ffv1", rate=25)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "gray"
        for _ in range(2):
            container.mux(stream.encode(av.VideoFrame.from_ndarray(img, format="gray")))
        container.mux(stream.encode())
    return path
