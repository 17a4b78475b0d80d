"""The paper's figures (docs/model.md, What the paper reports), the run's history and the figures a paper or a
talk needs (torque curves, the return map, hypervolume per generation), drawn from the run's tables.

Every figure is made by `placement.new_figure` (a matplotlib `Figure` on
the Agg canvas, no pyplot). Each plotted collection carries a ``gid``
naming what it is ("points", "front1", "inf", "handholds", …) so tests can
check the drawn data against the tables. A non-finite value is never
dropped: it is drawn at the axis edge with a triangle, and the figure says
how many there were.

No annotation hides data: notes and legends are declared with
`placement.note` and `placement.legend` and placed by `placement.finish`
where they cover no data (`placement` says how, and checks it). A figure
with nothing to draw is not drawn: its builder returns None, and
its declaration (`declare`) says why in one line.
"""

from __future__ import annotations

import importlib.util
import re
import sys
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .data import RunData
from .geometry import stick_points
from .stats import correlate

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _lazy(name: str):
    """Module `name`, imported on its first use (importlib's LazyLoader): the registry and the figures' data are
    read without matplotlib (the report draws its figures in the browser, `charts`), which only drawing imports."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


placement = _lazy(f"{__package__}.placement")

INF_NOTE = "▲ at the edge: +∞"

# -- drawing helpers ------------------------------------------------------------------------------


def _finite_limits(v: np.ndarray, pad: float = 0.06) -> tuple[float, float]:
    f = v[np.isfinite(v)]
    if f.size == 0:
        return 0.0, 1.0
    lo, hi = float(min(f.min(), 0.0)), float(f.max())
    if hi <= lo:
        hi = lo + 1.0
    return lo - pad * (hi - lo) * (lo < 0), hi + pad * (hi - lo)


def scatter_with_inf(ax, x, y, *, gid: str, **kw) -> int:
    """Scatter (x, y); points with an infinite coordinate go to that axis's edge as triangles.

    Returns how many were infinite. The finite points are the collection
    ``gid``, the edge ones ``gid + "_inf"`` (their true values in its
    ``brachiate_values`` attribute).
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    finite = np.isfinite(x) & np.isfinite(y)
    col = ax.scatter(x[finite], y[finite], **kw)
    col.set_gid(gid)
    xlim, ylim = _finite_limits(x), _finite_limits(y)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    bad = ~finite
    if bad.any():
        ex = np.where(np.isposinf(x[bad]), xlim[1], np.where(np.isneginf(x[bad]), xlim[0], x[bad]))
        ey = np.where(np.isposinf(y[bad]), ylim[1], np.where(np.isneginf(y[bad]), ylim[0], y[bad]))
        edge = ax.scatter(ex, ey, marker="^", s=40, color=kw.get("color", "C3"), clip_on=False, zorder=5)
        edge.set_gid(gid + "_inf")
        edge.brachiate_values = np.column_stack([x[bad], y[bad]])
    return int(bad.sum())


def _title(ax, text: str) -> None:
    """The axes' title, raised clear of the triangles `scatter_with_inf` draws on the top edge."""
    edge = any((c.get_gid() or "").endswith("_inf") for c in ax.collections)
    ax.set_title(text, pad=12 if edge else None)


def _drawable(x, y) -> bool:
    """Whether any (x, y) pair can be drawn: finite, or infinite (at the edge), not NaN."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    return bool((~np.isnan(x) & ~np.isnan(y)).any())


def _corr_text(c) -> str:
    """The correlations of a figure's points, as a description: no p-value, since the points of a run are
    not independent (fig. 5's are one a generation of one population); the claims table tests the claims."""
    return (
        f"Pearson r = {c.pearson:.3f}, Spearman ρ = {c.spearman:.3f}\nn = {c.n}"
        + (f", {c.excluded} non-finite left out" if c.excluded else "")
    )


# -- fig. 2: the filmstrip ------------------------------------------------------------------------


def filmstrip_swing(run: RunData) -> int:
    """Which swing the filmstrip shows: the middle one of the best brachiator's run (steady gait)."""
    n = run.best_result.swings
    return max(0, n // 2)


@dataclass(frozen=True)
class FilmstripFrames:
    """What fig. 2 shows, drawn by matplotlib (`filmstrip`) or by the page (`charts.filmstrip`): the swing,
    the moments picked in it, the stick points there, the handholds and the extent of the strip."""

    swing: int
    times: np.ndarray  # [s] each frame's moment
    points: dict  # `geometry.stick_points` at those moments
    holds: np.ndarray  # [m] the run's handholds (the first hold and every grab)
    xlim: tuple[float, float]
    ylim: tuple[float, float]


def filmstrip_frames(run: RunData, *, frames: int = 8, swing: int | None = None) -> FilmstripFrames | None:
    """`frames` evenly spaced moments of one swing of the best brachiator (the middle one by default); None for
    a run without a trajectory."""
    res = run.best_result
    tr, body = res.trajectory, run.config.body
    if len(tr) == 0:
        return None
    k = filmstrip_swing(run) if swing is None else swing
    rows = np.flatnonzero(tr.swing == k)
    if rows.size == 0:
        rows = np.arange(len(tr))
    times = np.linspace(tr.t[rows[0]], tr.t[rows[-1]], frames)
    pick = rows[np.clip(np.searchsorted(tr.t[rows], times), 0, rows.size - 1)]
    pts = stick_points(tr.hold[pick], tr.phi_s[pick], tr.theta[pick], tr.phi_f[pick], body.arm_length,
                       body.torso_length)
    xs = np.concatenate([pts[n][:, 0] for n in pts])
    holds = np.array([float(tr.hold[0])] + [g.x for g in res.grabs])
    return FilmstripFrames(swing=k, times=times, points=pts, holds=holds,
                           xlim=(float(xs.min()) - 0.25, float(xs.max()) + 0.25),
                           ylim=(-2.0 * body.arm_length - 0.15, 0.3))


def filmstrip(run: RunData, *, frames: int = 8, swing: int | None = None) -> Figure:
    """Fig. 2: evenly spaced frames of one swing of the best brachiator, side by side like film.

    Every panel shows the same stretch of ceiling at the same scale, with the
    run's handholds (the grabs of `simulate(best.json)`) marked on it; the
    legend sits below the strip.
    """
    res = run.best_result
    strip = filmstrip_frames(run, frames=frames, swing=swing)
    k, times, pts, holds = strip.swing, strip.times, strip.points, strip.holds
    (x0, x1), (y0, y1) = strip.xlim, strip.ylim
    margins = (0.8, 0.95, 0.15, 0.6)  # the legend in the bottom margin
    cols = min(frames, 4)
    rows_ = -(-frames // cols)
    wgap, hgap = 0.08, 0.5  # between panels: a fraction of a panel's width; [inch] for the x label and title
    panel = (placement.WIDE - margins[0] - margins[2]) / (cols + wgap * (cols - 1))  # each panel's width
    height = panel * (y1 - y0) / (x1 - x0)
    fig = placement.new_figure((placement.WIDE, margins[1] + margins[3] + rows_ * height + (rows_ - 1) * hgap),
                               margins=margins)
    fig.subplots_adjust(wspace=wgap, hspace=hgap / height)
    axes = np.atleast_1d(fig.subplots(rows_, cols, sharey=True, sharex=False)).ravel()
    for ax in axes[frames:]:
        ax.set_visible(False)
    axes = axes[:frames]
    for j, ax in enumerate(axes):
        h, s, f, p = (pts[n][j] for n in ("hand", "shoulder", "free_hand", "hip"))
        ax.axhline(0.0, color="0.3", lw=3)
        hh = ax.scatter(holds, np.zeros_like(holds), marker="v", s=50, color="k", zorder=4)
        hh.set_gid("handholds")
        ax.plot([h[0], s[0]], [h[1], s[1]], color="C0", lw=2.5, label="support arm")
        ax.plot([s[0], f[0]], [s[1], f[1]], color="C9", lw=2.5, label="free arm")
        ax.plot([s[0], p[0]], [s[1], p[1]], color="C1", lw=5, label="torso")
        ax.plot([s[0]], [s[1]], "o", color="k", ms=3)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_aspect("equal")
        ax.set_title(f"t = {times[j] - times[0]:.2f} s")
        if j >= frames - cols:
            ax.set_xlabel("x [m]")
        if j % cols == 0:
            ax.set_ylabel("height [m]")
    handles = axes[-1].get_lines()[1:4]
    fig.legend(handles, [h.get_label() for h in handles] , loc="lower center", ncols=4,
               bbox_to_anchor=(0.5, 0.0))
    fig.suptitle(
        f"Fig. 2 — swing {k + 1} of {res.swings} of the best brachiator ({res.distance:.1f} m, "
        f"{res.efficiency:.3g} m/J); ▼ handholds, ceiling at 0"
    )
    return placement.finish(fig)


# -- fig. 3-6 -------------------------------------------------------------------------------------


def pareto_chart(run: RunData, generation: int = 0) -> Figure | None:
    """Fig. 3: distance against efficiency in one generation (the first), fronts 1 and 2 marked."""
    g = run.generation(generation)
    d, e, rank = g["distance"], g["efficiency"], g["rank"]
    if not _drawable(d, e):
        return None
    fig = placement.new_figure(placement.ONE, margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    other = rank > 2
    n_inf = scatter_with_inf(ax, d, e, gid="points", color="0.6", s=14, label="other")
    for r, style in ((1, dict(color="C3", marker="o", s=36)), (2, dict(color="C0", marker="s", s=28))):
        sel = rank == r
        finite = sel & np.isfinite(e)
        col = ax.scatter(d[finite], e[finite], label=f"front {r}", zorder=3, **style)
        col.set_gid(f"front{r}")
        order = np.argsort(d[finite])
        ax.plot(d[finite][order], e[finite][order], color=style["color"], lw=0.8, alpha=0.7)
    failures = int((d == 0).sum())
    ax.set_xlabel("distance D [m]")
    ax.set_ylabel("efficiency η [m/J]")
    label = "first generation" if generation == 0 else f"generation {g['generation'][0]}"
    _title(ax, f"Fig. 3 — Pareto chart of the {label}")
    note = f"{failures} of {d.size} failed (D = 0)\n{int(other.sum())} behind front 2"
    if n_inf:
        note += f"\n{n_inf} with η = +∞ ({INF_NOTE})"
    placement.note(ax, note)
    placement.legend(ax, fontsize=placement.SMALL)
    return placement.finish(fig)


def _last_generation_scatter(run: RunData, x: str, y: str, *, xlabel: str, ylabel: str, title: str,
                             color: str) -> Figure | None:
    """One measure against another over the last generation, with both correlations; edges for ±∞."""
    g = run.generation(-1)
    if not _drawable(g[x], g[y]):
        return None
    fig = placement.new_figure(placement.ONE, margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    n_inf = scatter_with_inf(ax, g[x], g[y], gid="points", color=color, s=18)
    c = correlate(g[x], g[y])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    _title(ax, f"{title}, generation {run.last_generation}")
    placement.note(ax, _corr_text(c) + (f"\n{n_inf} non-finite ({INF_NOTE})" if n_inf else ""))
    return placement.finish(fig)


def periodicity_vs_distance(run: RunData) -> Figure | None:
    """Fig. 4: periodicity against distance in the last generation."""
    return _last_generation_scatter(run, "distance", "periodicity", xlabel="distance D [m]",
                                    ylabel="periodicity P [1/‖Δs‖]", title="Fig. 4 — periodicity against distance",
                                    color="C0")


def fig5_data(run: RunData) -> dict[str, np.ndarray]:
    """The points of fig. 5: each generation's mean distance and mean periodicity (generations.parquet)."""
    gen = run.generations
    return {
        "generation": gen["generation"],
        "mean_distance": gen["mean_distance"],
        "mean_periodicity": gen["mean_periodicity"],
    }


def mean_periodicity_vs_mean_distance(run: RunData) -> Figure | None:
    """Fig. 5: the population's mean periodicity against its mean distance, one point a generation."""
    data = fig5_data(run)
    if not _drawable(data["mean_distance"], data["mean_periodicity"]):
        return None
    fig = placement.new_figure(placement.ONE)  # constrained: its colour bar beside the axes, a note outside
    ax = fig.add_subplot()
    col = ax.scatter(data["mean_distance"], data["mean_periodicity"], c=data["generation"], cmap="viridis", s=24)
    col.set_gid("points")
    fig.colorbar(col, ax=ax, label="generation")
    c = correlate(data["mean_distance"], data["mean_periodicity"])
    ax.set_xlabel("mean distance [m]")
    ax.set_ylabel("mean periodicity [1/‖Δs‖]")
    ax.set_title("Fig. 5 — mean periodicity against mean distance, per generation", loc="left")  # not centred
    # on the axes, which a note outside narrows
    inf_p = int(run.generations["inf_periodicity"].sum())
    placement.note(ax, _corr_text(c) + (f"\nmeans over finite P; {inf_p} individuals with P = +∞" if inf_p else ""))
    return placement.finish(fig)


def efficiency_vs_periodicity(run: RunData) -> Figure | None:
    """Fig. 6: efficiency against periodicity in the last generation."""
    return _last_generation_scatter(run, "periodicity", "efficiency", xlabel="periodicity P [1/‖Δs‖]",
                                    ylabel="efficiency η [m/J]", title="Fig. 6 — efficiency against periodicity",
                                    color="C2")


def history(run: RunData) -> Figure | None:
    """Best and mean distance and efficiency per generation, and the first front every ten generations."""
    gen = run.generations
    g = gen["generation"]
    if not len(g):
        return None
    fig = placement.new_figure((placement.WIDE, 4.2), margins=(0.75, 0.6, 0.15, 0.6))
    fig.subplots_adjust(wspace=0.4)  # room for the tick labels and label of the next panel's y axis
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.plot(g, gen["max_distance"], label="best", color="C3")
    ax1.plot(g, gen["mean_distance"], label="mean", color="C0")
    ax1.set_xlabel("generation")
    ax1.set_ylabel("distance [m]")
    placement.legend(ax1, fontsize=placement.SMALL)
    ax1.set_title("distance")
    best_e = gen["max_efficiency"].astype(float)
    fin = np.isfinite(best_e)
    ax2.plot(g[fin], best_e[fin], label="best", color="C3")
    ax2.plot(g, gen["mean_efficiency"], label="mean (finite)", color="C0")
    ax2.plot(g, gen["best_complete_efficiency"], label="best 60-swing", color="C2", ls="--")
    if (~fin).any():
        top = ax2.get_ylim()[1]
        ax2.scatter(g[~fin], np.full((~fin).sum(), top), marker="^", color="C3", clip_on=False).set_gid("best_inf")
        placement.note(ax2, f"{int((~fin).sum())} generations with best η = +∞ ({INF_NOTE})")
    ax2.set_xlabel("generation")
    ax2.set_ylabel("efficiency [m/J]")
    placement.legend(ax2, fontsize=placement.SMALL)
    _title(ax2, "efficiency")
    shown = list(range(0, run.last_generation + 1, 10))
    if shown[-1] != run.last_generation:
        shown.append(run.last_generation)
    for k, gg in enumerate(shown):
        sel = run.generation(gg)
        front = sel["rank"] == 1
        d, e = sel["distance"][front], np.minimum(sel["efficiency"][front], 1e300)
        order = np.argsort(d)
        color = (0.1 + 0.8 * k / max(1, len(shown) - 1), 0.3, 0.9 - 0.8 * k / max(1, len(shown) - 1))
        ax3.plot(d[order], e[order], "o-", ms=3, lw=1, color=color, label=f"gen {gg}")
    ax3.set_yscale("log")
    ax3.set_xlabel("distance D [m]")
    ax3.set_ylabel("efficiency η [m/J] (log)")
    placement.legend(ax3, fontsize=placement.SMALL)
    ax3.set_title("first front every ten generations")
    fig.suptitle(f"History of {run.name}: {run.config.algorithm}, preset {run.config.preset}, seed {run.config.seed}")
    return placement.finish(fig)


# -- for a paper or a talk ------------------------------------------------------------------------


def best_brachiators(run: RunData, *, most: int = 4) -> list[dict]:
    """Up to `most` distinct brachiators of the last generation's first front, spread along it from the
    longest to the most efficient: each its index, genome, distance, efficiency and swings."""
    from ..genome import GENE_NAMES

    g = run.generation(-1)
    front = np.flatnonzero((g["rank"] == 1) & (g["distance"] > 0))
    if front.size == 0:
        front = np.flatnonzero(g["distance"] == g["distance"].max())
    front = front[np.lexsort((g["index"][front], -g["distance"][front]))]  # longest first
    genomes = np.column_stack([g[n] for n in GENE_NAMES])
    distinct, seen = [], set()
    for i in front:
        key = genomes[i].tobytes()
        if key not in seen:
            seen.add(key)
            distinct.append(i)
    pick = np.unique(np.round(np.linspace(0, len(distinct) - 1, min(most, len(distinct)))).astype(int))
    return [{"index": int(g["index"][distinct[j]]), "genome": genomes[distinct[j]],
             "distance": float(g["distance"][distinct[j]]), "efficiency": float(g["efficiency"][distinct[j]]),
             "swings": int(g["swings"][distinct[j]])} for j in pick]


def knot_times(run: RunData) -> tuple[np.ndarray, float]:
    """The torque knots' swing times [s] and the end of the swing-time axis (the swing-time limit, or the last
    knot if later): what the torque curves are drawn over, by matplotlib and by the page."""
    from ..dynamics import N_KNOTS

    settings = run.config.simulation
    knots = settings.knot_dt * np.arange(N_KNOTS)
    return knots, max(settings.swing_time_max, knots[-1])


def torque_curves(run: RunData, *, most: int = 4) -> Figure | None:
    """Torques A (support arm) and B (free arm) over swing time of the best brachiators (the last
    generation's first front, from the longest to the most efficient), knots marked.

    Each curve is the motor's torque as the model applies it (docs/model.md, Motors): linear between the
    11 knots, the last knot's value at 1.5 s, zero after it until the swing ends.
    """
    from ..genome import split

    best = best_brachiators(run, most=most)
    if not best:
        return None
    knots, t_end = knot_times(run)
    fig = placement.new_figure((placement.WIDE, 4.2), margins=(0.8, 0.6, 0.15, 0.6))
    fig.subplots_adjust(wspace=0.06)
    axes = fig.subplots(1, 2, sharey=True)
    for j, b in enumerate(best):
        label = f"#{b['index']}: {b['distance']:.1f} m, {b['efficiency']:.3g} m/J, {b['swings']} swings"
        for ax, motor in zip(axes, ("A", "B"), strict=True):
            tau = split(b["genome"]).knots_a if motor == "A" else split(b["genome"]).knots_b
            t = np.r_[knots, knots[-1], t_end]
            v = np.r_[tau, 0.0, 0.0]
            (line,) = ax.plot(t, v, color=f"C{j}", lw=1.5, label=label)
            line.set_gid(f"torque_{motor}_{b['index']}")
            k = ax.scatter(knots, tau, color=f"C{j}", s=16, zorder=3)
            k.set_gid(f"knots_{motor}_{b['index']}")
    for ax, motor, what in zip(axes, ("A", "B"), ("support arm", "free arm"), strict=True):
        ax.axhline(0.0, color="0.6", lw=0.8, gid="guide_zero")
        ax.set_xlabel("swing time t [s] (knots ●)")
        ax.set_title(f"motor {motor} ({what} against the torso)")
    axes[0].set_ylabel("torque τ [N·m]")
    placement.legend(axes[0], fontsize=placement.SMALL)
    fig.suptitle(f"Torque curves of the best brachiators of {run.name}, generation {run.last_generation}")
    return placement.finish(fig)


def grab_states_and_fixed_point(run: RunData):
    """The best brachiator's grab states (α, θ, ω), one row a swing, and the fixed point of the swing map its
    run is nearest (Newton from its last grab state, else a search from its start and grab states; None if
    there is none): (states, fixed point), or None for a run of fewer than two grabs."""
    from ..genome import torques
    from ..return_map import fixed_point, fixed_points_of

    res = run.best_result
    states = np.array([[g.alpha, g.theta, g.omega] for g in res.grabs]).reshape(-1, 3)
    if len(states) < 2:
        return None
    body, settings = run.config.body, run.config.simulation
    fp = fixed_point(torques(np.asarray(run.best["genome"])), states[-1], body=body, settings=settings)
    if not fp.converged:  # the run is far from any: search from its start and its grab states
        search = fixed_points_of(run.best["genome"], body=body, settings=settings)
        fp = min((f for f, _ in search.found), key=lambda f: np.linalg.norm(f.state - states[-1]), default=None)
    return states, fp


def return_map(run: RunData) -> Figure | None:
    """The return map of the best brachiator: its grab states s = (α, θ, ω) swing after swing, joined in
    order, and the fixed point s* of the swing map its run is nearest (analysis.return_map), with the
    distance ‖s_k − s*‖ per swing: a stable gait's run spirals in to s*."""
    found = grab_states_and_fixed_point(run)
    if found is None:
        return None
    res = run.best_result
    states, fp = found
    # the distance to s* over the whole width above, the two projections of the grab states below
    fig = placement.new_figure((placement.WIDE, 7.6), margins=(0.8, 0.6, 0.75, 0.8))
    grid = fig.add_gridspec(2, 3, width_ratios=(1, 1, 0.04), height_ratios=(0.8, 1), hspace=0.42, wspace=0.28)
    axes = [fig.add_subplot(grid[0, :2]), fig.add_subplot(grid[1, 0]), fig.add_subplot(grid[1, 1])]
    k = np.arange(1, len(states) + 1)
    names = ("α [rad]", "θ [rad]", "ω [rad/s]")
    for ax, (a, b) in zip(axes[1:], ((0, 1), (1, 2)), strict=True):
        ax.plot(states[:, a], states[:, b], color="0.8", lw=0.6, zorder=1)
        sc = ax.scatter(states[:, a], states[:, b], c=k, cmap="viridis", s=14, zorder=2)
        sc.set_gid("grab_states")
        if fp is not None:
            star = ax.scatter([fp.state[a]], [fp.state[b]], marker="*", s=160, color="C3", zorder=3,
                              edgecolors="k", linewidths=0.5, label="fixed point s*")
            star.set_gid("fixed_point")
        from matplotlib.ticker import MaxNLocator

        ax.xaxis.set_major_locator(MaxNLocator(5))  # tick labels of a few digits each, apart
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.set_title(f"{names[b].split()[0]} against {names[a].split()[0]} at each grab"
                     + (" (★ s*)" if fp is not None else ""))
    fig.colorbar(sc, cax=fig.add_subplot(grid[1, 2]), label="swing")
    ax = axes[0]
    if fp is not None:
        dist = np.linalg.norm(states - fp.state, axis=1)
        (line,) = ax.semilogy(k, np.maximum(dist, 1e-16), "o-", ms=3, lw=1, color="C0")
        line.set_gid("distance_to_fixed_point")
        ax.set_ylabel("‖s_k − s*‖ (log)")
        mu = fp.multipliers[np.argmax(np.abs(fp.multipliers))] if fp.multipliers.size else complex("nan")
        turn = abs(float(np.degrees(np.angle(mu))))
        ax.set_title(f"distance to the fixed point s* = ({fp.state[0]:.4f}, {fp.state[1]:.4f}, {fp.state[2]:.4f})\n"
                     f"max |μ| = {fp.spectral_radius:.3f} ({'stable' if fp.stable else 'unstable'}), {turn:.0f}° a "
                     f"swing; last state {dist[-1]:.3g} from s*")
    else:
        step = np.linalg.norm(np.diff(states, axis=0), axis=1)
        (line,) = ax.semilogy(k[1:], np.maximum(step, 1e-16), "o-", ms=3, lw=1, color="C0")
        line.set_gid("step")
        ax.set_ylabel("‖s_k − s_(k−1)‖ (log)")
        ax.set_title("no fixed point found: step per swing")
    ax.set_xlabel("swing k")
    fig.suptitle(f"Return map of the best brachiator of {run.name}: {res.distance:.1f} m in {res.swings} swings")
    return placement.finish(fig)


def hypervolume_per_generation(run_list: list[RunData], *, groups: dict[str, str] | None = None) -> Figure | None:
    """Hypervolume (generations.parquet's ``hypervolume_u``: D / ceiling and η / (η + 1 m/J), docs/optimisers.md)
    per generation, one curve a run; runs of one group (`groups`: run name → group) share a colour and a
    legend entry. None if no run has the column."""
    curves = [(r, r.generations["generation"], np.asarray(r.generations["hypervolume_u"], float))
              for r in run_list if "hypervolume_u" in r.generations]
    curves = [(r, g, h) for r, g, h in curves if np.isfinite(h).any()]
    if not curves:
        return None
    fig = placement.new_figure(placement.ONE, margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    keys = [groups.get(r.name, r.name) if groups else r.name for r, _, _ in curves]
    order = list(dict.fromkeys(keys))
    labelled = set()
    for (r, g, h), key in zip(curves, keys, strict=True):
        colour = f"C{order.index(key) % 10}" if (groups or len(curves) <= 10) else None
        show = key not in labelled and (groups is not None or len(curves) <= 10)
        (line,) = ax.plot(g, h, lw=1.2, color=colour, alpha=0.9 if len(curves) <= 10 else 0.6,
                          label=key if show else "_nolegend_")
        line.set_gid(f"hv_{r.name}")
        labelled.add(key)
    ax.set_xlabel("generation")
    ax.set_ylabel("hypervolume (area in the unit square)")
    ax.set_ylim(0.0, max(float(np.nanmax(h)) for _, _, h in curves) * 1.08 or 1.0)
    ax.set_title(f"Hypervolume per generation, {len(curves)} run{'s' if len(curves) > 1 else ''}")
    if groups is not None or len(curves) <= 10:
        placement.legend(ax, fontsize=placement.SMALL, title="group" if groups else None)
    return placement.finish(fig)


def periodicity_vs_multiplier(rows: list[dict]) -> Figure | None:
    """The paper's periodicity against the largest Floquet multiplier of the gait each brachiator is near.
    None if no brachiator's fixed point was found (nothing to draw)."""
    ok = [r for r in rows if r["converged"]]
    if not ok:
        return None
    fig = placement.new_figure(placement.ONE, margins=placement.ONE_AXES)
    ax = fig.add_subplot()
    x = np.array([r["spectral_radius"] for r in ok])
    y = np.array([r["periodicity"] for r in ok])
    stable = np.array([r["stable"] for r in ok], dtype=bool)
    a = ax.scatter(x[stable], y[stable], color="C0", s=24, label="stable gait")
    a.set_gid("stable")
    b = ax.scatter(x[~stable], y[~stable], color="C3", marker="x", s=30, label="unstable gait")
    b.set_gid("unstable")
    ax.axvline(1.0, color="0.5", ls="--", lw=1, gid="guide_unit_circle")
    placement.legend(ax, fontsize=placement.SMALL)
    note = f"{len(ok)} brachiators"
    failed = len(rows) - len(ok)
    if failed:
        note += f"; {failed} of {len(rows)} without a fixed point (not drawn)"
    placement.note(ax, note)
    if np.all(x > 0):
        ax.set_xscale("log")
    ax.set_xlabel("largest |Floquet multiplier| of the nearest periodic gait (log)")
    ax.set_ylabel("periodicity P [1/‖Δs‖] (the paper's measure)")
    ax.set_title("Periodicity against the stability of the gait")
    return placement.finish(fig)


# -- the registry: every figure declared once -----------------------------------------------------


@dataclass(frozen=True)
class FigureSpec:
    """One figure, declared once (`declare`): read by the report (its order, its caption) and by
    `brachiate figures` (`write_figures`).

    `name`: its file name (without suffix). `caption`: one sentence saying what it shows, the report's
    caption under it. `order`: its place in the report, the paper's figures first, in the paper's order.
    `draw`: its builder, from one `RunData` (`scope` "run") or from the list of the report's runs
    (`scope` "runs"); it returns None where there is nothing to draw, and the report then shows `empty`
    (why, one line) instead. `claims`: the keys of the paper's claims it shows (analysis.claims).
    """

    name: str
    caption: str
    order: int
    draw: Callable
    claims: tuple[str, ...] = ()
    empty: str = "nothing to draw"
    scope: str = "run"

    @property
    def key(self) -> str:
        """The figure's name (its file name), as the report's code has called it."""
        return self.name


#: Every figure, by name, in the order declared; `registered` gives them in the report's order.
REGISTRY: dict[str, FigureSpec] = {}
SCOPES = ("run", "runs")


def declare(spec: FigureSpec) -> FigureSpec:
    """Add `spec` to `REGISTRY` (ValueError for a name or an order already declared, or a caption that is not
    one sentence); return it."""
    if spec.name in REGISTRY:
        raise ValueError(f"figure {spec.name!r} is declared twice")
    if spec.scope not in SCOPES:
        raise ValueError(f"figure {spec.name!r}: scope must be one of {', '.join(SCOPES)}, got {spec.scope!r}")
    if any(s.order == spec.order for s in REGISTRY.values()):
        raise ValueError(f"figure {spec.name!r}: order {spec.order} is another figure's")
    if not spec.caption.endswith(".") or re.search(r"(?<!Fig)\. ", spec.caption):
        raise ValueError(f"figure {spec.name!r}: the caption must be one sentence ending in a full stop")
    REGISTRY[spec.name] = spec
    return spec


def registered(scope: str | None = None) -> list[FigureSpec]:
    """The declared figures in the report's order (`order`), those of one `scope` only if given."""
    return sorted((s for s in REGISTRY.values() if scope in (None, s.scope)), key=lambda s: s.order)


_GAITS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
#: How many of a run's longest distinct brachiators the periodic-gait analysis takes (the report's table too).
GAITS_PER_RUN = 10


def gaits_of(run: RunData, top: int = GAITS_PER_RUN) -> list[dict]:
    """`return_map.evolved_gaits(run, top=top)`, computed once per run object (the report's table and its
    figure read the same rows)."""
    from ..return_map import evolved_gaits

    held = _GAITS.setdefault(run, {})
    if top not in held:
        held[top] = evolved_gaits(run, top=top)
    return held[top]


def remember_gaits(run: RunData, top: int, rows: list[dict]) -> None:
    """Keep `rows` as `gaits_of(run, top)`: the gaits found for this run elsewhere (the report's forked process)."""
    _GAITS.setdefault(run, {})[top] = rows


#: Below this many brachiators with a fixed point, the periodicity against their multiplier is not drawn.
GAITS_MIN = 3


def periodicity_vs_multiplier_of_run(run: RunData) -> Figure | None:
    """`periodicity_vs_multiplier` of the run's longest distinct brachiators (`gaits_of`); None below
    `GAITS_MIN` of them with a fixed point."""
    rows = gaits_of(run)
    if sum(bool(r["converged"]) for r in rows) < GAITS_MIN:
        return None
    return periodicity_vs_multiplier(rows)


FILMSTRIP = declare(FigureSpec(
    "fig2_filmstrip", "Fig. 2: eight evenly spaced moments of one swing of the run's best brachiator, from grab to "
    "grab, on the same stretch of ceiling with its handholds marked.", 10, filmstrip, ("fig2",),
    "the best brachiator has no trajectory"))
PARETO = declare(FigureSpec(
    "fig3_pareto_first_generation", "Fig. 3: distance against efficiency of every brachiator of the first "
    "generation, its first two Pareto fronts marked.", 20, pareto_chart, ("fig3",),
    "the first generation has no measured brachiator"))
PERIODICITY_VS_DISTANCE = declare(FigureSpec(
    "fig4_periodicity_vs_distance", "Fig. 4: periodicity against distance of every brachiator of the last "
    "generation.", 30, periodicity_vs_distance, ("fig4",),
    "no brachiator of the last generation has both a distance and a periodicity"))
MEANS = declare(FigureSpec(
    "fig5_mean_periodicity_vs_mean_distance", "Fig. 5: the population's mean periodicity against its mean distance, "
    "one point a generation, coloured by generation.", 40, mean_periodicity_vs_mean_distance, ("fig5",),
    "no generation has a finite mean distance and mean periodicity"))
EFFICIENCY_VS_PERIODICITY = declare(FigureSpec(
    "fig6_efficiency_vs_periodicity", "Fig. 6: efficiency against periodicity of every brachiator of the last "
    "generation.", 50, efficiency_vs_periodicity, ("fig6",),
    "no brachiator of the last generation has both a periodicity and an efficiency"))
HISTORY = declare(FigureSpec(
    "history", "The best and mean distance and efficiency of each generation, and the first Pareto front every "
    "ten generations.", 60, history, (), "the run has no generation"))
HYPERVOLUME = declare(FigureSpec(
    "hypervolume_per_generation", "The hypervolume of each run's population per generation: the area its "
    "points dominate once distance is divided by the ceiling and efficiency η mapped to η/(η + 1 m/J).", 70,
    hypervolume_per_generation, (), "no run's generations.parquet has hypervolume_u", scope="runs"))
TORQUES = declare(FigureSpec(
    "torque_curves", "The torques of motors A and B over a swing, as the model applies them, of up to four "
    "brachiators spread along the last generation's first front.", 80, torque_curves, (),
    "the last generation has no brachiator"))
RETURN_MAP = declare(FigureSpec(
    "return_map", "The best brachiator's grab states swing after swing, and how far each is from the nearest fixed "
    "point of its swing map.", 90, return_map, (), "the best brachiator makes fewer than 2 grabs: no return map"))
PERIODICITY_VS_MULTIPLIER = declare(FigureSpec(
    "periodicity_vs_multiplier", "The paper's periodicity of the run's longest distinct brachiators against the "
    "largest Floquet multiplier of the periodic gait each is nearest.", 100, periodicity_vs_multiplier_of_run, (),
    f"fewer than {GAITS_MIN} of the longest brachiators have a fixed point: too few to draw"))

#: The figures drawn from one run, in the report's order.
RUN_FIGURES: tuple[FigureSpec, ...] = tuple(registered("run"))

#: The builders by name (what `RUN_FIGURES` holds, as a mapping).
FIGURES: dict[str, Callable[[RunData], Figure | None]] = {s.name: s.draw for s in RUN_FIGURES}


# -- the paper's figures on demand (`brachiate figures`) -----------------------------------------

#: The resolutions `write_figures` accepts [dots per inch].
DPI_RANGE = (50, 1200)


class FigureError(ValueError):
    """Figures that cannot be written as asked: an unknown format, or a resolution out of `DPI_RANGE`."""


def check_figure_options(*, fmt: str, dpi) -> None:
    """FigureError unless `fmt` is one of placement.FORMATS and `dpi` a whole number within `DPI_RANGE`."""
    if fmt not in placement.FORMATS:
        raise FigureError(f"unknown figure format {fmt!r} (known: {', '.join(placement.FORMATS)})")
    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or not DPI_RANGE[0] <= dpi <= DPI_RANGE[1]:
        raise FigureError(f"dpi must be a whole number within [{DPI_RANGE[0]}, {DPI_RANGE[1]}], got {dpi!r}")


#: The resolution of `write_figures` unless told [dots per inch] (placement.PRINT_DPI: a paper's).
PRINT_DPI = 300


def write_figures(run_dir, out=None, *, fmt: str = "png", dpi: int = PRINT_DPI, names=None,
                  on_figure=None) -> list:
    """Write every figure of the registry (`registered`, in its order) of the run in `run_dir` as OUT/NAME.FMT,
    at `dpi` for the pixels of a PNG (and the images inside an SVG or PDF); return the files written.

    `out`: default RUN_DIR/figures for a finished run (an unfinished run's folder is its run's alone: give
    `out`). `names`: only those figures (in the registry's order), FigureError for a name not declared. A
    figure with nothing to draw is left out (`on_figure(name, None)` says so, as it names each figure written
    with its path). FigureError for a bad format or dpi, RunFolderError for a folder that is not a run
    or an `out` that is not a folder, before anything is written.
    """
    from pathlib import Path

    from .. import runs
    from ..evolution.run import is_finished
    from .data import load

    check_figure_options(fmt=fmt, dpi=dpi)
    unknown = sorted(set(names or ()) - set(REGISTRY))
    if unknown:
        raise FigureError(f"no figure named {unknown[0]!r} (known: {', '.join(s.name for s in registered())})")
    folder = Path(run_dir)
    run = load(folder)
    if out is None:
        if not is_finished(folder):
            raise runs.RunFolderError(f"{folder}: the run is not finished, and its folder is its run's alone; "
                                      "give the figures another folder (--out)")
        out = folder / "figures"
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise runs.RunFolderError(f"{out}: exists and is not a folder")
    runs.make_dirs(out)
    written = []
    for spec in registered():
        if names and spec.name not in names:
            continue
        fig = spec.draw(run if spec.scope == "run" else [run])
        if fig is None:
            if on_figure is not None:
                on_figure(spec.name, None)
            continue
        path = out / f"{spec.name}.{fmt}"
        placement.save(fig, path.with_suffix(""), formats=(fmt,), dpi=dpi)
        written.append(path)
        if on_figure is not None:
            on_figure(spec.name, path)
    return written
