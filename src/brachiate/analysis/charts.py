"""The report's figures as data for the browser: what each figure of the registry plots, drawn by the page.

A chart is a small JSON document (`chart(name, run)`): its size in CSS pixels, a title, and panels, each with
its axes (labels, linear or log scale, limits, equal aspect) and series (points, lines, horizontal and vertical
guides), every series named by the same id as the matplotlib figure's artist (`figures`: ``points``,
``front1``, ``handholds``, ...), so that a test reads the same values from either. The page's own script
(templates/charts.js) draws each chart as SVG, with no library and no request, so the report needs neither
matplotlib nor the time it takes to lay out and encode a PNG; `brachiate figures` draws the same figures with
matplotlib, at a paper's resolution. No matplotlib here: this module is what lets the report skip it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .data import RunData

#: A CSS pixel is 1/96 inch: the charts are the size of the figures `brachiate figures` draws at 96 dpi.
PX = 96
#: The two widths [CSS px] (placement.ONE and placement.WIDE at 96 dpi) and a one-panel chart's height.
ONE, WIDE, ONE_HEIGHT = 614, 1056, 422
INF_NOTE = "▲ at the edge: +∞"


def _floats(v) -> list:
    """Values as JSON numbers, rounded to 6 significant digits; a non-finite one as None (drawn nowhere)."""
    a = np.asarray(v, dtype=float).ravel()
    return [float(f"{x:.6g}") if np.isfinite(x) else None for x in a]


def _series(kind: str, x=(), y=(), *, id: str | None = None, **style) -> dict:  # noqa: A002 - the artist's gid
    return {"kind": kind, "x": _floats(x), "y": _floats(y), "id": id, **style}


def _limits(v: np.ndarray, pad: float = 0.06) -> list[float]:
    """figures._finite_limits: from 0 (or below) to the largest finite value, padded."""
    f = v[np.isfinite(v)]
    if f.size == 0:
        return [0.0, 1.0]
    lo, hi = float(min(f.min(), 0.0)), float(f.max())
    if hi <= lo:
        hi = lo + 1.0
    return [lo - pad * (hi - lo) * (lo < 0), hi + pad * (hi - lo)]


def points_with_inf(x, y, *, id: str, **style) -> tuple[list[dict], list[float], list[float], int]:  # noqa: A002
    """The finite points of (x, y) as series `id`, those with an infinite coordinate at that axis's edge as
    series ``id + "_inf"`` (triangles), as `figures.scatter_with_inf` draws them; with the axes' limits and how
    many were infinite."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    finite = np.isfinite(x) & np.isfinite(y)
    xlim, ylim = _limits(x), _limits(y)
    out = [_series("points", x[finite], y[finite], id=id, **style)]
    bad = ~finite & ~np.isnan(x) & ~np.isnan(y)
    if bad.any():
        ex = np.where(np.isposinf(x[bad]), xlim[1], np.where(np.isneginf(x[bad]), xlim[0], x[bad]))
        ey = np.where(np.isposinf(y[bad]), ylim[1], np.where(np.isneginf(y[bad]), ylim[0], y[bad]))
        out.append(_series("points", ex, ey, id=id + "_inf", marker="^", size=5, color=style.get("color", "C3")))
    return out, xlim, ylim, int(bad.sum())


def _panel(series, *, title="", xlabel="", ylabel="", note=None, **axes) -> dict:
    return {"title": title, "xlabel": xlabel, "ylabel": ylabel, "note": note, "series": series, **axes}


def _chart(panels, *, width=ONE, height=ONE_HEIGHT, title=None, cols=1, legend=None) -> dict:
    return {"width": width, "height": height, "title": title, "cols": cols, "panels": panels, "legend": legend}


def _corr_note(x, y) -> str:
    from .stats import correlate

    c = correlate(x, y)
    return (f"Pearson r = {c.pearson:.3f}, Spearman ρ = {c.spearman:.3f}\nn = {c.n}"
            + (f", {c.excluded} non-finite left out" if c.excluded else ""))


def _drawable(x, y) -> bool:
    x, y = np.asarray(x, float), np.asarray(y, float)
    return bool((~np.isnan(x) & ~np.isnan(y)).any())


# -- the figures ------------------------------------------------------------------------------------------------


def filmstrip(run: RunData, *, frames: int = 8) -> dict | None:
    """Fig. 2 (`figures.filmstrip`): evenly spaced moments of the middle swing of the best brachiator."""
    from .figures import filmstrip_frames

    res = run.best_result
    strip = filmstrip_frames(run, frames=frames)
    if strip is None:
        return None
    k, times, pts = strip.swing, strip.times, strip.points
    xlim, ylim = list(strip.xlim), list(strip.ylim)
    holds = strip.holds[(strip.holds >= xlim[0]) & (strip.holds <= xlim[1])]
    panels = []
    for j in range(frames):
        h, s, f, p = (pts[n][j] for n in ("hand", "shoulder", "free_hand", "hip"))
        panels.append(_panel([
            _series("hline", [], [0.0], color="0.3", width=3),
            _series("points", holds, np.zeros_like(holds), id="handholds", marker="v", size=5, color="k"),
            _series("line", [h[0], s[0]], [h[1], s[1]], color="C0", width=2.5),
            _series("line", [s[0], f[0]], [s[1], f[1]], color="C9", width=2.5),
            _series("line", [s[0], p[0]], [s[1], p[1]], color="C1", width=5),
            _series("points", [s[0]], [s[1]], color="k", size=2.5),
        ], title=f"t = {times[j] - times[0]:.2f} s", xlabel="x [m]" if j >= frames - 4 else "",
            ylabel="height [m]" if j % 4 == 0 else "", xlim=xlim, ylim=ylim, equal=True))
    rows_ = -(-frames // 4)
    plot_w = WIDE / 4 - 78  # a panel's plot: its cell less charts.js's margins
    height = round(rows_ * (plot_w * (ylim[1] - ylim[0]) / (xlim[1] - xlim[0]) + 72) + 56)
    return _chart(panels, width=WIDE, height=height, cols=4, title=(
        f"Fig. 2 — swing {k + 1} of {res.swings} of the best brachiator ({res.distance:.1f} m, "
        f"{res.efficiency:.3g} m/J); ▼ handholds, ceiling at 0"),
        legend=[{"label": "support arm", "color": "C0"}, {"label": "free arm", "color": "C9"},
                {"label": "torso", "color": "C1"}])


def pareto(run: RunData, generation: int = 0) -> dict | None:
    """Fig. 3 (`figures.pareto_chart`): distance against efficiency of the first generation, fronts 1 and 2."""
    g = run.generation(generation)
    d, e, rank = g["distance"], g["efficiency"], g["rank"]
    if not _drawable(d, e):
        return None
    series, xlim, ylim, n_inf = points_with_inf(d, e, id="points", color="0.6", size=2.5, label="other")
    for r, style in ((1, dict(color="C3", marker="o", size=3.5)), (2, dict(color="C0", marker="s", size=3))):
        fin = (rank == r) & np.isfinite(e)
        order = np.argsort(d[fin])
        series.append(_series("line", d[fin][order], e[fin][order], color=style["color"], width=0.8))
        series.append(_series("points", d[fin], e[fin], id=f"front{r}", label=f"front {r}", **style))
    note = f"{int((d == 0).sum())} of {d.size} failed (D = 0)\n{int((rank > 2).sum())} behind front 2"
    if n_inf:
        note += f"\n{n_inf} with η = +∞ ({INF_NOTE})"
    label = "first generation" if generation == 0 else f"generation {g['generation'][0]}"
    return _chart([_panel(series, title=f"Fig. 3 — Pareto chart of the {label}", xlabel="distance D [m]",
                          ylabel="efficiency η [m/J]", note=note, xlim=xlim, ylim=ylim, legend=True)])


def _last_generation(run: RunData, x: str, y: str, *, xlabel: str, ylabel: str, title: str, color: str):
    g = run.generation(-1)
    if not _drawable(g[x], g[y]):
        return None
    series, xlim, ylim, n_inf = points_with_inf(g[x], g[y], id="points", color=color, size=3)
    note = _corr_note(g[x], g[y]) + (f"\n{n_inf} non-finite ({INF_NOTE})" if n_inf else "")
    return _chart([_panel(series, title=f"{title}, generation {run.last_generation}", xlabel=xlabel,
                          ylabel=ylabel, note=note, xlim=xlim, ylim=ylim)])


def periodicity_vs_distance(run: RunData) -> dict | None:
    """Fig. 4: periodicity against distance of the last generation."""
    return _last_generation(run, "distance", "periodicity", xlabel="distance D [m]",
                            ylabel="periodicity P [1/‖Δs‖]", title="Fig. 4 — periodicity against distance", color="C0")


def efficiency_vs_periodicity(run: RunData) -> dict | None:
    """Fig. 6: efficiency against periodicity of the last generation."""
    return _last_generation(run, "periodicity", "efficiency", xlabel="periodicity P [1/‖Δs‖]",
                            ylabel="efficiency η [m/J]", title="Fig. 6 — efficiency against periodicity", color="C2")


def means(run: RunData) -> dict | None:
    """Fig. 5: the mean periodicity against the mean distance, one point a generation, coloured by it."""
    gen = run.generations
    md, mp, g = gen["mean_distance"], gen["mean_periodicity"], gen["generation"]
    if not _drawable(md, mp):
        return None
    inf_p = int(gen["inf_periodicity"].sum())
    note = _corr_note(md, mp) + (f"\nmeans over finite P; {inf_p} individuals with P = +∞" if inf_p else "")
    return _chart([_panel([_series("points", md, mp, id="points", c=_floats(g), size=3.5)],
                          title="Fig. 5 — mean periodicity against mean distance, per generation",
                          xlabel="mean distance [m]", ylabel="mean periodicity [1/‖Δs‖]", note=note,
                          colorbar="generation")])


def history(run: RunData) -> dict | None:
    """The best and mean distance and efficiency per generation, and the first front every ten generations."""
    gen = run.generations
    g = gen["generation"]
    if not len(g):
        return None
    best_e = np.asarray(gen["max_efficiency"], float)
    fin = np.isfinite(best_e)
    eff = [_series("line", g[fin], best_e[fin], color="C3", label="best"),
           _series("line", g, gen["mean_efficiency"], color="C0", label="mean (finite)"),
           _series("line", g, gen["best_complete_efficiency"], color="C2", dash=True, label="best 60-swing")]
    note = None
    if (~fin).any():
        eff.append(_series("points", g[~fin], np.full((~fin).sum(), np.nan), id="best_inf", marker="^",
                           color="C3", edge="top"))
        note = f"{int((~fin).sum())} generations with best η = +∞ ({INF_NOTE})"
    shown = list(range(0, run.last_generation + 1, 10))
    if shown[-1] != run.last_generation:
        shown.append(run.last_generation)
    fronts = []
    for k, gg in enumerate(shown):
        sel = run.generation(gg)
        front = sel["rank"] == 1
        d, e = sel["distance"][front], np.minimum(sel["efficiency"][front], 1e300)
        order = np.argsort(d)
        u = k / max(1, len(shown) - 1)
        colour = f"rgb({round(255 * (0.1 + 0.8 * u))},77,{round(255 * (0.9 - 0.8 * u))})"
        fronts.append(_series("line", d[order], e[order], color=colour, marker="o", size=2, label=f"gen {gg}",
                              id=f"front_{gg}"))
    return _chart([
        _panel([_series("line", g, gen["max_distance"], color="C3", label="best", id="max_distance"),
                _series("line", g, gen["mean_distance"], color="C0", label="mean", id="mean_distance")],
               title="distance", xlabel="generation", ylabel="distance [m]", legend=True),
        _panel(eff, title="efficiency", xlabel="generation", ylabel="efficiency [m/J]", legend=True, note=note),
        _panel(fronts, title="first front every ten generations", xlabel="distance D [m]",
               ylabel="efficiency η [m/J] (log)", yscale="log", legend=True),
    ], width=WIDE, height=400, cols=3,
        title=f"History of {run.name}: {run.config.algorithm}, preset {run.config.preset}, seed {run.config.seed}")


def hypervolume(run_list: list[RunData]) -> dict | None:
    """The hypervolume of each run's population per generation, one line a run."""
    curves = [(r, r.generations["generation"], np.asarray(r.generations["hypervolume_u"], float))
              for r in run_list if "hypervolume_u" in r.generations]
    curves = [(r, g, h) for r, g, h in curves if np.isfinite(h).any()]
    if not curves:
        return None
    few = len(curves) <= 10
    series = [_series("line", g, h, id=f"hv_{r.name}", color=f"C{j % 10}" if few else "C0",
                      label=r.name if few else None) for j, (r, g, h) in enumerate(curves)]
    top = max(float(np.nanmax(h)) for _, _, h in curves) * 1.08 or 1.0
    title = f"Hypervolume per generation, {len(curves)} run{'s' if len(curves) > 1 else ''}"
    return _chart([_panel(series, title=title, xlabel="generation", ylabel="hypervolume (area in the unit square)",
                          ylim=[0.0, top], legend=few)])


def torque_curves(run: RunData, *, most: int = 4) -> dict | None:
    """Torques A and B over swing time of up to four brachiators along the last generation's first front."""
    from ..genome import split
    from .figures import best_brachiators, knot_times

    best = best_brachiators(run, most=most)
    if not best:
        return None
    knots, t_end = knot_times(run)
    panels = []
    for motor, what in (("A", "support arm"), ("B", "free arm")):
        series = [_series("hline", [], [0.0], color="0.6", width=0.8, id="guide_zero")]
        for j, b in enumerate(best):
            tau = split(b["genome"]).knots_a if motor == "A" else split(b["genome"]).knots_b
            label = f"#{b['index']}: {b['distance']:.1f} m, {b['efficiency']:.3g} m/J, {b['swings']} swings"
            series.append(_series("line", np.r_[knots, knots[-1], t_end], np.r_[tau, 0.0, 0.0], color=f"C{j}",
                                  width=1.5, id=f"torque_{motor}_{b['index']}", label=label if motor == "A" else None))
            series.append(_series("points", knots, tau, color=f"C{j}", size=2.5, id=f"knots_{motor}_{b['index']}"))
        panels.append(_panel(series, title=f"motor {motor} ({what} against the torso)",
                             xlabel="swing time t [s] (knots ●)", ylabel="torque τ [N·m]" if motor == "A" else "",
                             legend=motor == "A"))
    return _chart(panels, width=WIDE, height=420, cols=2,
                  title=f"Torque curves of the best brachiators of {run.name}, generation {run.last_generation}")


def return_map(run: RunData) -> dict | None:
    """The best brachiator's grab states swing after swing, and their distance to the nearest fixed point."""
    from .figures import grab_states_and_fixed_point

    found = grab_states_and_fixed_point(run)
    if found is None:
        return None
    res = run.best_result
    states, fp = found
    k = np.arange(1, len(states) + 1)
    if fp is not None:
        dist = np.linalg.norm(states - fp.state, axis=1)
        mu = fp.multipliers[np.argmax(np.abs(fp.multipliers))] if fp.multipliers.size else complex("nan")
        turn = abs(float(np.degrees(np.angle(mu))))
        top = _panel([_series("line", k, np.maximum(dist, 1e-16), id="distance_to_fixed_point", color="C0",
                              marker="o", size=2)],
                     title=(f"distance to the fixed point s* = ({fp.state[0]:.4f}, {fp.state[1]:.4f}, "
                            f"{fp.state[2]:.4f}); max |μ| = {fp.spectral_radius:.3f} "
                            f"({'stable' if fp.stable else 'unstable'}), {turn:.0f}° a swing; last state "
                            f"{dist[-1]:.3g} from s*"),
                     xlabel="swing k", ylabel="‖s_k − s*‖ (log)", yscale="log", span=2)
    else:
        step = np.linalg.norm(np.diff(states, axis=0), axis=1)
        top = _panel([_series("line", k[1:], np.maximum(step, 1e-16), id="step", color="C0", marker="o", size=2)],
                     title="no fixed point found: step per swing", xlabel="swing k",
                     ylabel="‖s_k − s_(k−1)‖ (log)", yscale="log", span=2)
    names = ("α [rad]", "θ [rad]", "ω [rad/s]")
    panels = [top]
    for a, b in ((0, 1), (1, 2)):
        series = [_series("line", states[:, a], states[:, b], color="0.8", width=0.6),
                  _series("points", states[:, a], states[:, b], id="grab_states", c=_floats(k), size=2.5)]
        if fp is not None:
            series.append(_series("points", [fp.state[a]], [fp.state[b]], id="fixed_point", marker="*", size=8,
                                  color="C3", label="fixed point s*"))
        panels.append(_panel(series, title=f"{names[b].split()[0]} against {names[a].split()[0]} at each grab"
                             + (" (★ s*)" if fp is not None else ""), xlabel=names[a], ylabel=names[b],
                             colorbar="swing"))
    return _chart(panels, width=WIDE, height=730, cols=2,
                  title=f"Return map of the best brachiator of {run.name}: {res.distance:.1f} m in {res.swings} swings")


def periodicity_vs_multiplier(run: RunData) -> dict | None:
    """The paper's periodicity of the longest distinct brachiators against the largest Floquet multiplier of the
    gait each is nearest (`figures.gaits_of`: computed once a run); None below `figures.GAITS_MIN` of them."""
    from .figures import GAITS_MIN, gaits_of

    rows = gaits_of(run)
    ok = [r for r in rows if r["converged"]]
    if len(ok) < GAITS_MIN:
        return None
    x = np.array([r["spectral_radius"] for r in ok], float)
    y = np.array([r["periodicity"] for r in ok], float)
    stable = np.array([r["stable"] for r in ok], dtype=bool)
    note = f"{len(ok)} brachiators" + (f"; {len(rows) - len(ok)} of {len(rows)} without a fixed point (not drawn)"
                                       if len(rows) > len(ok) else "")
    return _chart([_panel([
        _series("vline", [1.0], [], color="0.5", dash=True, id="guide_unit_circle"),
        _series("points", x[stable], y[stable], id="stable", color="C0", size=3, label="stable gait"),
        _series("points", x[~stable], y[~stable], id="unstable", color="C3", marker="x", size=4,
                label="unstable gait"),
    ], title="Periodicity against the stability of the gait", legend=True, note=note,
        xscale="log" if np.all(x > 0) else "linear",
        xlabel="largest |Floquet multiplier| of the nearest periodic gait (log)",
        ylabel="periodicity P [1/‖Δs‖] (the paper's measure)")])


#: The chart of each figure of the registry, by its name: from one run, or from the list of runs
#: (`figures.FigureSpec.scope`). A figure not here is drawn by matplotlib as a PNG in the report.
CHARTS: dict[str, Callable] = {
    "fig2_filmstrip": filmstrip,
    "fig3_pareto_first_generation": pareto,
    "fig4_periodicity_vs_distance": periodicity_vs_distance,
    "fig5_mean_periodicity_vs_mean_distance": means,
    "fig6_efficiency_vs_periodicity": efficiency_vs_periodicity,
    "history": history,
    "hypervolume_per_generation": hypervolume,
    "torque_curves": torque_curves,
    "return_map": return_map,
    "periodicity_vs_multiplier": periodicity_vs_multiplier,
}


def chart(name: str, data) -> dict | None:
    """The chart of figure `name` from `data` (a run, or the list of runs), or None where it has nothing to
    draw; KeyError for a figure that has no chart."""
    return CHARTS[name](data)


def page_charts(html: str) -> dict[str, list[dict]]:
    """The charts a report page holds, by figure name (one a run that shows it, in the page's order): what its
    script draws, read back (the tests compare it with the tables)."""
    import json
    import re

    start = html.index('<script type="application/json" id="charts-data">') + len(
        '<script type="application/json" id="charts-data">')
    charts = json.loads(html[start:html.index("</script>", start)])
    out: dict[str, list[dict]] = {}
    for name, key in re.findall(r'<figure id="([^"]+)" data-chart="([^"]+)">', html):
        out.setdefault(name, []).append(charts[key])
    return out


def series(chart: dict, id: str) -> list[dict]:  # noqa: A002 - the artist's gid
    """The series named `id` of every panel of `chart`."""
    return [s for p in chart["panels"] for s in p["series"] if s.get("id") == id]
