"""Shared fixtures: the thesis robot, a deliberately asymmetric robot, seeded random states."""

from __future__ import annotations

import numpy as np
import pytest

from scara_control.model.params import Robot


@pytest.fixture
def thesis_robot() -> Robot:
    return Robot.thesis()


@pytest.fixture
def odd_robot() -> Robot:
    """A robot with no symmetry or coincidence to hide sign or index errors."""
    return Robot(
        a1=0.47, a2=0.33, m1=9.1, m2=6.3, m3=1.7, m4=2.9,
        I1=0.21, I2=0.17, I3=0.031, I4=0.012, r1=0.19, r2=0.23, g=9.81, name="odd",
    )


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261214)


def random_q(robot: Robot, rng: np.random.Generator, n: int) -> np.ndarray:
    lo, hi = robot.limits
    return rng.uniform(lo, hi, size=(n, 4))


CROSSCHECK_ROBOTS = {
    "thesis": Robot.thesis(),
    "asymmetric": Robot(
        a1=0.62, a2=0.37, m1=9.3, m2=5.1, m3=1.7, m4=2.45,
        I1=0.41, I2=0.137, I3=0.0123, I4=0.0311, r1=0.19, r2=0.29, g=9.81,
        q_min=(-2.9, -2.2, 0.02, -3.0), q_max=(2.6, 2.4, 0.35, 2.8), name="asymmetric",
    ),
}
"""Robots for the Pinocchio and MuJoCo cross-checks: the thesis's and one without symmetries."""


def rel_error(diff: np.ndarray, ref: np.ndarray) -> float:
    """``|diff| / |ref|`` (2-norms), guarded against a zero reference."""
    return float(np.linalg.norm(diff) / max(np.linalg.norm(ref), 1e-300))


# ------------------------------------------------------------------------------ real-browser tests
CHROMIUM_CANDIDATES = ("/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome")
CHROMIUM_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync")
"""Flags for this closed network: without the background-networking ones Chromium keeps trying
(and failing) to reach Google's hosts."""


def _missing_browser(reason: str):
    """Skip with the reason on a developer's machine; fail under CI=true, where a browser must exist."""
    import os

    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        pytest.fail(f"CI=true but {reason}: .ci/run installs Debian's chromium and playwright")
    pytest.skip(reason)


@pytest.fixture(scope="session")
def chromium_path() -> str:
    """Path of a Chromium executable (Debian's ``chromium``: browser downloads are not available)."""
    import os
    import shutil

    if "SCARA_CHROMIUM" in os.environ:  # an explicit choice, checked as given
        path = os.environ["SCARA_CHROMIUM"] if os.path.exists(os.environ["SCARA_CHROMIUM"]) else None
    else:
        path = shutil.which("chromium") or next((p for p in CHROMIUM_CANDIDATES if os.path.exists(p)), None)
    if not path:
        _missing_browser("no Chromium found (apt-get install chromium, or set SCARA_CHROMIUM)")
    return path


@pytest.fixture(scope="session")
def browser(chromium_path):
    """A headless Chromium driven by Playwright, shared by the session's browser tests."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _missing_browser("playwright is not installed (pip install playwright)")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=chromium_path, args=list(CHROMIUM_ARGS))
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, tmp_path):
    """A fresh page; console errors and page errors are collected in ``page.errors`` (a list)."""
    context = browser.new_context(viewport={"width": 1400, "height": 900}, accept_downloads=True)
    pg = context.new_page()
    errors: list[str] = []
    pg.on("console", lambda msg: errors.append(f"console {msg.type}: {msg.text}") if msg.type == "error" else None)
    pg.on("pageerror", lambda exc: errors.append(f"page error: {exc}"))
    pg.errors = errors  # type: ignore[attr-defined]
    try:
        yield pg
    finally:
        context.close()
