"""Fixtures of the pick tests: a small video with a known moving disc, written with PyAV."""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
import pytest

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
            frame = av.VideoFrame.from_ndarray(np.repeat(disc_frame(i)[..., None], 3, axis=2),
                                               format="rgb24")  # fmt: skip
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return path
