"""The best brachiator in motion: a GIF, or an MP4 through the imageio-ffmpeg package's own ffmpeg.

Frames are taken from `simulate(best.json, record=True)` at a fixed frame
rate (the recorded sample nearest each frame time), for the whole run or its
first `seconds`; the camera is on the current handhold and moves with each
grab. Each frame shows the time, the swings done and the distance so far (x
of the current handhold minus the first, docs/model.md, Measures). The
frame is `width` pixels wide and half as high, the drawing scaled with it.
"""

from __future__ import annotations

import io
import itertools
import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from .. import runs
from .data import RunData
from .geometry import stick_points

#: The drawing's size in inches; a frame `width` pixels wide is drawn at width / 6 dots per inch.
FIGSIZE = (6.0, 3.0)
#: Frame widths allowed [px]: a multiple of 4, so that the height (half) is even, as H.264's 4:2:0 needs.
WIDTH_RANGE = (160, 3840)
FORMATS = ("gif", "mp4")


class AnimationError(ValueError):
    """An animation that cannot be made as asked: a bad fps, width or length, or MP4 without imageio-ffmpeg."""


def frame_rows(t: np.ndarray, *, fps: float, seconds: float | None = None) -> np.ndarray:
    """Indices of the trajectory samples shown, one per frame, for the first `seconds` of the run (None:
    all of it)."""
    end = float(t[-1]) if seconds is None else min(float(t[-1]), float(seconds))
    times = np.arange(0.0, end + 1e-9, 1.0 / fps)
    hi = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    lo = hi - 1
    return np.where(np.abs(t[lo] - times) <= np.abs(t[hi] - times), lo, hi)  # the nearest sample


def check_options(*, fps: float, width: int, seconds: float | None, fmt: str = "gif") -> None:
    """AnimationError unless fps, width and seconds can make an animation in format `fmt`."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (0 < fps <= 120):
        raise AnimationError(f"fps must be a number in (0, 120], got {fps!r}")
    if isinstance(width, bool) or not isinstance(width, (int, np.integer)) or not (
            WIDTH_RANGE[0] <= width <= WIDTH_RANGE[1] and width % 4 == 0):
        raise AnimationError(f"width must be a whole number of pixels in [{WIDTH_RANGE[0]}, {WIDTH_RANGE[1]}], "
                             f"a multiple of 4 (the height is half of it, even for H.264), got {width!r}")
    if seconds is not None and not (isinstance(seconds, (int, float)) and 0 < seconds < float("inf")):
        raise AnimationError(f"seconds must be a positive number (or None: the whole run), got {seconds!r}")
    if fmt not in FORMATS:
        raise AnimationError(f"unknown animation format {fmt!r} (known: {', '.join(FORMATS)})")
    if fmt == "mp4":
        ffmpeg_exe()


def ffmpeg_exe() -> str:
    """The ffmpeg that the imageio-ffmpeg package bundles; AnimationError in one line without the package."""
    try:
        import imageio_ffmpeg
    except ImportError:
        raise AnimationError("MP4 needs the imageio-ffmpeg package (its bundled ffmpeg): "
                             "pip install 'brachiate[video]'") from None
    return imageio_ffmpeg.get_ffmpeg_exe()


def _paletted(frames) -> list[Image.Image]:
    """The RGB frames (any iterable) on one 256-colour palette: the first frame's colours (the figure's few,
    with their antialiased shades), pure white among them, each pixel on its nearest (exactly, not PIL's
    estimate). Frames are taken one at a time, so only the paletted ones (a byte a pixel) are held."""
    frames = iter(frames)
    f0 = next(frames)
    first = Image.fromarray(f0).quantize(colors=255)
    colours = np.array(first.getpalette()[: 3 * 255], dtype=np.int64).reshape(-1, 3)
    colours = np.vstack([colours, [255, 255, 255]])
    palette = colours.astype(np.uint8).ravel().tolist()
    out = []
    lut = np.full(1 << 24, -1, dtype=np.int16)  # RGB code -> palette index, filled as colours appear
    for f in itertools.chain([f0], frames):
        code = (f[:, :, 0].astype(np.int32) << 16) | (f[:, :, 1].astype(np.int32) << 8) | f[:, :, 2]
        index = lut[code]
        new = index < 0
        if new.any():
            values = np.unique(code[new]).astype(np.int64)
            rgb = np.stack([values >> 16, (values >> 8) & 255, values & 255], axis=1)
            lut[values] = ((rgb[:, None, :] - colours[None, :, :]) ** 2).sum(axis=2).argmin(axis=1)
            index = lut[code]
        im = Image.fromarray(index.astype(np.uint8), mode="P")
        im.putpalette(palette)
        out.append(im)
    return out


def _write_mp4(frames, shape: tuple[int, int], fps: float, path: Path) -> None:
    """H.264 (yuv420p) by imageio-ffmpeg's ffmpeg, frames streamed as they are drawn; no timestamps, version
    tags or threads that vary (the same frames, the same bytes). Written beside `path`, renamed onto it."""
    import imageio_ffmpeg

    ffmpeg_exe()
    h, w = shape
    runs.make_dirs(path.parent)
    runs.file_op("write", path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".mp4")
    os.close(fd)
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (w, h), fps=fps, codec="libx264", quality=None, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-crf", "20", "-preset", "fast", "-threads", "1", "-map_metadata", "-1",
                           "-fflags", "+bitexact", "-flags:v", "+bitexact"])
        writer.send(None)
        for f in frames:
            writer.send(np.ascontiguousarray(f))
        writer.close()
        os.chmod(tmp, 0o666 & ~runs._umask())  # as every file written is (mkstemp makes it 0600)
        runs.file_op("rename", path)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def animate(run: RunData, out: Path, *, fps: float = 15.0, seconds: float | None = 10.0, width: int = 640,
            formats: tuple[str, ...] = ("gif",), on_frame=None) -> list[Path]:
    """Write ``OUT.gif`` and/or ``OUT.mp4`` (`formats`; `out` is the path without the suffix) of the best
    brachiator; return the files written.

    `seconds`: the first seconds of the run, None for all of it. `width`: the frame's width in pixels (the
    height is half); the defaults are the report's preview GIF. AnimationError for options that cannot be
    made, MP4 without imageio-ffmpeg included, before anything is drawn. `on_frame(done, total)`, if given, is
    told of each frame drawn (the command's progress).

    The camera holds still on the current handhold through a swing and moves
    on with each grab, so within a swing only the body and the caption are
    drawn anew over the frame's saved background (blitting): faster than
    drawing every frame whole, which the axes' labels made slow (docs/speed.md,
    "Why the code is shaped as it is").
    """
    for fmt in formats or ("",):
        check_options(fps=fps, width=width, seconds=seconds, fmt=fmt)
    res = run.best_result
    tr = res.trajectory
    body = run.config.body
    rows = frame_rows(tr.t, fps=fps, seconds=seconds)
    pts = stick_points(tr.hold, tr.phi_s, tr.theta, tr.phi_f, body.arm_length, body.torso_length)
    holds = np.array([float(tr.hold[0])] + [g.x for g in res.grabs])
    dpi = width / FIGSIZE[0]
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # here: the report's player needs none of it
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIGSIZE, dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.17, 0.88, 0.73))  # fixed: a layout engine would rerun every frame
    ax.axhline(0.0, color="0.3", lw=3)
    ax.scatter(holds, np.zeros_like(holds), marker="v", s=40, color="k", zorder=4)
    (support,) = ax.plot([], [], color="C0", lw=2.5, animated=True)
    (free,) = ax.plot([], [], color="C9", lw=2.5, animated=True)
    (torso,) = ax.plot([], [], color="C1", lw=5, animated=True)
    # the caption in one monospace line: its time, which changes every frame, drawn with the body; its swing
    # and distance, which change with the handhold, in the background (drawing text is most of a frame's cost)
    clock = ax.text(0.01, 0.04, "", transform=ax.transAxes, fontsize=9, family="monospace", animated=True)
    caption = ax.text(0.01, 0.04, "", transform=ax.transAxes, fontsize=9, family="monospace")
    moving = (support, free, torso, clock)
    ax.set_aspect("equal")
    half = 2.2 * body.arm_length  # no part of the body is more than 2 L from its handhold
    ax.set_ylim(-2.0 * body.arm_length - 0.1, 0.3)
    ax.set_xlabel("x along the ceiling [m]")
    ax.set_ylabel("height [m]")
    ax.set_title(f"{run.name}: best brachiator, {res.distance:.1f} m in {res.swings} swings", fontsize=9)
    shape = (round(FIGSIZE[1] * dpi), width)

    def pose(i: int) -> bool:
        """Frame i's body and caption; True where the background changed (a new handhold)."""
        r = rows[i]
        h, s, f, p = (pts[n][r] for n in ("hand", "shoulder", "free_hand", "hip"))
        support.set_data([h[0], s[0]], [h[1], s[1]])
        free.set_data([s[0], f[0]], [s[1], f[1]])
        torso.set_data([s[0], p[0]], [s[1], p[1]])
        t = f"t = {tr.t[r]:5.2f} s"
        clock.set_text(t)
        rest = " " * len(t) + f"   swing {int(tr.swing[r]) + 1:2d}   distance {tr.hold[r] - tr.hold[0]:6.2f} m"
        x = (float(tr.hold[r]) - half, float(tr.hold[r]) + half)
        moved = ax.get_xlim() != x or caption.get_text() != rest
        if moved:
            ax.set_xlim(*x)
            caption.set_text(rest)
        return moved

    def render():
        """The frames, one at a time, as (height, width, 3) RGB arrays."""
        background = None
        for i in range(len(rows)):
            if pose(i) or background is None:
                canvas.draw()  # everything but the moving artists
                background = canvas.copy_from_bbox(fig.bbox)
            else:
                canvas.restore_region(background)
            for artist in moving:
                ax.draw_artist(artist)
            if on_frame is not None:
                on_frame(i + 1, len(rows))
            frame = np.asarray(canvas.buffer_rgba())[:, :, :3]
            if frame.shape[:2] != shape:  # a dpi that rounds the canvas by a pixel: cut or pad it to size
                padded = np.full((*shape, 3), 255, dtype=np.uint8)
                hh, ww = min(shape[0], frame.shape[0]), min(shape[1], frame.shape[1])
                padded[:hh, :ww] = frame[:hh, :ww]
                frame = padded
            yield frame.copy()

    out = Path(out)
    written = []
    if "gif" in formats:
        gif = out.parent / f"{out.name}.gif"
        frames = _paletted(render())
        buf = io.BytesIO()
        frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=round(1000.0 / fps),
                       loop=0)
        runs.atomic_write(gif, buf.getvalue())
        written.append(gif)
    if "mp4" in formats:
        mp4 = out.parent / f"{out.name}.mp4"
        _write_mp4(render(), shape, fps, mp4)
        written.append(mp4)
    return written
