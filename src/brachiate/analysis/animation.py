"""The best brachiator in motion: a GIF always, an MP4 when an ffmpeg encoder is available.

Frames are taken from `simulate(best.json, record=True)` at a fixed frame
rate (the recorded sample nearest each frame time); the camera follows
the shoulder. Each frame shows the time, the swings done and the distance so
far (x of the current handhold minus the first, SPEC §7).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure

from .data import RunData
from .geometry import stick_points


def frame_rows(t: np.ndarray, *, fps: float, seconds: float) -> np.ndarray:
    """Indices of the trajectory samples shown, one per frame, for the first `seconds` of the run."""
    end = min(float(t[-1]), float(seconds))
    times = np.arange(0.0, end + 1e-9, 1.0 / fps)
    hi = np.clip(np.searchsorted(t, times), 1, len(t) - 1)
    lo = hi - 1
    return np.where(np.abs(t[lo] - times) <= np.abs(t[hi] - times), lo, hi)  # the nearest sample


def animate(run: RunData, out: Path, *, fps: float = 15.0, seconds: float = 10.0, dpi: int = 60) -> list[Path]:
    """Write ``out.gif`` (and ``out.mp4`` with ffmpeg); return the files written."""
    res = run.best_result
    tr = res.trajectory
    body = run.config.body
    rows = frame_rows(tr.t, fps=fps, seconds=seconds)
    pts = stick_points(tr.hold, tr.phi_s, tr.theta, tr.phi_f, body.arm_length, body.torso_length)
    holds = np.array([float(tr.hold[0])] + [g.x for g in res.grabs])
    fig = Figure(figsize=(6, 3))
    ax = fig.add_axes((0.1, 0.17, 0.88, 0.73))  # fixed: a layout engine would rerun every frame
    ax.axhline(0.0, color="0.3", lw=3)
    ax.scatter(holds, np.zeros_like(holds), marker="v", s=40, color="k", zorder=4)
    (support,) = ax.plot([], [], color="C0", lw=2.5)
    (free,) = ax.plot([], [], color="C9", lw=2.5)
    (torso,) = ax.plot([], [], color="C1", lw=5)
    label = ax.text(0.01, 0.04, "", transform=ax.transAxes, fontsize=9, family="monospace")
    ax.set_aspect("equal")
    half = 2.2 * body.arm_length
    ax.set_ylim(-2.0 * body.arm_length - 0.1, 0.3)
    ax.set_xlabel("x along the ceiling [m]")
    ax.set_ylabel("height [m]")
    ax.set_title(f"{run.name}: best brachiator, {res.distance:.1f} m in {res.swings} swings", fontsize=9)

    def draw(i: int):
        r = rows[i]
        h, s, f, p = (pts[n][r] for n in ("hand", "shoulder", "free_hand", "hip"))
        support.set_data([h[0], s[0]], [h[1], s[1]])
        free.set_data([s[0], f[0]], [s[1], f[1]])
        torso.set_data([s[0], p[0]], [s[1], p[1]])
        ax.set_xlim(s[0] - half, s[0] + half)
        label.set_text(
            f"t = {tr.t[r]:5.2f} s   swing {int(tr.swing[r]) + 1:2d}   distance {tr.hold[r] - tr.hold[0]:6.2f} m"
        )
        return support, free, torso, label

    anim = animation.FuncAnimation(fig, draw, frames=len(rows), interval=1000.0 / fps, blit=False)
    out = Path(out)
    written = []
    gif = out.with_suffix(".gif")
    anim.save(gif, writer=animation.PillowWriter(fps=fps), dpi=dpi)
    written.append(gif)
    if animation.writers.is_available("ffmpeg"):
        mp4 = out.with_suffix(".mp4")
        anim.save(mp4, writer=animation.FFMpegWriter(fps=fps, codec="libx264"), dpi=2 * dpi)
        written.append(mp4)
    return written
