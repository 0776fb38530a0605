"""The local server of ``robocal pick``: one video, one session, one page.

:class:`PickServer` binds to 127.0.0.1 (a free port by default), creates the session token,
loads existing output files, serves the page through :mod:`robocal.pick.handler` (whose docstring
lists the API and the security checks), centres clicks on the server-side decoded grey frame —
calibration crosses and dots by the fit of their pixels
(:func:`robocal.video.pointfit.locate_cross`, :func:`~robocal.video.pointfit.locate_dot`,
~0.01 px), the marker on its centre of symmetry
(:func:`robocal.video.symmetry.snap_to_center`) — and runs the autotracker in a background thread
(recentred on the marker's centre of symmetry in the same decoding pass,
:func:`robocal.video.onepass.track_centred`, when snapping is on).
"""

from __future__ import annotations

import os
import secrets
import threading
from pathlib import Path
from typing import Any

import numpy as np

from robocal.errors import InputError, RobocalError, TrackingError
from robocal.pick.frames import FrameCache
from robocal.pick.handler import Handler, LoopbackHTTPServer
from robocal.pick.picks import SnapRequest, TrackRun, TrackStart
from robocal.pick.state import PickSession
from robocal.video.autotrack import TrackTarget
from robocal.video.decode import FrameReader
from robocal.video.onepass import RecentreError, track_centred
from robocal.video.pointfit import locate_cross, locate_dot
from robocal.video.symmetry import snap_to_center

__all__ = ["NO_MARKER_MESSAGE", "PickServer", "default_output_paths", "not_located_message"]

NO_MARKER_MESSAGE = "no symmetric marker here — kept the click"
_LOCATORS = {"cross": locate_cross, "dot": locate_dot}  # SnapRequest.kind → the calibration fit


def not_located_message(kind: str, reason: str) -> str:
    """The page's one line when a calibration mark's fit refuses a click (the point is not
    placed: the biased centre of symmetry is never used instead).

    Parameters
    ----------
    kind : {"cross", "dot"}
        The mark's kind.
    reason : str
        The locator's TrackingError message.

    Returns
    -------
    str
    """
    return f"no {kind} located here — point not placed: {reason}"


def default_output_paths(video: str | os.PathLike[str]) -> tuple[Path, Path]:
    """The default calibration and track paths next to the video.

    ``clip.mp4`` → ``clip.calib.yaml`` and ``clip.track.csv`` in the video's folder.
    """
    video = Path(video)
    return (video.with_name(video.stem + ".calib.yaml"), video.with_name(video.stem + ".track.csv"))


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
            return {
                "running": self.running,
                "done": self.done,
                "total": self.total,
                "error": self.error,
                "message": self.message,
            }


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
    snap_radius : float
        The page's initial marker radius (the symmetry patch radius for marker clicks, about the
        marker's radius) — px.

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
        snap_radius: float = 6.0,
    ) -> None:
        if not 2.0 <= snap_radius <= 50.0:
            raise InputError(
                f"expected a snap radius in 2..50 px, got {snap_radius:g}", source="--snap-radius"
            )
        self.snap_radius = float(snap_radius)
        self.video = Path(video)
        default_calib, default_track = default_output_paths(self.video)
        self.token = token or secrets.token_urlsafe(24)
        self.close_grace = float(close_grace)
        self._reader = FrameReader(self.video)
        try:
            times = np.asarray(self._reader.times(), dtype=float)
            first = self._reader.read(0).gray
            self.session = PickSession(
                self.video,
                times,
                width=first.shape[1],
                height=first.shape[0],
                calib_path=Path(calib_path) if calib_path is not None else default_calib,
                track_path=Path(track_path) if track_path is not None else default_track,
            )
            self.load_messages = self.session.load()
            self.frames = FrameCache(self._reader)
            self._job = _TrackJob()
            self._close_timer: threading.Timer | None = None
            self._close_lock = threading.Lock()
            self._closed_by_page = threading.Event()
            try:
                self._httpd = LoopbackHTTPServer(("127.0.0.1", port), self._handler_class())
            except OSError as exc:
                raise InputError(
                    f"cannot listen on 127.0.0.1:{port}: {exc.strerror}", source="--port"
                ) from None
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
        self._thread = threading.Thread(target=self.serve_forever, name="robocal-pick", daemon=True)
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

    # ------------------------------------------------------------------ snapping
    def snap(self, request: SnapRequest) -> dict[str, Any]:
        """Centre a click on the mark under it, on that frame's grey image.

        A calibration cross or dot (``request.kind``) is located by the fit of its pixels
        (:func:`~robocal.video.pointfit.locate_cross`, :func:`~robocal.video.pointfit.locate_dot`,
        unbiased to ~0.01 px), as ``robocal demo`` locates its calibration points; the marker
        (``symmetric``) on its centre of symmetry (:func:`~robocal.video.symmetry.snap_to_center`).

        Parameters
        ----------
        request : SnapRequest
            Frame, clicked point (px), kind of mark and its radius (px). The search reaches
            ``max(4, radius / 2)`` px from the click.

        Returns
        -------
        dict
            ``snapped`` (bool), ``kind``, ``uv`` (the centre to 0.001 px, or the click itself
            when nothing is found), and either ``shift`` (click → centre distance, px) with
            ``score`` (symmetry NCC in [-1, 1]) or ``rms`` (the fit's RMS residual, grey levels),
            or ``message`` (one line) and ``reason`` (the TrackingError's).

        Raises
        ------
        InputError
            Frame outside the video or point outside the image.
        """
        self.session.check_frame(request.frame)
        self.session.check_pixel(request.uv, "uv")
        gray = self.frames.gray(request.frame)
        search = max(4.0, request.radius / 2)
        kind = request.kind
        try:
            if kind == "symmetric":
                center, score = snap_to_center(gray, request.uv, request.radius, search=search)
                quality = {"score": round(float(score), 4)}
            else:
                center, rms = _LOCATORS[kind](gray, request.uv, request.radius, search=search)
                quality = {"rms": round(float(rms), 3)}
        except TrackingError as exc:
            message = (
                NO_MARKER_MESSAGE if kind == "symmetric" else not_located_message(kind, str(exc))
            )
            return {
                "snapped": False,
                "kind": kind,
                "uv": list(request.uv),
                "message": message,
                "reason": str(exc),
            }
        uv = [round(float(center[0]), 3), round(float(center[1]), 3)]
        shift = float(np.hypot(center[0] - request.uv[0], center[1] - request.uv[1]))
        return {"snapped": True, "kind": kind, "uv": uv, "shift": round(shift, 3), **quality}

    # ------------------------------------------------------------------ autotracker
    def tracking_status(self) -> dict[str, Any]:
        """The autotracker job: ``running``, ``done``/``total`` frames, ``error``, ``message``."""
        return self._job.status()

    def start_tracking(self, run: TrackRun | None = None) -> dict[str, Any]:
        """Run the autotracker from the session's start point in a background thread.

        Parameters
        ----------
        run : TrackRun, optional
            With ``snap_radius`` (px), a template track's constant offset from the marker's
            centre of symmetry is removed, measured in the same decoding pass on every
            ``n / 200``-th ``ok`` frame (``n`` the frames to track;
            :func:`robocal.video.onepass.track_centred`).
        """
        run = run or TrackRun()
        start = self.session.start
        if start is None:
            raise InputError("set the autotracker's start point first (tool 5)", source="request")
        job = self._job
        with job.lock:
            if job.running:
                raise InputError("the autotracker is already running", source="request")
            job.running, job.done, job.total = True, 0, self.session.n_frames - start.frame
            job.error, job.message = None, "tracking…"
        job.thread = threading.Thread(
            target=self._track,
            args=(start, run.snap_radius),
            daemon=True,
            name="robocal-pick-track",
        )
        job.thread.start()
        return job.status()

    def _track(self, start: TrackStart, snap_radius: float | None) -> None:
        job = self._job

        def progress(index: int) -> None:  # called with each tracked frame's index
            if job.cancel.is_set():
                raise _Cancelled
            with job.lock:
                job.done = int(index) - start.frame + 1

        try:
            target = TrackTarget(
                start=start.uv,
                name="marker",
                frame=start.frame,
                radius=start.radius,
                mode=start.mode,
            )
            recentre = snap_radius is not None and start.mode == "template"
            if recentre:
                with job.lock:
                    job.message = "tracking, centring on the marker…"
            try:
                tracks, centring = track_centred(
                    self.video,
                    [target],
                    snap_radius=snap_radius or 2.0,
                    snap_start=False,
                    recentre=recentre,
                    every=max(1, (self.session.n_frames - start.frame) // 200),
                    start=start.frame,
                    progress=progress,
                )
            except RecentreError as exc:
                raise TrackingError(
                    f"tracked, but could not centre the track on the marker ({exc}); turn "
                    f"snapping off to keep the raw track"
                ) from None
            track = tracks["marker"]
            shift = centring["marker"].recentre_shift
            recentred = ""
            if shift is not None:
                n_used = centring["marker"].recentre_frames
                recentred = (
                    f"; recentred by ({shift[0]:+.3f}, {shift[1]:+.3f}) px over {n_used} frames"
                )
            n = self.session.merge_track(track)
            statuses = track.status
            counts = {s: statuses.count(s) for s in ("ok", "uncertain", "lost")}
            message = (
                f"tracked {len(statuses)} frames: {counts['ok']} ok, "
                f"{counts['uncertain']} uncertain, {counts['lost']} lost"
            )
            if n < len(statuses):
                message += f"; kept {len(statuses) - n} clicked frames"
            message += recentred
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
