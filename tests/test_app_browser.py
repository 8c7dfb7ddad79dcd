"""``scara app`` in a real browser: the server (``scara app --port P --no-browser``, a subprocess
on a free loopback port) driven by Playwright through Debian's Chromium (fixtures in conftest.py).

What the page shows is read from the page: the metrics table's cells carry their full-precision
values (``data-value``), the plots' data come from the browser's Bokeh document
(``Bokeh.documents[0].get_model_by_name``). Every test ends with no console errors and a
screenshot in its tmp dir (also at ``$SCARA_APP_SCREENSHOT`` if set: how docs/img/app.png is made).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import socket
import statistics
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
import tomli_w

from scara_control.app import state as S
from scara_control.app.run import SHOWN_METRICS
from scara_control.cli import main
from scara_control.experiments.config import load_config
from scara_control.metrics import compute_metrics
from scara_control.model.params import JOINT_NAMES
from scara_control.sim.result import Result

pytestmark = pytest.mark.slow
pytest.importorskip("panel")

RUN_TIMEOUT_MS = 60_000


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class App(str):
    """The page's URL, with the server's log file (``.log``) for failure messages."""

    log: object


@pytest.fixture(scope="module")
def app_url(tmp_path_factory, chromium_path):
    """A running ``scara app`` on a free loopback port; stopped (by its pid) after the module."""
    port = _free_port()
    log = tmp_path_factory.mktemp("app-server") / "server.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "scara_control.cli", "app", "--port", str(port),
                                 "--no-browser"], stdout=fh, stderr=subprocess.STDOUT)
    url = App(f"http://127.0.0.1:{port}/")
    url.log = log
    try:
        deadline = time.monotonic() + 240  # the first start on a machine may compile the kernels
        while True:
            if proc.poll() is not None:
                pytest.fail(f"scara app exited with {proc.returncode}: {log.read_text()}")
            try:
                with urllib.request.urlopen(url, timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"scara app did not answer on {url}: {log.read_text()}")
            time.sleep(0.5)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


# ---------------------------------------------------------------------------------------- reading the page
def _run_number(page) -> int:
    return int(page.locator(".scara-status").get_attribute("data-run"))


def _wait_run(page, after: int) -> int:
    """Wait until a run newer than ``after`` is shown and nothing is pending; its number."""
    deadline = time.monotonic() + RUN_TIMEOUT_MS / 1000
    while time.monotonic() < deadline:
        n = _run_number(page)
        if n > after and page.locator(".scara-busy").get_attribute("data-busy") == "0":
            return n
        time.sleep(0.05)
    status = page.locator(".scara-status").inner_text()
    raise AssertionError(f"no run after #{after} within {RUN_TIMEOUT_MS} ms: {status}")


def _open(page, url: App) -> None:
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page.goto(url)
    try:
        page.wait_for_selector("span.scara-status[data-state='ok']", timeout=RUN_TIMEOUT_MS)
    except PlaywrightTimeout:
        tail = url.log.read_text()[-3000:]
        raise AssertionError(f"the page showed no run; the server's log ends with:\n{tail}") from None
    _wait_run(page, 0)


def _metrics(page) -> dict[tuple[str, str, str], float]:
    cells = page.locator("td[data-key]").evaluate_all(
        "els => els.map(e => [e.dataset.key, e.dataset.joint, e.dataset.run, e.dataset.value])")
    return {(k, j, r): float(v) for k, j, r, v in cells}


def _data(page, name: str) -> np.ndarray:
    ys = page.evaluate("(n) => Array.from(Bokeh.documents[0].get_model_by_name(n).data.y)", name)
    return np.array([np.nan if v is None else v for v in ys], dtype=float)


def _set(page, css: str, value: float) -> None:
    box = page.locator(f".{css} input")
    box.fill(repr(value))
    box.press("Enter")


def _finish(page, tmp_path, name: str) -> None:
    """No console errors; a screenshot in the test's tmp dir (and at $SCARA_APP_SCREENSHOT)."""
    shot = tmp_path / f"{name}.png"
    page.screenshot(path=str(shot), full_page=True)
    assert shot.stat().st_size > 50_000
    target = os.environ.get("SCARA_APP_SCREENSHOT")
    if target and name == "pin":
        shutil.copyfile(shot, target)
    assert page.errors == []


# ---------------------------------------------------------------------------------------- the tests
def test_a_gain_change_updates_the_metrics_and_the_plots(page, app_url, tmp_path):
    _open(page, app_url)
    before, u_before = _metrics(page), _data(page, "src-u-q2")
    n = _run_number(page)
    _set(page, "w-controllers-0-Q-1", 12.0)  # Q of joint q2: 30 -> 12
    _wait_run(page, n)
    # the run's number, metrics and plot data reach the browser as separate patches: under load the
    # plot's data has been seen to arrive after the number (2 of 20 runs); wait for it, 10 s at most
    deadline = time.monotonic() + 10
    while np.array_equal(_data(page, "src-u-q2"), u_before) and time.monotonic() < deadline:
        time.sleep(0.05)
    after, u_after = _metrics(page), _data(page, "src-u-q2")
    assert after[("tv_per_s", "q2", "current")] != before[("tv_per_s", "q2", "current")]
    assert after[("control_energy", "q2", "current")] != before[("control_energy", "q2", "current")]
    assert u_after.size > 100 and not np.array_equal(u_after, u_before)
    # The arm views follow the time slider: the last frame puts the tool at the run's end.
    page.locator(".w-player button.last").click()
    deadline = time.monotonic() + 10
    while page.locator(".scara-frame").get_attribute("data-frame") in ("0", None) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert int(page.locator(".scara-frame").get_attribute("data-frame")) > 50
    _finish(page, tmp_path, "gain")


def _cli_error_line(raw: dict, tmp_path, monkeypatch, capsys) -> str:
    work = tmp_path / "cli"
    work.mkdir(exist_ok=True)
    monkeypatch.chdir(work)
    (work / S.SOURCE).write_text(tomli_w.dumps(raw))
    capsys.readouterr()
    assert main(["simulate", S.SOURCE, "--quiet"]) == 2
    return capsys.readouterr().err.strip()


def test_a_negative_gain_shows_the_clis_message_beside_it_and_the_plots_stay(page, app_url, tmp_path,
                                                                           monkeypatch, capsys):
    _open(page, app_url)
    before, e_before = _metrics(page), _data(page, "src-e-q1")
    n = _run_number(page)
    _set(page, "w-controllers-0-Q-1", -1.0)
    message = page.locator(".scara-error[data-path='controllers[0].Q']")
    message.wait_for(timeout=RUN_TIMEOUT_MS)
    bad = S.AppState()
    bad.gains["Q"] = (35.0, -1.0, 33.0, 10.0)  # what the page's widgets now say
    expected = _cli_error_line(bad.to_raw(), tmp_path, monkeypatch, capsys)
    assert expected == "scara: error: scara-app.toml: controllers[0].Q: Q[1] must be positive, got -1.0"
    assert message.inner_text().strip() == expected
    # the message sits right under the row of Q inputs, and the last good run stays on screen
    q_row, box = page.locator(".w-controllers-0-Q-0").bounding_box(), message.bounding_box()
    assert 0 <= box["y"] - (q_row["y"] + q_row["height"]) < 30 and abs(box["x"] - q_row["x"]) < 30
    assert page.locator(".scara-status").get_attribute("data-state") == "error"
    assert _run_number(page) == n
    assert _metrics(page) == before
    np.testing.assert_array_equal(_data(page, "src-e-q1"), e_before)
    # a good value again: the message goes, a new run comes
    _set(page, "w-controllers-0-Q-1", 20.0)
    n = _wait_run(page, n)
    assert page.locator(".scara-error").count() == 0
    # an unreachable pose: a circle reaching past a1 + a2 = 0.9 m
    page.locator(".w-reference-type select").select_option("cartesian-circle")
    n = _wait_run(page, n)
    good = _metrics(page)
    _set(page, "w-circle-radius", 0.5)
    message = page.locator(".scara-error[data-path='reference']")
    message.wait_for(timeout=RUN_TIMEOUT_MS)
    bad.gains["Q"], bad.reference = (35.0, 20.0, 33.0, 10.0), "cartesian-circle"
    bad.circle = {**bad.circle, "radius": 0.5}
    expected = _cli_error_line(bad.to_raw(), tmp_path / "cli", monkeypatch, capsys)
    assert "unreachable" in expected and message.inner_text().strip() == expected
    row, box = page.locator(".w-circle-x").bounding_box(), message.bounding_box()
    assert 0 <= box["y"] - (row["y"] + row["height"]) < 30
    assert _run_number(page) == n and _metrics(page) == good
    _finish(page, tmp_path, "negative")


def test_pin_a_run_and_see_two_traces(page, app_url, tmp_path):
    _open(page, app_url)
    fsmc_u, fsmc_m = _data(page, "src-u-q1"), _metrics(page)
    page.locator(".w-pin button").click()
    page.wait_for_selector("tr.pinned td[data-key]", timeout=RUN_TIMEOUT_MS)
    n = _run_number(page)
    page.locator(".w-controller-type select").select_option("SMC")  # the thesis's sign-law SMC
    _wait_run(page, n)
    pinned, current = _data(page, "src-pin-u-q1"), _data(page, "src-u-q1")
    np.testing.assert_array_equal(pinned, fsmc_u)  # the pinned trace is the FSMC run
    assert current.size > 100 and not np.array_equal(current, pinned)
    m = _metrics(page)
    for j in JOINT_NAMES:
        assert m[("tv_per_s", j, "pinned")] == fsmc_m[("tv_per_s", j, "current")]
    assert m[("hf_power_fraction", "q1", "current")] > 0.5  # the sign law chatters ...
    assert page.locator(".badge").get_attribute("data-level") == "chattering"
    sentence = page.locator(".scara-sentence").inner_text()
    assert "SMC (SMC) on the thesis plant" in sentence
    assert "FSMC (FuzzySMC)" in page.locator(".scara-pinned-sentence").inner_text()
    # both traces are drawn: two line renderers with data in the same figure
    drawn = page.evaluate("""() => { const f = Bokeh.documents[0].get_model_by_name('fig-u-q1');
        return f.renderers.filter(r => r.data_source.data.y.length > 0).length }""")
    assert drawn == 2
    # the arm views at t = 0.8 s, mid-way through the motion (frames at 25 per second)
    page.locator(".w-player input[type=range]").fill("20")
    page.wait_for_selector(".scara-frame[data-frame='20']", timeout=10_000)
    _finish(page, tmp_path, "pin")


def test_downloaded_toml_runs_in_scara_simulate_with_the_pages_metrics(page, app_url, tmp_path, monkeypatch):
    _open(page, app_url)
    n = _run_number(page)
    page.locator(".w-gravity input").check()  # FSMC with gravity compensation, and a 1.5 kg payload
    n = _wait_run(page, n)
    _set(page, "w-robot-payload", 1.5)
    _wait_run(page, n)
    shown = _metrics(page)
    with page.expect_download() as info:
        page.locator(".w-download-toml button").click()
    toml = tmp_path / S.SOURCE
    info.value.save_as(toml)
    with page.expect_download() as info:
        page.locator(".w-download-npz button").click()
    npz = tmp_path / "page.npz"
    info.value.save_as(npz)

    monkeypatch.chdir(tmp_path)
    assert main(["simulate", S.SOURCE, "--out", "out", "--quiet"]) == 0
    exp = load_config(toml)
    assert exp.controllers[0].gravity and exp.robot.m4 == pytest.approx(4.5)
    cli = compute_metrics(Result.load(tmp_path / "out" / "FSMC.npz"), exp.metrics)
    for key, _label in SHOWN_METRICS:
        for j, jn in enumerate(JOINT_NAMES):
            page_value, cli_value = shown[(key, jn, "current")], float(cli[key][j])
            assert math.isclose(page_value, cli_value, rel_tol=1e-9, abs_tol=1e-300), (key, jn)
    page_result, cli_result = Result.load(npz), Result.load(tmp_path / "out" / "FSMC.npz")
    np.testing.assert_array_equal(page_result.u, cli_result.u)
    np.testing.assert_array_equal(page_result.q, cli_result.q)
    _finish(page, tmp_path, "download")


def test_change_to_plot_latency(page, app_url, tmp_path):
    """Ten gain changes, each timed in the browser from the input's change event to the torque
    plot's new data being painted (two animation frames after the data arrive). Recorded, not
    asserted: speed is measured, not tested (the median is in the report and docs/app.md)."""
    _open(page, app_url)
    box = page.locator(".w-controllers-0-Q-1 input")
    box.evaluate("el => el.addEventListener('change', () => { window.__t0 = performance.now(); })")
    page.evaluate("""() => { const s = Bokeh.documents[0].get_model_by_name('src-u-q2');
        s.properties.data.change.connect(() => requestAnimationFrame(() => requestAnimationFrame(() => {
            window.__lat = performance.now() - window.__t0; }))); }""")
    times = []
    for i in range(10):
        page.evaluate("() => { window.__lat = null; }")
        n = _run_number(page)
        box.fill(repr(20.0 + i))
        box.press("Enter")
        page.wait_for_function("() => window.__lat !== null", timeout=RUN_TIMEOUT_MS)
        times.append(page.evaluate("() => window.__lat"))
        _wait_run(page, n)
    record = {"latencies_ms": times, "median_ms": statistics.median(times), "cpu": _cpu(), "load": os.getloadavg()}
    (tmp_path / "latency.json").write_text(json.dumps(record, indent=2))
    print(f"\nchange-to-plot latency, 10 changes: median {record['median_ms']:.0f} ms, "
          f"min {min(times):.0f}, max {max(times):.0f} ms; {record['cpu']}; load {record['load']}")
    assert len(times) == 10 and all(t > 0 for t in times)
    _finish(page, tmp_path, "latency")


def _cpu() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"
