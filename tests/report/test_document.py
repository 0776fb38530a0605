"""The report document renders to self-contained HTML and Markdown; figures are real PNGs."""

from __future__ import annotations

import base64
import re

import numpy as np
from matplotlib.figure import Figure as MplFigure

from robocal.report import Definitions, Figure, Group, Report, TableBlock, Text, write_report
from robocal.report.document import render_html, render_markdown
from robocal.report.plots import (
    place_labels,
    plot_error_histogram,
    plot_frame_overlay,
    plot_parameter_errors,
    plot_paths,
    plot_residuals,
    plot_sync,
)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _report(png: bytes) -> Report:
    r = Report("title <&>", "sub")
    r.section("parameters").add(
        Text("a note | with pipe", kind="note"),
        TableBlock(["name", "value"], [["d1", "290.1"], ["a|2", "270"]], caption="cap"),
        Figure(png, "a figure", "fig.png"),
    )
    return r


def test_html_is_self_contained_and_escaped(rng: np.random.Generator) -> None:
    png = plot_error_histogram(rng.random(50), rng.random(50) * 0.1, "errors")
    page = render_html(_report(png))
    assert "title &lt;&amp;&gt;" in page
    assert "<script" not in page
    assert not re.search(r"(src|href)=['\"]https?:", page)
    data = re.search(r'src="data:image/png;base64,([^"]+)"', page)
    assert data is not None
    assert base64.b64decode(data.group(1)) == png


def test_markdown_tables_and_figures(tmp_path, rng: np.random.Generator) -> None:
    png = plot_error_histogram(rng.random(20), rng.random(20), "e")
    md = render_markdown(_report(png))
    assert "| name | value |" in md
    assert "| a\\|2 | 270 |" in md
    assert "![a figure](figures/fig.png)" in md
    paths = write_report(_report(png), tmp_path / "out")
    assert (paths["figures"] / "fig.png").read_bytes() == png
    assert paths["html"].read_text().startswith("<!doctype html>")


def test_every_plot_is_a_png(rng: np.random.Generator) -> None:
    m = rng.normal(size=(40, 2)) * 100
    pngs = [
        plot_paths(m, m + 0.5, m + 0.01, ("x", "z"), "xz"),
        plot_residuals(
            np.arange(40.0),
            rng.normal(size=(40, 2)),
            rng.normal(size=(40, 2)) * 0.1,
            ("x", "z"),
            "res",
        ),
        plot_frame_overlay(
            rng.integers(0, 255, (60, 80)),
            {"marker": (m[:, :2] % 60, ["ok"] * 39 + ["uncertain"])},
            {"origin": (10.0, 20.0)},
            "frame",
        ),
        plot_parameter_errors(
            ["d1", "a2"], {"stick": [0.1, -0.2], "homography": [0.01, 0.0]}, [0.02, 0.03], "errors"
        ),
    ]
    for png in pngs:
        assert png.startswith(PNG_MAGIC)
        assert len(png) > 2000


def test_groups_and_definitions_render_in_both_forms(rng: np.random.Generator) -> None:
    png = plot_error_histogram(rng.random(20), rng.random(20), "e")
    r = Report("t")
    r.section("s").add(
        Group(
            [
                TableBlock(["a", "b"], [["1", "2"]], caption="left"),
                TableBlock(["c"], [["3"]], caption="right"),
                Figure(png, "in a group", "g.png"),
            ]
        ),
        Definitions([("RMS", "root mean square <mm>")], caption="terms"),
    )
    page = render_html(r, "figures")
    order = ['<div class="group"><div><div class="table">', ">left<", ">right<", "<figure", "<dl>"]
    where = [page.find(x) for x in order]
    assert -1 not in where, where
    assert where == sorted(where), where
    assert "<dt>RMS</dt><dd>root mean square &lt;mm&gt;</dd>" in page
    # every table scrolls in its own box; the figure opens at its anchor and links its file
    assert page.count('<div class="scroll"><table>') == 2
    assert '<figure id="fig-g"><a class="close" href="#">' in page
    assert '<a class="open" href="#fig-g"' in page
    assert 'href="figures/g.png"' in page
    assert 'href="figures/' not in render_html(r)  # no folder, no file links
    md = render_markdown(r)
    assert md.index("**left**") < md.index("**right**") < md.index("![in a group](figures/g.png)")
    assert "- **RMS**: root mean square <mm>" in md
    assert r.figures() == [r.sections[0].blocks[0].blocks[2]]


def test_labels_never_overlap_even_on_coincident_points() -> None:
    """Thirteen labels wider than the spacing of their 3×4 grid, two on the same point."""
    fig = MplFigure(figsize=(6.4, 4.8))
    ax = fig.subplots()
    ax.set_xlim(0, 400)
    ax.set_ylim(300, 0)
    uu, vv = np.meshgrid(150 + 36 * np.arange(4), 120 + 36 * np.arange(3))
    xy = np.column_stack([uu.ravel(), vv.ravel()])
    xy = np.vstack([xy, xy[5]])  # a second label on point 6
    boxes = place_labels(ax, xy, [f"point {i + 1}" for i in range(len(xy))])
    assert len(boxes) == len(xy)
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), (a, b)
    frame = ax.get_window_extent()
    assert all(frame.contains(b.x0, b.y0) and frame.contains(b.x1, b.y1) for b in boxes)


def test_sync_plot_is_a_png(rng: np.random.Generator) -> None:
    t = np.linspace(0, 5, 200)
    speed = 100 + 50 * np.sin(3 * t)
    png = plot_sync(t, speed, t + 0.01, speed + rng.normal(size=200), t - 2.5, np.cos(t), 0.3, "s")
    assert png.startswith(PNG_MAGIC)
    assert len(png) > 2000
