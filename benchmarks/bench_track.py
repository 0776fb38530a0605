"""Autotracker cost against video decoding, accuracy, and memory over long clips.

Renders a 1080p H.264 clip of the marker (robocal's renderer: textured background, noise,
motion blur, CRF 16) whose motion is periodic over the clip, then measures in the same run:

* decode-only frame rate (the baseline) and decode + track frame rate, for each mode, with
  their ratio (target ≥ 0.9: tracking costs ≤ 10 % of decoding), best of ``--repeat``;
* tracking error against the clip's ground truth (RMS and max, px);
* OpenCV's CSRT tracker side by side, when this OpenCV build has it (the headless wheel
  without contrib does not);
* decode once: snapping the start point, tracking and recentring on the marker's centre of
  symmetry in one pass (:func:`robocal.video.onepass.track_centred`, what ``robocal track
  --snap``, ``pick`` and the pipeline run) against the three passes it replaced
  (:func:`~robocal.video.snap.snap_targets`, :func:`~robocal.video.autotrack.track_video`,
  :func:`~robocal.video.snap.recentre_track`): wall time ratio (target ≈ 0.5: one full decode
  instead of two) and the two tracks compared (they must be identical);
* peak resident memory of decode + track over a 1-minute and a 4-minute stream (the clip
  looped, each in its own subprocess), against a decode-only subprocess as the baseline —
  it must not grow with length.

    python benchmarks/bench_track.py [--seconds 4] [--minutes 1 4] [--repeat 3] [--keep DIR]
"""

from __future__ import annotations

import argparse
import itertools
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np
import psutil

from robocal.simulate.render import RenderConfig, Truth, point_motion, read_truth, render_video
from robocal.video.autotrack import TrackTarget, track_frames, track_video
from robocal.video.decode import Frame, iter_frames, probe_video
from robocal.video.onepass import track_centred
from robocal.video.snap import recentre_track, snap_targets


def render_clip(folder: Path, seconds: float) -> tuple[Path, Truth]:
    """A 1080p clip whose motion repeats exactly after ``seconds`` (it can be looped)."""
    video, truth_path = folder / "bench_track.mp4", folder / "bench_track_TRUTH.csv"
    if not (video.exists() and truth_path.exists()):
        n = round(seconds * 30) + 1
        t = np.linspace(0.0, seconds, n)
        x = 150.0 * np.cos(2 * np.pi * t / seconds)
        z = 300.0 + 100.0 * np.sin(4 * np.pi * t / seconds)
        motion = point_motion(t, np.column_stack([x, np.zeros_like(x), z]))
        t0 = time.perf_counter()
        config = RenderConfig(seed=3, supersample=2)
        render_video(video, motion, config=config, truth_path=truth_path)
        print(f"rendered {video} in {time.perf_counter() - t0:.1f} s")
    return video, read_truth(truth_path)


def looped(video: Path, n_frames: int) -> Iterator[Frame]:
    """The clip's frames repeated until ``n_frames``, with continuing indices and times."""
    info = probe_video(video)
    period = (info.n_frames or 0) / (info.average_fps or 30.0)
    count = 0
    for lap in itertools.count():
        for f in iter_frames(video):
            if count == n_frames:
                return
            yield Frame(index=count, t=lap * period + f.t, gray=f.gray)
            count += 1


def decode_only(frames: Iterator[Frame]) -> int:
    n = 0
    for f in frames:
        n += int(f.gray[0, 0] >= 0)  # touch the picture
    return n


def targets_for(truth: Truth, mode: str) -> list[TrackTarget]:
    u, v = truth.uv[0]
    return [TrackTarget(start=(float(u), float(v)), radius=10.0, mode=mode)]  # type: ignore[arg-type]


def best_rate(fn: Callable[[], object], n: int, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def decode_once(video: Path, truth: Truth, repeat: int) -> None:
    """One pass (snap, track, recentre) against the three passes it replaced."""
    u, v = truth.uv[0] + np.array([1.2, -0.9])  # a click 1.5 px beside the marker
    target = TrackTarget(start=(float(u), float(v)), radius=10.0)
    sr = 6.0  # robocal track's default snap radius for --radius 10

    def three() -> object:
        snapped = snap_targets(video, [target], sr)
        track = track_video(video, snapped)["marker"]
        return recentre_track(video, track, sr)[0]

    def one() -> object:
        return track_centred(video, [target], snap_radius=sr)[0]["marker"]

    n = len(truth.frame)
    r3, r1 = best_rate(three, n, repeat), best_rate(one, n, repeat)
    a, b = three(), one()
    same = (
        np.array_equal(a.uv, b.uv, equal_nan=True)  # type: ignore[attr-defined]
        and a.status == b.status  # type: ignore[attr-defined]
        and np.array_equal(a.score, b.score, equal_nan=True)  # type: ignore[attr-defined]
    )
    print(
        f"snap + track + recentre: three passes {n / r3:.2f} s, one pass {n / r1:.2f} s, "
        f"ratio {r3 / r1:.3f} (target ~0.5); tracks identical: {same}"
    )


def csrt(video: Path, truth: Truth) -> None:
    make = getattr(cv2, "TrackerCSRT_create", None) or getattr(
        getattr(cv2, "TrackerCSRT", None), "create", None
    )
    if make is None:
        print("CSRT not available (this OpenCV build has no contrib trackers)")
        return
    tracker = make()
    u, v = truth.uv[0]
    box = (round(u) - 10, round(v) - 10, 21, 21)
    uv = []
    t0 = time.perf_counter()
    for f in iter_frames(video):
        img = cv2.cvtColor(np.ascontiguousarray(f.gray), cv2.COLOR_GRAY2BGR)
        if f.index == 0:
            tracker.init(img, box)
            uv.append((u, v))
            continue
        ok, (x, y, w, h) = tracker.update(img)
        uv.append((x + (w - 1) / 2, y + (h - 1) / 2) if ok else (np.nan, np.nan))
    dt = time.perf_counter() - t0
    err = np.hypot(*(np.asarray(uv) - truth.uv).T)
    print(
        f"CSRT: {len(uv) / dt:.1f} frames/s (decode included), RMS error "
        f"{np.sqrt(np.nanmean(err**2)):.4f} px, max {np.nanmax(err):.3f} px"
    )


def child(video: str, n_frames: int, mode: str) -> None:
    """Subprocess: decode (+ track) ``n_frames`` looped frames; print MiB: the RSS before,
    the RSS after and the peak RSS (``getrusage``)."""
    process = psutil.Process()
    truth = read_truth(Path(video).with_name("bench_track_TRUTH.csv"))
    before = process.memory_info().rss
    frames = looped(Path(video), n_frames)
    if mode == "decode":
        decode_only(frames)
    else:
        track_frames(frames, targets_for(truth, mode))
    after = process.memory_info().rss
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(" ".join(f"{x / 2**20:.1f}" for x in (before, after, peak)))


def peak_rss(video: Path, n_frames: int, mode: str) -> tuple[float, float, float]:
    """(RSS before, RSS after, peak RSS) of a subprocess run — MiB."""
    res = subprocess.run(
        [sys.executable, __file__, "--child", str(video), str(n_frames), mode],
        capture_output=True,
        text=True,
        check=True,
    )
    before, after, peak = (float(x) for x in res.stdout.strip().splitlines()[-1].split())
    return before, after, peak


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="rendered clip length (s)")
    parser.add_argument("--minutes", type=float, nargs=2, default=(1.0, 4.0))
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--keep", type=Path, help="folder to keep (and reuse) the clip in")
    parser.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child[0], int(args.child[1]), args.child[2])
        return

    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        video, truth = render_clip(folder, args.seconds)
        n = len(truth.frame)
        info = probe_video(video)
        print(
            f"clip: {info.width} × {info.height} px, {n} frames, {info.codec}, "
            f"{video.stat().st_size / 1e6:.1f} MB"
        )

        base = best_rate(lambda: decode_only(iter_frames(video)), n, args.repeat)
        print(f"decode only (baseline): {base:.1f} frames/s")
        for mode in ("template", "centroid"):
            tg = targets_for(truth, mode)
            rate = best_rate(lambda tg=tg: track_frames(iter_frames(video), tg), n, args.repeat)
            track = track_frames(iter_frames(video), tg)["marker"]
            err = np.hypot(*(track.uv - truth.uv).T)
            ok = track.reliable
            counts = {s: track.status.count(s) for s in ("ok", "uncertain", "lost")}
            print(
                f"{mode:9s} decode + track: {rate:.1f} frames/s, ratio to decode only "
                f"{rate / base:.3f} (target >= 0.9); tracking cost "
                f"{(1 / rate - 1 / base) * 1e3:.2f} ms/frame; RMS error "
                f"{np.sqrt(np.mean(err[ok] ** 2)):.4f} px, max {err[ok].max():.3f} px over "
                f"{ok.sum()} ok frames {counts}"
            )
        # the tracking's own cost, without competing with the decoder's threads
        frames = [Frame(index=f.index, t=f.t, gray=f.gray.copy()) for f in iter_frames(video)]
        for mode in ("template", "centroid"):
            tg = targets_for(truth, mode)
            rate = best_rate(lambda tg=tg: track_frames(frames, tg), n, args.repeat)
            print(
                f"{mode:9s} track only (frames in memory): {1e3 / rate:.3f} ms/frame = "
                f"{base / rate:.3f} of the decode time per frame (target <= 0.1)"
            )
        del frames
        decode_once(video, truth, args.repeat)
        csrt(video, truth)

        fps = info.average_fps or 30.0
        lengths = [round(m * 60 * fps) for m in args.minutes]
        b0, b1, bp = peak_rss(video, lengths[0], "decode")
        print(
            f"RSS, decode only, {args.minutes[0]:g} min (baseline): before {b0:.0f} MiB, "
            f"after {b1:.0f} MiB, peak {bp:.0f} MiB"
        )
        after = {}
        for minutes, frames in zip(args.minutes, lengths, strict=True):
            r0, r1, rp = peak_rss(video, frames, "template")
            after[minutes] = r1
            print(
                f"RSS, decode + track, {minutes:g} min ({frames} frames): before {r0:.0f} "
                f"MiB, after {r1:.0f} MiB ({r1 / b1:.3f} of the baseline's), peak "
                f"{rp:.0f} MiB ({rp / bp:.3f} of the baseline's)"
            )
        a, b = args.minutes
        print(
            f"growth of the RSS after the run, {b:g} min / {a:g} min: "
            f"{after[b] / after[a]:.3f} (bounded memory: ~1.0)"
        )


if __name__ == "__main__":
    main()
