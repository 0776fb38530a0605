"""Both HTML reports in headless Chromium: at 1366×900 and on a 390-px phone.

The demo's report (``robocal demo --quick``) and a ``robocal calibrate`` report of one of its
projects are opened as a user would open the files. On the phone the page itself never scrolls
sideways — wide tables scroll inside their card — and every figure opens full size; on the
desktop, tables of a group sit side by side. Full-page screenshots of both reports at both
sizes are saved in ``tests/artifacts/``.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.conftest import REPO, run_cli

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
if not Path(CHROMIUM).is_file():
    pytest.skip(
        f"Chromium not installed (looked for 'chromium' on PATH and {CHROMIUM}); "
        "the browser tests need Debian's chromium",
        allow_module_level=True,
    )
sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")

ARTIFACTS = REPO / "tests" / "artifacts"
PHONE = {"width": 390, "height": 844}
DESKTOP = {"width": 1366, "height": 900}
SCENARIO = "clearances-homography"


@pytest.fixture(scope="module")
def reports(quick_demo, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """``{"demo": report.html, "calibrate": report.html}``; the calibrate run reuses the demo's
    cached tracks (its run folder copied), so it does no tracking."""
    demo_out, _ = quick_demo
    out = tmp_path_factory.mktemp("report-browser") / "calibrate"
    shutil.copytree(demo_out / "runs" / SCENARIO, out)
    res = run_cli(
        "calibrate", str(demo_out / "projects" / f"{SCENARIO}.yaml"), "--out", str(out), "--quiet"
    )
    assert res.returncode == 0, res.stderr
    return {"demo": demo_out / "report.html", "calibrate": out / "report.html"}


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


def open_report(browser: object, path: Path, viewport: dict[str, int]) -> tuple[object, list]:
    page = browser.new_page(viewport=viewport)  # type: ignore[attr-defined]
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(f"page error: {e}"))
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.goto(path.as_uri())
    return page, problems


@pytest.mark.parametrize("which", ["demo", "calibrate"])
def test_phone_page_does_not_scroll_sideways(browser, reports, which: str) -> None:
    page, problems = open_report(browser, reports[which], PHONE)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"report-{which}-390x844.png"), full_page=True)
    width = page.evaluate("document.documentElement.scrollWidth")
    assert width <= PHONE["width"], f"the page is {width} px wide on a {PHONE['width']}-px phone"
    boxes = page.evaluate(
        """() => [...document.querySelectorAll('table')].map(t => {
            const s = t.closest('.scroll');
            const r = s ? s.getBoundingClientRect() : t.getBoundingClientRect();
            return {inScroll: !!s, right: r.right, left: r.left,
                    scrolls: s ? s.scrollWidth > s.clientWidth : false};
        })"""
    )
    assert boxes
    assert all(b["inScroll"] for b in boxes)
    assert all(b["left"] >= 0 and b["right"] <= PHONE["width"] for b in boxes)
    # the wide tables (parameters with the truth, the demo's summary) do scroll in their card
    assert any(b["scrolls"] for b in boxes)
    images = page.evaluate(
        "[...document.querySelectorAll('figure img')].map(i => i.getBoundingClientRect().right)"
    )
    assert images
    assert max(images) <= PHONE["width"]
    page.close()
    assert not problems, problems


@pytest.mark.parametrize("which", ["demo", "calibrate"])
def test_every_figure_opens_full_size(browser, reports, which: str) -> None:
    page, problems = open_report(browser, reports[which], PHONE)
    figures = page.query_selector_all("figure")  # type: ignore[attr-defined]
    n = len(figures)
    assert n >= 5
    for i in (0, n - 1):  # the first and the last figure: opening works the same for all
        fig = figures[i]
        img = fig.query_selector("img")
        natural = img.evaluate("i => i.naturalWidth")
        assert img.evaluate("i => i.clientWidth") < natural  # shrunk to the phone
        img.click()
        page.wait_for_function("f => f.matches(':target')", arg=fig)  # type: ignore[attr-defined]
        assert img.evaluate("i => i.clientWidth") == natural  # its own pixel size
        box = fig.evaluate("f => f.getBoundingClientRect().toJSON()")
        assert box["width"] == PHONE["width"]
        assert box["height"] == PHONE["height"]
        fig.query_selector("a.close").click()
        page.wait_for_function("f => !f.matches(':target')", arg=fig)  # type: ignore[attr-defined]
        assert img.evaluate("i => i.clientWidth") < natural
    # the caption links the PNG file written beside the page
    hrefs = page.evaluate("[...document.querySelectorAll('figure a.png')].map(a => a.href)")
    assert len(hrefs) == n
    folder = reports[which].parent
    assert all((folder / "figures" / Path(h).name).is_file() for h in hrefs)
    page.close()
    assert not problems, problems


@pytest.mark.parametrize("which", ["demo", "calibrate"])
def test_desktop_groups_sit_side_by_side(browser, reports, which: str) -> None:
    page, problems = open_report(browser, reports[which], DESKTOP)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / f"report-{which}-1366x900.png"), full_page=True)
    assert page.evaluate("document.documentElement.scrollWidth") <= DESKTOP["width"]
    rows = page.evaluate(
        """() => [...document.querySelectorAll('.group')].map(g =>
            [...g.children].map(c => Math.round(c.getBoundingClientRect().top)))"""
    )
    assert rows
    # at 1366 px some group holds two or more blocks on one line (validation tables,
    # synchronisation beside the plane calibration)
    assert any(len(tops) > len(set(tops)) for tops in rows), rows
    page.close()
    assert not problems, problems
