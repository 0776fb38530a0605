"""The local server of ``robocal pick``: one video, one session, one page.

:class:`PickServer` binds to 127.0.0.1 (a free port by default), creates the session token,
loads existing output files, serves the page through :mod:`robocal.pick.handler` (whose docstring
lists the API and the security checks) and runs the autotracker in a background thread.
"""

from __future__ import annotations

import os
import secrets
import threading
from pathlib import Path
from typing import Any

import numpy as np

from robocal.errors import InputError, RobocalError
from robocal.measure.track import TrackTarget, track_video
from robocal.measure.video import FrameReader
from robocal.pick.frames import FrameCache
from robocal.pick.handler import Handler, LoopbackHTTPServer
from robocal.pick.picks import TrackStart
from robocal.pick.state import PickSession

__all__ = ["PickServer", "default_output_paths"]


def default_output_paths(video: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The default calibration and track paths next to the video.

    ``clip.mp4`` → ``clip.calib.yaml`` and ``clip.track.csv`` in the video's folder.
    """
    video = Path(video)
    return (video.with_name(video.stem + ".calib.yaml"),
            video.with_name(video.stem + ".track.csv"))  # fmt: skip


class _TrackJob:
    """One autotracker run in a background thread, with its progress."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.running = False
        self.done = 0
        self.total = 0
        self.error: str | None = None
        self.message = ""
        self.thread: threading.Thread | None = None
        self.cancel = threading.Event()

    def status(self) -> dict[str, Any]:
        with self.lock:
            return {"running": self.running, "done": self.done, "total": self.total,
                    "error": self.error, "message": self.message}  # fmt: skip


class PickServer:
    """The ``robocal pick`` server for one video.

    Parameters
    ----------
    video : path-like
        The video to pick in.
    calib_path, track_path : path-like, optional
        Where the calibration (YAML) and the track (CSV) are saved and loaded from; default
        next to the video (:func:`default_output_paths`). Existing files are loaded at start.
    port : int
        TCP port on 127.0.0.1; 0 picks a free one.
    token : str, optional
        The session token (default: :func:`secrets.token_urlsafe`).
    close_grace : float
        Seconds between the page's "closed" notice and the server stopping (a reload within
        that time keeps it running) — s.

    Attributes
    ----------
    url : str
        The page's address, token included.
    port : int
        The port it listens on.
    token : str
        The session token.
    session : PickSession
        The picked state.
    load_messages : list of str
        What was loaded from existing files at start.
    frames : FrameCache
        The video's frames as JPEG/PNG bytes.
    """

    def __init__(
        self,
        video: str | os.PathLike[str],
        calib_path: str | os.PathLike[str] | None = None,
        track_path: str | os.PathLike[str] | None = None,
        *,
        port: int = 0,
        token: str | None = None,
        close_grace: float = 2.0,
    ) -> None:
        self.video = Path(video)
        default_calib, default_track = default_output_paths(self.video)
        self.token = token or secrets.token_urlsafe(24)
        self.close_grace = float(close_grace)
        self._reader = FrameReader(self.video)
        try:
            times = np.asarray(self._reader.times(), dtype=float)
            first = self._reader.read(0).gray
            self.session = PickSession(
                self.video, times, width=first.shape[1], height=first.shape[0],
                calib_path=Path(calib_path) if calib_path is not None else default_calib,
                track_path=Path(track_path) if track_path is not None else default_track,
            )  # fmt: skip
            self.load_messages = self.session.load()
            self.frames = FrameCache(self._reader)
            self._job = _TrackJob()
            self._close_timer: threading.Timer | None = None
            self._close_lock = threading.Lock()
            self._closed_by_page = threading.Event()
            try:
                self._httpd = LoopbackHTTPServer(("127.0.0.1", port), self._handler_class())
            except OSError as exc:
                raise InputError(f"cannot listen on 127.0.0.1:{port}: {exc.strerror}",
                                 source="--port") from None  # fmt: skip
        except BaseException:
            self._reader.close()
            raise
        self.port = int(self._httpd.server_address[1])
        self.url = f"http://127.0.0.1:{self.port}/{self.token}/"
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ lifecycle
    def serve_forever(self) -> None:
        """Serve until :meth:`shutdown` (the page closed, or another thread asked)."""
        self._httpd.serve_forever(poll_interval=0.05)

    def start(self) -> PickServer:
        """Serve in a background thread (for tests and embedding); returns ``self``."""
        self._thread = threading.Thread(target=self.serve_forever, name="robocal-pick",
                                        daemon=True)  # fmt: skip
        self._thread.start()
        return self

    def shutdown(self) -> None:
        """Stop serving (callable from any thread but the serving one)."""
        self._httpd.shutdown()

    def close(self) -> None:
        """Stop serving and a running autotracker; close the socket and the video."""
        self.page_active()  # cancels a pending close timer
        self._job.cancel.set()
        if self._thread is not None:
            self._httpd.shutdown()
            self._thread.join(timeout=5)
            self._thread = None
        self._httpd.server_close()
        job = self._job.thread
        if job is not None:
            job.join(timeout=30)
        self._reader.close()

    @property
    def closed_by_page(self) -> bool:
        """Whether the server stopped because the page was closed."""
        return self._closed_by_page.is_set()

    def __enter__(self) -> PickServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ close notice
    def page_closed(self) -> None:
        """The page said it is closing: stop after ``close_grace`` s unless it comes back."""
        with self._close_lock:
            if self._close_timer is not None:
                self._close_timer.cancel()
            self._close_timer = threading.Timer(self.close_grace, self._stop_after_close)
            self._close_timer.daemon = True
            self._close_timer.start()

    def page_active(self) -> None:
        """A request arrived: cancel a pending stop."""
        with self._close_lock:
            if self._close_timer is not None:
                self._close_timer.cancel()
                self._close_timer = None

    def _stop_after_close(self) -> None:
        self._closed_by_page.set()
        self._httpd.shutdown()

    # ------------------------------------------------------------------ autotracker
    def tracking_status(self) -> dict[str, Any]:
        """The autotracker job: ``running``, ``done``/``total`` frames, ``error``, ``message``."""
        return self._job.status()

    def start_tracking(self) -> dict[str, Any]:
        """Run the autotracker from the session's start point in a background thread."""
        start = self.session.start
        if start is None:
            raise InputError("set the autotracker's start point first (tool 5)",
                             source="request")  # fmt: skip
        job = self._job
        with job.lock:
            if job.running:
                raise InputError("the autotracker is already running", source="request")
            job.running, job.done, job.total = True, 0, self.session.n_frames - start.frame
            job.error, job.message = None, "tracking…"
        job.thread = threading.Thread(target=self._track, args=(start,), daemon=True,
                                      name="robocal-pick-track")  # fmt: skip
        job.thread.start()
        return job.status()

    def _track(self, start: TrackStart) -> None:
        job = self._job

        def progress(index: int) -> None:  # called with each tracked frame's index
            if job.cancel.is_set():
                raise _Cancelled
            with job.lock:
                job.done = int(index) - start.frame + 1

        try:
            target = TrackTarget(start=start.uv, name="marker", frame=start.frame,
                                 radius=start.radius, mode=start.mode)  # fmt: skip
            tracks = track_video(self.video, [target], start=start.frame, progress=progress)
            n = self.session.merge_track(tracks["marker"])
            statuses = tracks["marker"].status
            counts = {s: statuses.count(s) for s in ("ok", "uncertain", "lost")}
            message = (f"tracked {len(statuses)} frames: {counts['ok']} ok, "
                       f"{counts['uncertain']} uncertain, {counts['lost']} lost")  # fmt: skip
            if n < len(statuses):
                message += f"; kept {len(statuses) - n} clicked frames"
            with job.lock:
                job.message = message
        except _Cancelled:
            with job.lock:
                job.error = "the autotracker was stopped"
        except RobocalError as exc:
            with job.lock:
                job.error = str(exc)
        except Exception as exc:  # a bug: report it on the page rather than losing it
            with job.lock:
                job.error = f"internal error (a bug, please report it): {exc!r}"
        finally:
            with job.lock:
                job.running = False

    # ------------------------------------------------------------------ request handling
    def _handler_class(self) -> type[Handler]:
        server = self

        class SessionHandler(Handler):
            pick = server

        return SessionHandler


class _Cancelled(Exception):
    """Raised inside the autotracker's progress callback to stop it (server closing)."""
