"""Animations of a run: frame count and size of the GIF, the drawn geometry against forward
kinematics, the robot taken from the result's metadata, and the errors."""

from __future__ import annotations

import dataclasses
import io
import shutil

import numpy as np
import pytest
from PIL import Image

from scara_control import FuzzySMC, Result, Robot, SimOptions, ThesisDynamics, simulate, thesis_scenario
from scara_control.analysis.animation import (
    ANIMATION_FIGSIZE,
    MAX_FRAMES,
    animate,
    animation_frame,
    frame_indices,
)


@pytest.fixture(scope="module")
def run() -> Result:
    plant = ThesisDynamics(Robot.thesis())
    sc = thesis_scenario()
    return simulate(plant, FuzzySMC.thesis(plant), sc.reference, 0.5, options=SimOptions(dt=1e-3))


def _line(fig, panel: int, gid: str):
    lines = [ln for ln in fig.axes[panel].get_lines() if ln.get_gid() == gid]
    assert len(lines) == 1, f"expected one line with gid {gid!r} in panel {panel}"
    return np.asarray(lines[0].get_xdata(), float), np.asarray(lines[0].get_ydata(), float)


def _synthetic(n: int, dt: float, meta: dict | None = None) -> Result:
    """A result built by hand: a slow sweep of every joint, no simulation needed."""
    t = np.arange(n) * dt
    q = np.column_stack([0.3 * np.sin(t), 0.5 + 0.2 * np.cos(t), 0.1 + 0.01 * t / max(t[-1], 1.0), 0.1 * t])
    z = np.zeros_like(q)
    return Result(t=t, q=q, qd=z, q_ref=q, qd_ref=z, qdd_ref=z, u=z, s=z, k=z, meta=meta or {})


# ---------------------------------------------------------------------------------------------- GIF file
def test_gif_has_expected_frames_and_size(run, tmp_path):
    fps, dpi = 20, 60
    path = animate(run, tmp_path / "sub" / "run.gif", fps=fps, dpi=dpi)
    assert path == tmp_path / "sub" / "run.gif"
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.is_animated
        # 0.5 s of run in real time at 20 frames per second
        assert im.n_frames == round(fps * (run.t[-1] - run.t[0])) == 10
        assert im.size == (round(ANIMATION_FIGSIZE[0] * dpi), round(ANIMATION_FIGSIZE[1] * dpi))
        assert im.info["duration"] == 1000 // fps


def test_explicit_duration_sets_frame_count(run, tmp_path):
    path = animate(run, tmp_path / "run.gif", fps=8, duration=1.5, dpi=40, trail=False)
    with Image.open(path) as im:
        assert im.n_frames == 12


def test_gif_frames_match_a_full_redraw(run, tmp_path):
    """The animation draws only the moving artists over a cached background; a frame must look like
    the same instant drawn from scratch by ``animation_frame`` (up to the GIF's 256 colours)."""
    dpi = 50
    path = animate(run, tmp_path / "run.gif", fps=20, dpi=dpi)
    idx = frame_indices(run, fps=20)
    k = 6
    buf = io.BytesIO()
    animation_frame(run, int(idx[k])).savefig(buf, format="rgba", dpi=dpi)
    w, h = round(ANIMATION_FIGSIZE[0] * dpi), round(ANIMATION_FIGSIZE[1] * dpi)
    full = np.asarray(Image.frombuffer("RGBA", (w, h), buf.getbuffer(), "raw", "RGBA", 0, 1).convert("RGB"), float)
    with Image.open(path) as im:
        im.seek(k)
        frame = np.asarray(im.convert("RGB"), float)
    diff = np.abs(frame - full)
    assert diff.mean() < 2.0
    assert np.mean(diff.max(axis=2) > 40) < 0.001  # a neighbouring frame gives ~0.006


# ---------------------------------------------------------------------------------------------- geometry
@pytest.mark.parametrize("index", [0, 250, -1])
def test_frame_draws_the_tool_where_fk_puts_it(run, index):
    robot = Robot.thesis()
    q = run.q[index]
    T = robot.fk(q)
    x, y, z = T[:3, 3]
    fig = animation_frame(run, index)
    tx, ty = _line(fig, 0, "tool")
    np.testing.assert_allclose([tx[0], ty[0]], [x, y], atol=1e-12)
    # the arm: base, elbow at a1 along q1, tool
    ax_, ay_ = _line(fig, 0, "arm")
    np.testing.assert_allclose(ax_, [0.0, robot.a1 * np.cos(q[0]), x], atol=1e-12)
    np.testing.assert_allclose(ay_, [0.0, robot.a1 * np.sin(q[0]), y], atol=1e-12)
    # the yaw tick starts at the tool and points along the tool's x axis (first column of R)
    yx, yy = _line(fig, 0, "tool_yaw")
    direction = np.array([yx[1] - yx[0], yy[1] - yy[0]])
    np.testing.assert_allclose(direction / np.linalg.norm(direction), T[:2, 0], atol=1e-12)
    # side view: radius from the base axis and z = -d3
    rx, rz = _line(fig, 1, "tool")
    np.testing.assert_allclose([rx[0], rz[0]], [np.hypot(x, y), z], atol=1e-12)
    assert rz[0] == pytest.approx(-q[2])
    # the trail ends at the tool, with one point per sample so far
    trx, _ = _line(fig, 0, "trail")
    assert trx.shape[0] == (index % len(run)) + 1


def test_reference_path_is_fk_of_q_ref(run):
    robot = Robot.thesis()
    fig = animation_frame(run, 10)
    px, py = _line(fig, 0, "reference_path")
    T = robot.fk(run.q_ref)
    np.testing.assert_allclose(px, T[:, 0, 3], atol=1e-12)
    np.testing.assert_allclose(py, T[:, 1, 3], atol=1e-12)
    rx, rz = _line(fig, 1, "reference_path")
    np.testing.assert_allclose(rz, T[:, 2, 3], atol=1e-12)
    np.testing.assert_allclose(rx, np.hypot(T[:, 0, 3], T[:, 1, 3]), atol=1e-12)


def test_robot_rebuilt_from_saved_meta(run, tmp_path):
    odd = Robot(a1=0.47, a2=0.33, m1=9.1, m2=6.3, m3=1.7, m4=2.9, I1=0.21, I2=0.17, I3=0.031, I4=0.012,
                q_max=(2.5, 2.5, 0.3, 3.0), name="odd")
    res = dataclasses.replace(run, meta={**run.meta, "robot": odd.to_dict()})
    loaded = Result.load(res.save(tmp_path / "run.npz"))  # JSON turns the limit tuples into lists
    assert isinstance(loaded.meta["robot"]["q_max"], list)
    fig = animation_frame(loaded, 100)
    tx, ty = _line(fig, 0, "tool")
    np.testing.assert_allclose([tx[0], ty[0]], odd.fk(run.q[100])[:2, 3], atol=1e-12)
    # the grey annulus has the odd robot's radii
    (ws,) = [p for p in fig.axes[0].patches if p.get_gid() == "workspace"]
    assert ws.r == pytest.approx(odd.a1 + odd.a2)
    assert ws.width == pytest.approx(odd.a1 + odd.a2 - abs(odd.a1 - odd.a2))
    # an explicit robot wins over the metadata; no metadata falls back to the thesis robot
    thesis = Robot.thesis()
    for res_, robot in ((loaded, thesis), (dataclasses.replace(run, meta={}), None)):
        tx, ty = _line(animation_frame(res_, 100, robot=robot), 0, "tool")
        np.testing.assert_allclose([tx[0], ty[0]], thesis.fk(run.q[100])[:2, 3], atol=1e-12)


def test_bad_robot_meta_is_a_value_error(run):
    res = dataclasses.replace(run, meta={**run.meta, "robot": {"a1": 0.5, "wheels": 4}})
    with pytest.raises(ValueError, match="meta\\['robot'\\]"):
        animation_frame(res, 0)


# ---------------------------------------------------------------------------------------------- frames
def test_frame_indices_real_time_and_cap():
    res = _synthetic(401, 0.01)  # 4 s
    idx = frame_indices(res, fps=25)
    assert idx.shape == (100,)
    assert idx[0] == 0 and idx[-1] == 400
    assert np.all(np.diff(idx) > 0)
    long = _synthetic(60_001, 1e-3)  # 60 s: real time would be 1500 frames
    assert frame_indices(long, fps=25).shape == (MAX_FRAMES,)
    assert frame_indices(long, fps=25, duration=20.0).shape == (500,)  # explicit duration is honoured
    # never more frames than samples
    assert frame_indices(_synthetic(5, 0.5), fps=25).shape == (5,)
    assert frame_indices(_synthetic(1, 0.5), fps=25).tolist() == [0]


# ---------------------------------------------------------------------------------------------- errors
def test_errors(run, tmp_path):
    with pytest.raises(ValueError, match="unsupported animation format '.avi'"):
        animate(run, tmp_path / "run.avi")
    for fps in (0, -5, float("nan")):
        with pytest.raises(ValueError, match="fps"):
            animate(run, tmp_path / "run.gif", fps=fps)
    with pytest.raises(ValueError, match="duration"):
        animate(run, tmp_path / "run.gif", duration=0.0)
    with pytest.raises(ValueError, match="dpi"):
        animate(run, tmp_path / "run.gif", dpi=0)
    empty = _synthetic(3, 0.1)
    empty = dataclasses.replace(empty, **{f: getattr(empty, f)[:0] for f in ("t", "q", "qd", "q_ref", "qd_ref",
                                                                              "qdd_ref", "u", "s", "k")})
    with pytest.raises(ValueError, match="empty"):
        animate(empty, tmp_path / "run.gif")
    with pytest.raises(ValueError, match="empty"):
        animation_frame(empty, 0)
    with pytest.raises(ValueError, match="out of range"):
        animation_frame(run, len(run))
    assert not list(tmp_path.iterdir())  # nothing written on error


def test_mp4(run, tmp_path):
    path = tmp_path / "run.mp4"
    if shutil.which("ffmpeg") is None:
        with pytest.raises(ValueError, match="writing .mp4 needs ffmpeg on PATH; use .gif"):
            animate(run, path)
        assert not path.exists()
    else:
        animate(run, path, fps=10, dpi=40)
        assert path.stat().st_size > 0
