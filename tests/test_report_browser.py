"""The reports read in a real browser: headless Chromium (Debian's, through Playwright) opens
report.html of `scara reproduce` and of a tiny sweep. No console error, every image loaded, every
table-of-contents link resolves, a figure enlarges on click and closes, and a full-page screenshot
is written under the test's tmp dir."""

from __future__ import annotations

import pytest

from scara_control.experiments.reproduce import reproduce


@pytest.fixture(scope="module")
def reproduce_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    return reproduce(out, t_final=0.3, quiet=True, sensitivity=(1e-4, 2e-4, 5e-4)).report


@pytest.fixture(scope="module")
def sweep_report(tmp_path_factory):
    pytest.importorskip("pandas")
    pytest.importorskip("dask")
    from scara_control.experiments.sweep import load_sweep_text, run_sweep

    text = """
name = "browser"
[robot]
preset = "thesis"
[plant]
model = "rigid-body"
[[controllers]]
type = "SMC"
preset = "thesis"
[[controllers]]
type = "FSMC"
preset = "thesis"
[simulation]
t_final = 0.05
[sweep]
mode = "monte-carlo"
samples = 8
seed = 3
chunk_size = 8
metrics = ["max_abs_e", "peak_abs_u"]
[[sweep.parameters]]
key = "robot.payload"
distribution = "uniform"
low = 0.0
high = 2.0
"""
    out = tmp_path_factory.mktemp("sweep")
    run_sweep(load_sweep_text(text), out, local=True, quiet=True)
    return out / "report.html"


def _check(page, path, shot):
    page.goto(path.as_uri())
    page.wait_for_load_state("load")
    assert page.errors == []
    images = page.evaluate("Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.alt])")
    assert images, "no image in the report"
    bad = [alt for complete, width, alt in images if not complete or width <= 0]
    assert not bad, f"images not loaded: {bad}"
    links = page.evaluate("Array.from(document.querySelectorAll('nav.toc a')).map(a => a.getAttribute('href'))")
    assert links, "no table of contents"
    missing = page.evaluate("(ids) => ids.filter(h => !document.getElementById(h.slice(1)))", links)
    assert missing == [] and all(h.startswith("#") for h in links)
    # no request leaves the file: every src and href is a data: URI or an anchor
    external = page.evaluate("Array.from(document.querySelectorAll('[src], link[href]')).map(e => "
                             "e.getAttribute('src') || e.getAttribute('href')).filter(u => !u.startsWith('data:'))")
    assert external == []
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 10_000


def test_reproduce_report_in_a_browser(page, reproduce_report, tmp_path):
    _check(page, reproduce_report, tmp_path / "reproduce.png")
    first = page.text_content(".abstract")
    assert first.startswith("Of the thesis's 10 claims, checked on 4 cases")
    assert "smc_chatters" not in first and "position_order" not in first  # titles, not keys
    # click to enlarge: the figure becomes a fixed overlay (CSS :target), the close link ends it
    page.click("#fig-1 a.zoom")
    assert page.evaluate("getComputedStyle(document.getElementById('fig-1')).position") == "fixed"
    page.screenshot(path=str(tmp_path / "enlarged.png"))
    page.click("#fig-1 a.close")
    assert page.evaluate("getComputedStyle(document.getElementById('fig-1')).position") == "static"
    assert page.errors == []


def test_sweep_report_in_a_browser(page, sweep_report, tmp_path):
    _check(page, sweep_report, tmp_path / "sweep.png")
    text = page.text_content("body")
    assert "Medians with bootstrap 95 % confidence intervals" in text
    assert "Warnings on sample size" in text and "Paired comparisons on the same samples" in text
    assert page.text_content(".abstract").strip()
