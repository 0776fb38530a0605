"""The work of ``robocal import-tracker`` (Tracker .trk/.trz)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from rich import box
from rich.markup import escape
from rich.table import Table

from robocal.cli.app import err, out
from robocal.cli.checks import check_outputs
from robocal.errors import InputError
from robocal.tracker.export import export_tracker_track, write_tracker_csv
from robocal.tracker.project import TrackerProject, read_tracker_project


def _f(value: float, digits: int = 4) -> str:
    return f"{value:.{digits}f}"


def _frames(frames: np.ndarray) -> str:
    return f"{frames[0]}–{frames[-1]}" if len(frames) else "–"


def _summary(p: TrackerProject) -> Table:
    table = Table(title=f"Tracker project {Path(p.source.split('!')[0]).name}", box=box.SIMPLE_HEAD)
    table.add_column("field")
    table.add_column("value", overflow="fold")
    table.add_row("file", escape(p.source))
    table.add_row("Tracker version", p.version or "?")
    table.add_row("length unit", p.length_unit)
    if p.image_size is not None:
        table.add_row("image size (px)", f"{p.image_size[0]:g} × {p.image_size[1]:g}")
    if p.video is not None:
        v = p.video
        table.add_row("video (stored path)", escape(v.path or "?"))
        table.add_row("video (found)", escape(v.resolved or "not found"))
        extra = [
            f"{v.frame_count} frames" if v.frame_count is not None else "",
            f"{v.frame_rate:g} fps" if v.frame_rate is not None else "",
        ]
        if any(extra):
            table.add_row("video frames", ", ".join(e for e in extra if e))
        table.add_row("video filters", ", ".join(v.filters) or "none")
    c = p.clip
    table.add_row(
        "clip",
        f"start frame {c.start_frame}, step {c.step_size}, "
        f"{c.step_count if c.step_count is not None else '?'} steps, start {c.start_time:g} ms",
    )
    table.add_row("delta_t (ms)", f"{p.delta_t:g}")
    table.add_row("reference frame", escape(p.reference_frame or "none (coordinate axes)"))
    return table


def _list(p: TrackerProject) -> None:
    out.print(_summary(p))
    tracks = Table(title="point-mass tracks", box=box.SIMPLE_HEAD)
    for col in ("name", "positions", "frames", "in clip", "mass"):
        tracks.add_column(col, justify="left" if col == "name" else "right")
    for t in p.point_masses:
        tracks.add_row(
            escape(t.name),
            str(t.n_positions),
            _frames(t.frame),
            str(int(p.clip.includes(t.frame).sum())),
            f"{t.mass:g}",
        )
    out.print(tracks)
    cs = p.coords
    fixed = [
        n
        for n, f in (
            ("origin", cs.fixed_origin),
            ("angle", cs.fixed_angle),
            ("scale", cs.fixed_scale),
        )
        if f
    ]
    keys = Table(
        title=f"coordinate key frames ({cs.n_keys}; fixed: {', '.join(fixed) or 'none'})",
        box=box.SIMPLE_HEAD,
    )
    for col in (
        "frame",
        "xorigin (px)",
        "yorigin (px)",
        "angle (deg)",
        f"xscale (px/{p.length_unit})",
        f"yscale (px/{p.length_unit})",
    ):
        keys.add_column(col, justify="right")
    for i in range(cs.n_keys):
        keys.add_row(
            str(cs.frames[i]),
            _f(cs.origin[i, 0], 3),
            _f(cs.origin[i, 1], 3),
            _f(math.degrees(cs.angle[i]), 4),
            _f(cs.scale[i, 0], 4),
            _f(cs.scale[i, 1], 4),
        )
    out.print(keys)
    if p.tapes:
        tapes = Table(title="tape measures and calibration sticks", box=box.SIMPLE_HEAD)
        unit = p.length_unit
        for col in (
            "name",
            "kind",
            "frame",
            "end 1 (px)",
            "end 2 (px)",
            "length (px)",
            f"stored length ({unit})",
            f"length via coords ({unit})",
        ):
            tapes.add_column(col, justify="left" if col in ("name", "kind") else "right")
        for t in p.tapes:
            via = t.length_from_coords(p.coords)
            stored = ", ".join(f"{v:g}" for v in t.world_length) or "–"
            kind = "calibration stick" if t.stick else "tape measure"
            for k in range(len(t.frame)):
                e1, e2 = t.ends[k]
                tapes.add_row(
                    escape(t.name),
                    kind,
                    str(t.frame[k]),
                    f"{e1[0]:.2f}, {e1[1]:.2f}",
                    f"{e2[0]:.2f}, {e2[1]:.2f}",
                    _f(t.pixel_length()[k], 2),
                    stored if k == 0 else "",
                    _f(via[k], 4),
                )
            if not len(t.frame):
                tapes.add_row(escape(t.name), kind, "–", "–", "–", "–", stored, "–")
        out.print(tapes)
    if p.calibrations or p.offset_origins:
        cal = Table(title=f"calibration points ({p.length_unit})", box=box.SIMPLE_HEAD)
        for col in (
            "name",
            "kind",
            "frame",
            "axes",
            "point 1 (x, y)",
            "point 2 (x, y)",
            "image position (px)",
        ):
            cal.add_column(col)
        for c in p.calibrations:
            for k in range(len(c.frame)):
                w = c.world[k]
                kind = "calibration points" + (" (legacy)" if c.legacy else "")
                p1, p2 = f"{w[0, 0]:g}, {w[0, 1]:g}", f"{w[1, 0]:g}, {w[1, 1]:g}"
                cal.add_row(escape(c.name), kind, str(c.frame[k]), c.axes, p1, p2, "not stored")
        for o in p.offset_origins:
            img = o.image_position(p.coords)
            for k in range(len(o.frame)):
                cal.add_row(
                    escape(o.name),
                    "offset origin" + (" (legacy)" if o.legacy else ""),
                    str(o.frame[k]),
                    "XY",
                    f"{o.world[k, 0]:g}, {o.world[k, 1]:g}",
                    "",
                    f"{img[k, 0]:.2f}, {img[k, 1]:.2f} (via coords)",
                )
        out.print(cal)
    if p.other_tracks:
        out.print("other tracks: " + escape(", ".join(f"{n} ({c})" for c, n in p.other_tracks)))


def _notes(p: TrackerProject) -> None:
    for note in p.notes:
        err.print(f"note: {escape(note)}")


def run_import_tracker(
    *,
    project_file: Path,
    track: str | None,
    out_path: Path | None,
    list_only: bool,
) -> None:
    """The work of ``robocal import-tracker`` (options: :mod:`robocal.cli.tracker_import`)."""
    if out_path is None and not list_only:
        raise InputError("expected --out TRACK.csv (or --list to see the project)", source="--out")
    check_outputs([("--out", out_path)])
    project = read_tracker_project(project_file)
    if list_only:
        _notes(project)
        _list(project)
    if out_path is None:
        return
    export = export_tracker_track(project, track)
    write_tracker_csv(out_path, export)
    if not list_only:
        _notes(project)
    extra = f"; {export.dropped} outside the video clip left out" if export.dropped else ""
    ref = f", relative to track '{export.reference_frame}'" if export.reference_frame else ""
    out.print(
        escape(
            f"wrote {len(export.frame)} positions of track '{export.name}' (x, y in "
            f"{export.length_unit}{ref}) to {out_path}{extra}"
        )
    )
