"""The paper's figures (docs/model.md, What the paper reports) and the run's history, drawn from the run's tables.

Every figure is a matplotlib `Figure` made without pyplot (no global state,
no display needed). Each plotted collection carries a ``gid`` naming what it
is ("points", "front1", "inf", "handholds", …) so tests can check the drawn
data against the tables. A non-finite value is never dropped: it is drawn at
the axis edge with a triangle, and the figure says how many there were.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .data import RunData
from .geometry import stick_points
from .stats import correlate

INF_NOTE = "▲ at the edge: +∞"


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


def _note(ax, text: str) -> None:
    ax.text(0.99, 0.98, text, transform=ax.transAxes, ha="right", va="top", fontsize=8,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.8", "alpha": 0.9})


def _corr_text(c) -> str:
    return (
        f"Pearson r = {c.pearson:.3f} (p = {c.pearson_p:.2g})\n"
        f"Spearman ρ = {c.spearman:.3f} (p = {c.spearman_p:.2g})\nn = {c.n}"
        + (f", {c.excluded} non-finite left out" if c.excluded else "")
    )


# -- fig. 2: the filmstrip ------------------------------------------------------------------------


def filmstrip_swing(run: RunData) -> int:
    """Which swing the filmstrip shows: the middle one of the best brachiator's run (steady gait)."""
    n = run.best_result.swings
    return max(0, n // 2)


def filmstrip(run: RunData, *, frames: int = 8, swing: int | None = None) -> Figure:
    """Fig. 2: evenly spaced frames of one swing of the best brachiator, side by side like film.

    Every panel shows the same stretch of ceiling at the same scale, with the
    run's handholds (the grabs of `simulate(best.json)`) marked on it.
    """
    res = run.best_result
    tr = res.trajectory
    body = run.config.body
    k = filmstrip_swing(run) if swing is None else swing
    rows = np.flatnonzero(tr.swing == k)
    if rows.size == 0:
        rows = np.arange(len(tr))
    times = np.linspace(tr.t[rows[0]], tr.t[rows[-1]], frames)
    pick = rows[np.clip(np.searchsorted(tr.t[rows], times), 0, rows.size - 1)]
    pts = stick_points(tr.hold[pick], tr.phi_s[pick], tr.theta[pick], tr.phi_f[pick], body.arm_length,
                       body.torso_length)
    xs = np.concatenate([pts[n][:, 0] for n in pts])
    x0, x1 = float(xs.min()) - 0.25, float(xs.max()) + 0.25
    holds = np.array([float(tr.hold[0])] + [g.x for g in res.grabs])
    fig = Figure(figsize=(1.7 * frames, 2.8), layout="constrained")
    axes = fig.subplots(1, frames, sharey=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        h, s, f, p = (pts[n][j] for n in ("hand", "shoulder", "free_hand", "hip"))
        ax.axhline(0.0, color="0.3", lw=3)
        hh = ax.scatter(holds, np.zeros_like(holds), marker="v", s=50, color="k", zorder=4)
        hh.set_gid("handholds")
        ax.plot([h[0], s[0]], [h[1], s[1]], color="C0", lw=2.5, label="support arm")
        ax.plot([s[0], f[0]], [s[1], f[1]], color="C9", lw=2.5, label="free arm")
        ax.plot([s[0], p[0]], [s[1], p[1]], color="C1", lw=5, label="torso")
        ax.plot([s[0]], [s[1]], "o", color="k", ms=3)
        ax.set_xlim(x0, x1)
        ax.set_ylim(-2.0 * body.arm_length - 0.15, 0.3)
        ax.set_aspect("equal")
        ax.set_title(f"t = {times[j] - times[0]:.2f} s", fontsize=9)
        ax.set_xlabel("x [m]")
    np.atleast_1d(axes)[0].set_ylabel("height [m] (ceiling at 0)")
    np.atleast_1d(axes)[-1].legend(loc="lower right", fontsize=6)
    fig.suptitle(
        f"Fig. 2 — swing {k + 1} of {res.swings} of the best brachiator ({res.distance:.1f} m, "
        f"{res.efficiency:.3g} m/J); ▼ handholds"
    )
    return fig


# -- fig. 3-6 -------------------------------------------------------------------------------------


def pareto_chart(run: RunData, generation: int = 0) -> Figure:
    """Fig. 3: distance against efficiency in one generation (the first), fronts 1 and 2 marked."""
    g = run.generation(generation)
    d, e, rank = g["distance"], g["efficiency"], g["rank"]
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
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
    label = "first generation" if generation == 0 else f"generation {run.generation(generation)['generation'][0]}"
    ax.set_title(f"Fig. 3 — Pareto chart of the {label}")
    note = f"{failures} of {d.size} failed (D = 0)\n{int(other.sum())} behind front 2"
    if n_inf:
        note += f"\n{n_inf} with η = +∞ ({INF_NOTE})"
    _note(ax, note)
    ax.legend(loc="center right", fontsize=8)
    return fig


def _last_generation_scatter(run: RunData, x: str, y: str, *, xlabel: str, ylabel: str, title: str,
                             color: str) -> Figure:
    """One measure against another over the last generation, with both correlations; edges for ±∞."""
    g = run.generation(-1)
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.add_subplot()
    n_inf = scatter_with_inf(ax, g[x], g[y], gid="points", color=color, s=18)
    c = correlate(g[x], g[y])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(f"{title}, generation {run.last_generation}")
    _note(ax, _corr_text(c) + (f"\n{n_inf} non-finite ({INF_NOTE})" if n_inf else ""))
    return fig


def periodicity_vs_distance(run: RunData) -> Figure:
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


def mean_periodicity_vs_mean_distance(run: RunData) -> Figure:
    """Fig. 5: the population's mean periodicity against its mean distance, one point a generation."""
    data = fig5_data(run)
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.add_subplot()
    col = ax.scatter(data["mean_distance"], data["mean_periodicity"], c=data["generation"], cmap="viridis", s=24)
    col.set_gid("points")
    fig.colorbar(col, ax=ax, label="generation")
    c = correlate(data["mean_distance"], data["mean_periodicity"])
    ax.set_xlabel("mean distance [m]")
    ax.set_ylabel("mean periodicity [1/‖Δs‖]")
    ax.set_title("Fig. 5 — mean periodicity against mean distance, per generation")
    inf_p = int(run.generations["inf_periodicity"].sum())
    _note(ax, _corr_text(c) + (f"\nmeans over finite P; {inf_p} individuals with P = +∞" if inf_p else ""))
    return fig


def efficiency_vs_periodicity(run: RunData) -> Figure:
    """Fig. 6: efficiency against periodicity in the last generation."""
    return _last_generation_scatter(run, "periodicity", "efficiency", xlabel="periodicity P [1/‖Δs‖]",
                                    ylabel="efficiency η [m/J]", title="Fig. 6 — efficiency against periodicity",
                                    color="C2")


def history(run: RunData) -> Figure:
    """Best and mean distance and efficiency per generation, and the first front every ten generations."""
    gen = run.generations
    g = gen["generation"]
    fig = Figure(figsize=(12, 4), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3)
    ax1.plot(g, gen["max_distance"], label="best", color="C3")
    ax1.plot(g, gen["mean_distance"], label="mean", color="C0")
    ax1.set_xlabel("generation")
    ax1.set_ylabel("distance [m]")
    ax1.legend(fontsize=8)
    ax1.set_title("distance")
    best_e = gen["max_efficiency"].astype(float)
    fin = np.isfinite(best_e)
    ax2.plot(g[fin], best_e[fin], label="best", color="C3")
    ax2.plot(g, gen["mean_efficiency"], label="mean (finite)", color="C0")
    ax2.plot(g, gen["best_complete_efficiency"], label="best 60-swing", color="C2", ls="--")
    if (~fin).any():
        top = ax2.get_ylim()[1]
        ax2.scatter(g[~fin], np.full((~fin).sum(), top), marker="^", color="C3", clip_on=False)
        _note(ax2, f"{int((~fin).sum())} generations with best η = +∞ ({INF_NOTE})")
    ax2.set_xlabel("generation")
    ax2.set_ylabel("efficiency [m/J]")
    ax2.legend(fontsize=8, loc="lower right")
    ax2.set_title("efficiency")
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
    ax3.legend(fontsize=7)
    ax3.set_title("first front every ten generations")
    fig.suptitle(f"History of {run.name}: {run.config.algorithm}, preset {run.config.preset}, seed {run.config.seed}")
    return fig


FIGURES = {
    "fig2_filmstrip": filmstrip,
    "fig3_pareto_first_generation": pareto_chart,
    "fig4_periodicity_vs_distance": periodicity_vs_distance,
    "fig5_mean_periodicity_vs_mean_distance": mean_periodicity_vs_mean_distance,
    "fig6_efficiency_vs_periodicity": efficiency_vs_periodicity,
    "history": history,
}


def periodicity_vs_multiplier(rows: list[dict]) -> Figure:
    """The paper's periodicity against the largest Floquet multiplier of the gait each brachiator is near."""
    fig = Figure(figsize=(6.4, 4.6), layout="constrained")
    ax = fig.add_subplot()
    ok = [r for r in rows if r["converged"]]
    x = np.array([r["spectral_radius"] for r in ok])
    y = np.array([r["periodicity"] for r in ok])
    stable = np.array([r["stable"] for r in ok], dtype=bool)
    if ok:
        a = ax.scatter(x[stable], y[stable], color="C0", s=24, label="stable gait")
        a.set_gid("stable")
        b = ax.scatter(x[~stable], y[~stable], color="C3", marker="x", s=30, label="unstable gait")
        b.set_gid("unstable")
        ax.axvline(1.0, color="0.5", ls="--", lw=1)
        ax.legend(fontsize=8, loc="upper right")
    c = correlate(x, y)
    note = f"Spearman ρ = {c.spearman:.3f} (p = {c.spearman_p:.2g}), n = {c.n}"
    failed = len(rows) - len(ok)
    if failed:
        note += f"\n{failed} without a fixed point (not drawn)"
    ax.text(0.02, 0.97, note, transform=ax.transAxes, fontsize=8, va="top")
    if ok and np.all(x > 0):
        ax.set_xscale("log")
    ax.set_xlabel("largest |Floquet multiplier| of the nearest periodic gait (log)")
    ax.set_ylabel("periodicity P [1/‖Δs‖] (the paper's measure)")
    ax.set_title("Periodicity against the stability of the gait")
    return fig
