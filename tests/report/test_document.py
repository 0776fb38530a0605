"""The report document renders to self-contained HTML and Markdown; figures are real PNGs."""

from __future__ import annotations

import base64
import re

import numpy as np

from robocal.report import Figure, Report, TableBlock, Text, write_report
from robocal.report.document import render_html, render_markdown
from robocal.report.plots import (
    plot_error_histogram,
    plot_frame_overlay,
    plot_parameter_errors,
    plot_paths,
    plot_residuals,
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
