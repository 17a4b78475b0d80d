"""The best brachiator in motion: a GIF always, an MP4 when an ffmpeg encoder is available.

Frames are taken from `simulate(best.json, record=True)` at a fixed frame
rate (the recorded sample nearest each frame time); the camera is on the
current handhold and moves with each grab. Each frame shows the time, the
swings done and the distance so far (x of the current handhold minus the
first, docs/model.md, Measures).
"""

from __future__ import annotations

import subprocess
import warnings
from pathlib import Path

import numpy as np
from matplotlib import animation, rcParams
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from .data import RunData
from .geometry import stick_points


def frame_rows(t: np.ndarray, *, fps: float, seconds: float) -> np.ndarray:
    """Indices of the trajectory samples shown, one per frame, for the first `seconds` of the run."""
    end = min(float(t[-1]), float(seconds))
    times = np.arange(0.0, end + 1e-9, 1.0 / fps)
    hi = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    lo = hi - 1
    return np.where(np.abs(t[lo] - times) <= np.abs(t[hi] - times), lo, hi)  # the nearest sample


def _paletted(frames: list[np.ndarray]) -> list[Image.Image]:
    """The RGB frames on one 256-colour palette: the first frame's colours (the figure's few, with their
    antialiased shades), pure white among them, each pixel on its nearest (exactly, not PIL's estimate)."""
    first = Image.fromarray(frames[0]).quantize(colors=255)
    colours = np.array(first.getpalette()[: 3 * 255], dtype=np.int64).reshape(-1, 3)
    colours = np.vstack([colours, [255, 255, 255]])
    palette = colours.astype(np.uint8).ravel().tolist()
    out = []
    for f in frames:
        code = (f[:, :, 0].astype(np.int64) << 16) | (f[:, :, 1].astype(np.int64) << 8) | f[:, :, 2]
        values, inverse = np.unique(code.ravel(), return_inverse=True)
        rgb = np.stack([values >> 16, (values >> 8) & 255, values & 255], axis=1)
        nearest = ((rgb[:, None, :] - colours[None, :, :]) ** 2).sum(axis=2).argmin(axis=1)
        im = Image.fromarray(nearest[inverse].reshape(code.shape).astype(np.uint8), mode="P")
        im.putpalette(palette)
        out.append(im)
    return out


def _encode_mp4(frames: list[np.ndarray], fps: float, path: Path) -> bool:
    """H.264 by ffmpeg from raw RGB frames, without timestamps or version tags (the same frames, the same
    bytes). An ffmpeg that fails (no libx264, say) costs the MP4 only, with a warning: the GIF is the
    animation the report shows."""
    h, w, _ = frames[0].shape
    cmd = [
        rcParams["animation.ffmpeg_path"], "-y", "-loglevel", "error",
        "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-",
        "-c:v", "libx264", "-pix_fmt", "yuv420p", "-threads", "1",
        "-map_metadata", "-1", "-fflags", "+bitexact", "-flags:v", "+bitexact", str(path),
    ]
    r = subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), capture_output=True, check=False)
    if r.returncode == 0:
        return True
    path.unlink(missing_ok=True)
    warnings.warn(f"no {path.name}: ffmpeg failed ({r.stderr.decode(errors='replace').strip()[-300:]})", stacklevel=2)
    return False


def animate(run: RunData, out: Path, *, fps: float = 15.0, seconds: float = 10.0, dpi: int = 60) -> list[Path]:
    """Write ``out.gif`` (and ``out.mp4`` with ffmpeg); return the files written.

    The camera holds still on the current handhold through a swing and moves
    on with each grab, so within a swing only the body and the caption are
    drawn anew over the frame's saved background (blitting): about 4x faster
    than drawing every frame whole, which the axes' labels made slow.
    """
    res = run.best_result
    tr = res.trajectory
    body = run.config.body
    rows = frame_rows(tr.t, fps=fps, seconds=seconds)
    pts = stick_points(tr.hold, tr.phi_s, tr.theta, tr.phi_f, body.arm_length, body.torso_length)
    holds = np.array([float(tr.hold[0])] + [g.x for g in res.grabs])
    fig = Figure(figsize=(6, 3), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.1, 0.17, 0.88, 0.73))  # fixed: a layout engine would rerun every frame
    ax.axhline(0.0, color="0.3", lw=3)
    ax.scatter(holds, np.zeros_like(holds), marker="v", s=40, color="k", zorder=4)
    (support,) = ax.plot([], [], color="C0", lw=2.5, animated=True)
    (free,) = ax.plot([], [], color="C9", lw=2.5, animated=True)
    (torso,) = ax.plot([], [], color="C1", lw=5, animated=True)
    label = ax.text(0.01, 0.04, "", transform=ax.transAxes, fontsize=9, family="monospace", animated=True)
    moving = (support, free, torso, label)
    ax.set_aspect("equal")
    half = 2.2 * body.arm_length  # no part of the body is more than 2 L from its handhold
    ax.set_ylim(-2.0 * body.arm_length - 0.1, 0.3)
    ax.set_xlabel("x along the ceiling [m]")
    ax.set_ylabel("height [m]")
    ax.set_title(f"{run.name}: best brachiator, {res.distance:.1f} m in {res.swings} swings", fontsize=9)

    def pose(i: int) -> bool:
        """Frame i's body and caption; True where the camera moved (a new handhold)."""
        r = rows[i]
        h, s, f, p = (pts[n][r] for n in ("hand", "shoulder", "free_hand", "hip"))
        support.set_data([h[0], s[0]], [h[1], s[1]])
        free.set_data([s[0], f[0]], [s[1], f[1]])
        torso.set_data([s[0], p[0]], [s[1], p[1]])
        label.set_text(
            f"t = {tr.t[r]:5.2f} s   swing {int(tr.swing[r]) + 1:2d}   distance {tr.hold[r] - tr.hold[0]:6.2f} m"
        )
        x = (float(tr.hold[r]) - half, float(tr.hold[r]) + half)
        moved = ax.get_xlim() != x
        if moved:
            ax.set_xlim(*x)
        return moved

    def render(at_dpi: int) -> list[np.ndarray]:
        fig.set_dpi(at_dpi)
        frames = []
        background = None
        for i in range(len(rows)):
            if pose(i) or background is None:
                canvas.draw()  # everything but the moving artists
                background = canvas.copy_from_bbox(fig.bbox)
            else:
                canvas.restore_region(background)
            for artist in moving:
                ax.draw_artist(artist)
            frames.append(np.asarray(canvas.buffer_rgba())[:, :, :3].copy())
        return frames

    out = Path(out)
    gif = out.with_suffix(".gif")
    gifs = _paletted(render(dpi))
    gifs[0].save(gif, save_all=True, append_images=gifs[1:], duration=round(1000.0 / fps), loop=0)
    written = [gif]
    if animation.writers.is_available("ffmpeg"):
        mp4 = out.with_suffix(".mp4")
        if _encode_mp4(render(2 * dpi), fps, mp4):
            written.append(mp4)
    return written
