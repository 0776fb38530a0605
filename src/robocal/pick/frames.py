"""Frames of the video as JPEG/PNG bytes for the page and as grey arrays for snapping, with small
LRU caches."""

from __future__ import annotations

import threading
from collections import OrderedDict

import cv2
import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError
from robocal.video.decode import FrameReader

__all__ = ["FrameCache"]


class FrameCache:
    """Encoded frames (JPEG/PNG bytes) and grey frames, each with a small LRU cache; one decoder
    behind a lock.

    Parameters
    ----------
    reader : FrameReader
        The video's random-access reader (used under the cache's lock only).
    size : int
        How many encoded frames to keep.
    gray_size : int
        How many decoded grey frames to keep (for snapping clicks).
    """

    def __init__(self, reader: FrameReader, size: int = 48, gray_size: int = 4) -> None:
        self.reader = reader
        self.size = size
        self.gray_size = gray_size
        self._lock = threading.Lock()
        self._cache: OrderedDict[tuple[int, str], bytes] = OrderedDict()
        self._gray: OrderedDict[int, NDArray[np.uint8]] = OrderedDict()

    def gray(self, index: int) -> NDArray[np.uint8]:
        """Frame ``index`` as decoded grey levels, shape (height, width), read-only."""
        with self._lock:
            if index in self._gray:
                self._gray.move_to_end(index)
                return self._gray[index]
            gray = np.ascontiguousarray(self.reader.read(index).gray)
            gray.setflags(write=False)
            self._gray[index] = gray
            while len(self._gray) > self.gray_size:
                self._gray.popitem(last=False)
            return gray

    def get(self, index: int, fmt: str) -> bytes:
        """Frame ``index`` encoded as ``fmt`` (``jpg``, quality 95, or lossless ``png``)."""
        key = (index, fmt)
        with self._lock:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key]
            gray = self.reader.read(index).gray
            params = [cv2.IMWRITE_JPEG_QUALITY, 95] if fmt == "jpg" else []
            ok, buf = cv2.imencode("." + fmt, np.ascontiguousarray(gray), params)
            if not ok:
                raise InputError(f"could not encode frame {index} as {fmt}")
            data = buf.tobytes()
            self._cache[key] = data
            while len(self._cache) > self.size:
                self._cache.popitem(last=False)
            return data
