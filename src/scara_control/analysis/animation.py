"""Animations of a run: the arm seen from above and from the side, written to ``.gif`` or ``.mp4``.

:func:`animate` writes the file; :func:`animation_frame` returns one frame as a static
``matplotlib.figure.Figure`` (for reports); :func:`frame_indices` says which samples become frames.
Figures are created without pyplot and never shown.

Each frame has two panels:

* **top view** (x-y): the reachable annulus ``|a1 - a2| <= r <= a1 + a2`` in light grey, the base,
  link 1 and link 2 as thick lines with their joints, the tool with a tick pointing along its
  yaw ``q1 + q2 + q4``, the reference tool path (forward kinematics of ``q_ref``) dashed and the
  path the tool actually took (the trail);
* **side view** (r-z, r = horizontal distance of the tool from the base axis): the column, the arm
  in its plane z = 0 (projected radially), the quill reaching down to the tool at ``z = -d3``
  (d3 is positive downward), the reference z as a dotted line, and the same two paths.

The title holds the run's label, the plant and the simulated time of the frame.

Timing: the samples are subsampled to ``round(fps * duration)`` frames spread evenly over the run
(first and last sample included), never more frames than samples. ``duration`` (the length of the
animation, s) defaults to the simulated length of the run, so it plays in real time, but then at
most :data:`MAX_FRAMES` frames are made (12 s at 25 fps): a longer run plays faster than real time.
An explicit ``duration`` is honoured as given.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import cbook
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.artist import Artist
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Wedge
from PIL import Image

from scara_control._validation import check_positive
from scara_control.model.kinematics import tool_pose
from scara_control.model.params import Robot

__all__ = ["animate", "animation_frame", "frame_indices", "ANIMATION_FORMATS", "ANIMATION_FIGSIZE", "MAX_FRAMES"]

ANIMATION_FORMATS = (".gif", ".mp4")
ANIMATION_FIGSIZE = (9.6, 4.8)
"""Figure size in inches; a frame is ``ANIMATION_FIGSIZE * dpi`` pixels (768 x 384 at dpi 80)."""
MAX_FRAMES = 300
"""Cap on the number of frames when ``duration`` is left to default (keeps files and render time small)."""

_TICK = 0.12  # length of the tool orientation tick, as a fraction of a1 + a2


# ---------------------------------------------------------------------------------------------- helpers
def _robot_of(result: Any, robot: Robot | None) -> Robot:
    """``robot`` if given, else the robot stored in ``result.meta["robot"]``, else ``Robot.thesis()``."""
    if robot is not None:
        if not isinstance(robot, Robot):
            raise ValueError(f"robot must be a Robot, got {type(robot).__name__}")
        return robot
    stored = result.meta.get("robot")
    if stored is None:
        return Robot.thesis()
    if not isinstance(stored, dict):
        raise ValueError(f"result.meta['robot'] must be a dict of Robot fields, got {type(stored).__name__}")
    fields = {k: tuple(v) if isinstance(v, list) else v for k, v in stored.items()}
    try:
        return Robot(**fields)
    except TypeError as exc:  # unknown field
        raise ValueError(f"result.meta['robot'] is not a valid Robot: {exc}") from None


def _check_nonempty(result: Any) -> None:
    if len(result) == 0:
        raise ValueError("result is empty (no samples): nothing to animate")


def frame_indices(result: Any, *, fps: float = 25, duration: float | None = None) -> np.ndarray:
    """Indices of the samples shown in the frames of an animation (see the module docstring).

    Parameters
    ----------
    result : Result
    fps : float
        Frames per second of the animation, > 0.
    duration : float, optional
        Length of the animation in s, > 0. Default: the simulated length of the run, with at most
        :data:`MAX_FRAMES` frames.

    Returns
    -------
    ndarray of int, shape (n_frames,)
        Non-decreasing; the first is 0, the last ``len(result) - 1``.
    """
    _check_nonempty(result)
    fps = check_positive("fps", fps)
    t = np.asarray(result.t, dtype=float)
    n = t.shape[0]
    span = float(t[-1] - t[0])
    if duration is None:
        n_frames = min(round(fps * span), MAX_FRAMES)
    else:
        n_frames = round(fps * check_positive("duration", duration))
    n_frames = int(min(max(n_frames, 1), n))
    if n_frames == 1:
        return np.zeros(1, dtype=int)
    times = np.linspace(t[0], t[-1], n_frames)
    hi = np.clip(np.searchsorted(t, times), 1, n - 1)
    lo = hi - 1
    idx = np.where(times - t[lo] <= t[hi] - times, lo, hi)
    idx[0], idx[-1] = 0, n - 1
    return idx.astype(int)


def _joint_positions(robot: Robot, q: np.ndarray) -> dict[str, np.ndarray]:
    """Elbow (x, y), tool (x, y, z, yaw) and tool radius r for every sample; NaN where q is not finite."""
    n = q.shape[0]
    good = np.all(np.isfinite(q), axis=1)
    pose = np.full((n, 4), np.nan)
    if np.any(good):
        pose[good] = tool_pose(robot, q[good])
    with np.errstate(invalid="ignore"):
        return {
            "ex": robot.a1 * np.cos(q[:, 0]),
            "ey": robot.a1 * np.sin(q[:, 0]),
            "x": pose[:, 0],
            "y": pose[:, 1],
            "z": pose[:, 2],
            "yaw": pose[:, 3],
            "r": np.hypot(pose[:, 0], pose[:, 1]),
        }


def _span(values: list[np.ndarray], lo: float, hi: float) -> tuple[float, float]:
    """[lo, hi] widened to contain the finite entries of ``values``."""
    finite = np.concatenate([v[np.isfinite(v)] for v in values])
    if finite.size:
        lo, hi = min(lo, float(finite.min())), max(hi, float(finite.max()))
    return lo, hi


class _FrameCanvas(FigureCanvasAgg):
    """An Agg canvas that draws the static parts of the figure once and then, per frame, only the
    artists that move (what blitting does on screen; ``Animation.save`` never blits).

    ``draw_idle`` does nothing: the figure is never shown, and every frame grabbed for the file is
    drawn explicitly by ``savefig``.
    """

    def __init__(self, figure: Figure, moving: list[Artist]) -> None:
        super().__init__(figure)
        self.moving = sorted(moving, key=lambda a: a.get_zorder())
        self._background: tuple[Any, Any] | None = None  # (renderer, saved region)

    def draw_idle(self, *args: Any, **kwargs: Any) -> None:  # signature of FigureCanvasBase.draw_idle
        pass

    def draw(self) -> None:
        renderer = self.get_renderer()
        if self._background is None or self._background[0] is not renderer:
            for a in self.moving:
                a.set_visible(False)
            try:
                super().draw()
            finally:
                for a in self.moving:
                    a.set_visible(True)
            self._background = (renderer, self.copy_from_bbox(self.figure.bbox))
        else:
            renderer.restore_region(self._background[1])
        for a in self.moving:
            self.figure.draw_artist(a)

    def print_raw(self, filename_or_obj: Any, *, metadata: Any = None, dpi: Any = None, facecolor: Any = None,
                  edgecolor: Any = None, orientation: Any = None, bbox_inches_restore: Any = None) -> None:
        # FigureCanvasAgg.print_raw calls FigureCanvasAgg.draw directly, bypassing the override above.
        # print_figure passes the other keywords to print methods defined outside matplotlib; it has
        # already applied them to the figure, so they are not needed here.
        if metadata is not None:
            raise ValueError("metadata not supported for raw/rgba")
        self.draw()
        with cbook.open_file_cm(filename_or_obj, "wb") as fh:
            fh.write(self.get_renderer().buffer_rgba())

    print_rgba = print_raw


class _GifWriter(PillowWriter):
    """``PillowWriter`` that reduces each frame to 256 colours with Pillow's fast octree as it is
    grabbed: about 5x faster than the median cut Pillow otherwise applies when writing the GIF."""

    def grab_frame(self, **savefig_kwargs: Any) -> None:
        super().grab_frame(**savefig_kwargs)
        frame = self._frames[-1]
        if frame.mode == "RGB":  # (RGBA frames, with transparency, are left to Pillow)
            self._frames[-1] = frame.quantize(256, method=Image.Quantize.FASTOCTREE)


class _Scene:
    """The figure of an animation and the artists updated per frame (line data only, no redraw of axes)."""

    def __init__(self, result: Any, robot: Robot, *, trail: bool, dpi: float = 100.0, fast: bool = False) -> None:
        self.t = np.asarray(result.t, dtype=float)
        self.trail = trail
        self.act = _joint_positions(robot, np.asarray(result.q, dtype=float))
        self.ref = _joint_positions(robot, np.asarray(result.q_ref, dtype=float))
        self.head = f"{result.label} ({result.meta.get('plant_model', '?')} plant)"
        reach = robot.a1 + robot.a2
        self.tick = _TICK * reach

        fig = Figure(figsize=ANIMATION_FIGSIZE, dpi=dpi)
        # Fixed layout (not "constrained"): the layout would otherwise be recomputed on every frame.
        gs = fig.add_gridspec(1, 2, width_ratios=(1.0, 1.15), left=0.07, right=0.98, bottom=0.11, top=0.88,
                              wspace=0.22)
        top = fig.add_subplot(gs[0, 0])
        side = fig.add_subplot(gs[0, 1])
        self.fig, self.top, self.side = fig, top, side

        # --- top view (static parts)
        inner = abs(robot.a1 - robot.a2)
        top.add_patch(Wedge((0.0, 0.0), reach, 0.0, 360.0, width=reach - inner, facecolor="0.92",
                            edgecolor="0.75", lw=0.6, gid="workspace"))
        lim = 1.12 * reach
        top.set_xlim(-lim, lim)
        top.set_ylim(-lim, lim)
        top.set_aspect("equal")
        top.set_xlabel("x [m]", fontsize=8)
        top.set_ylabel("y [m]", fontsize=8)
        top.set_title("top view", fontsize=9)
        top.tick_params(labelsize=7)
        top.grid(True, alpha=0.25)
        top.plot(self.ref["x"], self.ref["y"], "k--", lw=0.9, gid="reference_path", label="reference")
        top.plot([0.0], [0.0], "s", color="0.3", ms=9, zorder=4, gid="base")
        # --- top view (moving parts)
        self.trail_top, = top.plot([], [], color="C3", lw=1.0, gid="trail", label="tool path")
        self.arm, = top.plot([], [], "-", color="C0", lw=5.0, solid_capstyle="round", zorder=5, gid="arm")
        self.joints, = top.plot([], [], "o", color="0.15", ms=6, zorder=6, gid="joints")
        self.ref_top, = top.plot([], [], "x", color="k", ms=7, mew=1.5, zorder=6, gid="reference_tool")
        self.tool, = top.plot([], [], "o", color="C1", ms=7, mec="k", zorder=7, gid="tool")
        self.yaw, = top.plot([], [], "-", color="C1", lw=2.5, zorder=7, gid="tool_yaw")
        top.legend(fontsize=7, loc="lower left")

        # --- side view (static parts)
        d3_max = float(robot.q_max[2])
        z_lo, z_hi = _span([self.act["z"], self.ref["z"]], -d3_max, 0.0)
        z_pad = 0.08 * max(z_hi - z_lo, 0.05)
        z_floor = z_lo - z_pad
        side.set_xlim(-0.12 * reach, 1.1 * reach)
        side.set_ylim(z_floor, z_hi + 2.0 * z_pad)
        side.set_xlabel("r = distance from the base axis [m]", fontsize=8)
        side.set_ylabel("z [m]", fontsize=8)
        side.set_title("side view (quill d3 positive downward, z = -d3)", fontsize=9)
        side.tick_params(labelsize=7)
        side.grid(True, alpha=0.25)
        self.quill_top = z_hi + z_pad
        side.plot([0.0, 0.0], [z_floor, self.quill_top], "-", color="0.3", lw=8.0, solid_capstyle="butt",
                  gid="column")
        side.axhline(0.0, color="0.6", lw=0.6)
        side.plot(self.ref["r"], self.ref["z"], "k--", lw=0.9, gid="reference_path")
        # --- side view (moving parts)
        self.ref_z = side.axhline(np.nan, color="k", ls=":", lw=0.9, gid="reference_z")
        self.trail_side, = side.plot([], [], color="C3", lw=1.0, gid="trail")
        self.arm_side, = side.plot([], [], "-", color="C0", lw=5.0, solid_capstyle="round", gid="arm")
        self.quill, = side.plot([], [], "-", color="0.45", lw=4.0, solid_capstyle="butt", zorder=5, gid="quill")
        self.ref_side, = side.plot([], [], "x", color="k", ms=7, mew=1.5, zorder=6, gid="reference_tool")
        self.tool_side, = side.plot([], [], "o", color="C1", ms=7, mec="k", zorder=7, gid="tool")

        self.title = fig.text(0.5, 0.955, "", ha="center", va="center", fontsize=10)
        self.moving: list[Artist] = [
            self.trail_top, self.arm, self.joints, self.ref_top, self.tool, self.yaw, self.ref_z,
            self.trail_side, self.arm_side, self.quill, self.ref_side, self.tool_side, self.title,
        ]
        if fast:
            _FrameCanvas(fig, self.moving)
        else:
            FigureCanvasAgg(fig)

    def update(self, i: int) -> list[Artist]:
        a, f = self.act, self.ref
        x, y, z, yaw, r = a["x"][i], a["y"][i], a["z"][i], a["yaw"][i], a["r"][i]
        self.arm.set_data([0.0, a["ex"][i], x], [0.0, a["ey"][i], y])
        self.joints.set_data([0.0, a["ex"][i]], [0.0, a["ey"][i]])
        self.tool.set_data([x], [y])
        self.yaw.set_data([x, x + self.tick * np.cos(yaw)], [y, y + self.tick * np.sin(yaw)])
        self.ref_top.set_data([f["x"][i]], [f["y"][i]])
        self.arm_side.set_data([0.0, r], [0.0, 0.0])
        self.quill.set_data([r, r], [self.quill_top, z])
        self.tool_side.set_data([r], [z])
        self.ref_side.set_data([f["r"][i]], [f["z"][i]])
        self.ref_z.set_ydata([f["z"][i], f["z"][i]])
        if self.trail:
            self.trail_top.set_data(a["x"][: i + 1], a["y"][: i + 1])
            self.trail_side.set_data(a["r"][: i + 1], a["z"][: i + 1])
        self.title.set_text(f"{self.head}    t = {self.t[i]:6.3f} s")
        return self.moving


# ---------------------------------------------------------------------------------------------- public
def animation_frame(result: Any, index: int, *, robot: Robot | None = None, trail: bool = True) -> Figure:
    """One frame of :func:`animate` as a static figure: the arm at sample ``index`` of the run.

    Parameters
    ----------
    result : Result
    index : int
        Sample index; negative counts from the end (``-1`` is the last sample).
    robot : Robot, optional
        Default: the robot stored in ``result.meta["robot"]``, else ``Robot.thesis()``.
    trail : bool
        Draw the path the tool took up to this sample.

    Returns
    -------
    matplotlib.figure.Figure
        Artists carry gids (``"tool"``, ``"arm"``, ``"tool_yaw"``, ``"reference_path"``, ``"trail"``,
        ``"quill"``, ...) so they can be found again.
    """
    _check_nonempty(result)
    n = len(result)
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
        raise ValueError(f"index must be an integer, got {index!r}")
    if not -n <= index < n:
        raise ValueError(f"index {index} is out of range for a result with {n} samples")
    scene = _Scene(result, _robot_of(result, robot), trail=trail)
    scene.update(int(index) % n)
    return scene.fig


def animate(result: Any, path: str | Path, *, robot: Robot | None = None, fps: float = 25,
            duration: float | None = None, dpi: float = 80, trail: bool = True) -> Path:
    """Write an animation of a run (top and side view of the arm; see the module docstring).

    Parameters
    ----------
    result : Result
    path : str or Path
        Output file; the suffix picks the format: ``.gif`` (Pillow, always available) or ``.mp4``
        (needs ffmpeg on PATH). Parent folders are created.
    robot : Robot, optional
        Default: the robot stored in ``result.meta["robot"]``, else ``Robot.thesis()``.
    fps : float
        Frames per second, > 0. (GIF stores frame delays in 1/100 s; browsers slow down frames
        shorter than 0.02 s, so keep ``fps <= 50`` for GIFs.)
    duration : float, optional
        Length of the animation in s. Default: the run's simulated length (real time), with at
        most :data:`MAX_FRAMES` frames; see :func:`frame_indices`.
    dpi : float
        Resolution; a frame is ``ANIMATION_FIGSIZE * dpi`` pixels.
    trail : bool
        Draw the path the tool took so far.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        For an unsupported suffix, ``.mp4`` without ffmpeg, an empty result, a non-positive
        ``fps``, ``duration`` or ``dpi``, or a ``path`` that cannot be written (checked before
        rendering; the file appears only when complete).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_FORMATS:
        raise ValueError(f"unsupported animation format {path.suffix!r}: use {' or '.join(ANIMATION_FORMATS)}")
    idx = frame_indices(result, fps=fps, duration=duration)  # checks emptiness, fps and duration
    fps = float(fps)
    dpi = check_positive("dpi", dpi)
    if suffix == ".mp4":
        if not FFMpegWriter.isAvailable():
            raise ValueError("writing .mp4 needs ffmpeg on PATH; use .gif")
        writer = FFMpegWriter(fps=fps)
    else:
        writer = _GifWriter(fps=fps)
    robot = _robot_of(result, robot)
    tmp = _writable(path)  # before any figure exists: a bad path is one error, not a matplotlib warning too
    try:
        scene = _Scene(result, robot, trail=trail, dpi=dpi, fast=True)
        anim = FuncAnimation(scene.fig, scene.update, frames=[int(i) for i in idx], blit=False,
                             cache_frame_data=False, repeat=False)
        anim.save(tmp, writer=writer, dpi=dpi)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _writable(path: Path) -> Path:
    """Create ``path``'s folder and a temporary file beside it (same suffix, which picks the
    encoder), so that an unwritable destination fails before rendering, and an interrupted or
    failed render leaves no half-written file at ``path``. Returns the temporary file."""
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb"):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror or exc}") from None
    return tmp
