"""Where a figure's notes and legends go: placed after the layout where they cover no data, and checked.

A figure is made by `new_figure` (the Agg canvas at `DPI`, no pyplot, no
global state), its notes and legends are declared with `note` and `legend`,
and `finish` lays it out once and places each of them at the first of nine
spots inside its axes where it covers no data point, line or other
annotation, else outside the axes, right of them. `annotation_overlaps`
checks a finished figure with the renderer's extents: every text box and
legend against the data artists' points in display coordinates (a line
sampled along its length, clipped to its axes by Liang–Barsky). `save`
writes PNG, SVG or PDF with the same bytes for the same figure.

What `finish` is to place is kept here, by figure (a weak registry: a figure
that is dropped leaves nothing behind), not on the figure object.

Only matplotlib: this module knows nothing of runs or of what a figure draws
(`figures` draws them).
"""

from __future__ import annotations

import io
import weakref
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Bbox, ScaledTranslation

from .. import runs

#: Every figure's resolution on screen: the report's PNGs are written at it, shown at their natural size (a CSS
#: pixel is 1/96 inch, so a 10 pt label is 10 pt on the page), and a figure's extents are measured at it.
DPI = 96
#: The resolution of `brachiate figures` unless told (`--dpi`): a paper's.
PRINT_DPI = 300
#: The two widths of every figure [inch]: one axes (`ONE`, with its height), and several side by side (`WIDE`).
ONE = (6.4, 4.4)
WIDE = 11.0
#: The font size of notes, legends and the smaller labels [pt]; the rest is matplotlib's 10 pt.
SMALL = 9
#: The formats a figure is saved in (`save`).
FORMATS = ("png", "svg", "pdf")


def new_figure(figsize: tuple[float, float], *, margins: tuple[float, float, float, float] | None = None) -> Figure:
    """A figure on the Agg canvas at `DPI`, laid out by constrained layout (once, in `finish`), or with fixed
    `margins` (left, bottom, right, top) [inch] around its axes: no layout to compute, which costs about as
    much as drawing the figure (constrained layout is taken up if a box must go outside the axes)."""
    fig = Figure(figsize=figsize, dpi=DPI, layout=None if margins else "constrained")
    if margins:
        (w, h), (left, bottom, right, top) = figsize, margins
        fig.subplots_adjust(left=left / w, bottom=bottom / h, right=1 - right / w, top=1 - top / h)
    FigureCanvasAgg(fig)
    return fig


#: The fixed margins of a one-axes figure [inch]: tick labels and an axis label left and below, a title above.
ONE_AXES = (0.85, 0.6, 0.2, 0.45)


_METADATA = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None, "ModDate": None}}


def save(fig: Figure, base: Path, *, formats: tuple[str, ...] = ("png",), dpi: float = DPI) -> bytes:
    """Write `fig` as base.EXT for each of `formats` (`FORMATS`), atomically, its pixels at `dpi`; return the
    bytes of the first.

    The same figure gives the same bytes: the SVG and PDF have no date, the SVG a fixed hash salt.
    """
    out = []
    for ext in formats:
        if ext not in FORMATS:
            raise ValueError(f"unknown figure format {ext!r} (known: {', '.join(FORMATS)})")
        buf = io.BytesIO()
        with rc_context({"svg.hashsalt": "brachiate"}):
            fig.savefig(buf, format=ext, dpi=dpi, metadata=_METADATA[ext])
        out.append(buf.getvalue())
        runs.atomic_write(base.with_suffix(f".{ext}"), out[-1])
    return out[0]


# -- annotations where the data is not ------------------------------------------------------------

#: The spots tried for a note or legend, in order: (x, y) in axes fraction, the box's alignment there, and
#: the legend location of the same spot.
_SPOTS = (
    (1.0, 1.0, "right", "top", "upper right"), (0.0, 1.0, "left", "top", "upper left"),
    (1.0, 0.0, "right", "bottom", "lower right"), (0.0, 0.0, "left", "bottom", "lower left"),
    (1.0, 0.5, "right", "center", "center right"), (0.0, 0.5, "left", "center", "center left"),
    (0.5, 1.0, "center", "top", "upper center"), (0.5, 0.0, "center", "bottom", "lower center"),
    (0.5, 0.5, "center", "center", "center"),
)
_PAD_IN = 5 / 72  # a note's distance from the axes' edge [inch]
_MARGIN_PX = 2.0  # kept free around a placed box, for the text's metrics at other resolutions
_STEP_PX = 1.5  # a line's sampling along its length, for the hit test


#: What `finish` places in each figure, in the order declared: weak references to a note's Text or a Legend
#: (whose `axes` is where it goes), so that the registry keeps neither the figure nor its artists alive.
_PLACED: weakref.WeakKeyDictionary[Figure, list[weakref.ref]] = weakref.WeakKeyDictionary()


def _placeable(ax, artist) -> None:
    """Let `finish` place `artist` (a note's Text or a Legend of `ax`)."""
    _PLACED.setdefault(ax.get_figure(root=True), []).append(weakref.ref(artist))


def note(ax, text: str) -> Text:
    """A boxed note in `ax`, placed by `finish` where it covers no data."""
    t = ax.text(1.0, 1.0, text, transform=ax.transAxes, fontsize=SMALL, multialignment="left",
                bbox={"boxstyle": "round", "fc": "white", "ec": "0.8", "alpha": 0.9})
    t.set_gid("note")
    _put(ax, t, 0)  # inside from the start, so the first layout makes no room for it outside
    _placeable(ax, t)
    return t


def legend(ax, **kw) -> Legend:
    """`ax.legend(**kw)`, placed by `finish` where it covers no data."""
    leg = ax.legend(**kw)
    _placeable(ax, leg)
    return leg


def _put(ax, artist, spot: int | None, outside: int = 0) -> None:
    """Move a placeable to spot `spot` of `_SPOTS`, or (None) outside the axes, right of it (the `outside`-th
    box there: 0 at the top, 1 at the bottom)."""
    fig = ax.get_figure(root=True)
    if spot is None:
        y, va, loc = (1.0, "top", "upper left") if outside == 0 else (0.0, "bottom", "lower left")
        if isinstance(artist, Legend):
            artist.set_loc(loc)
            artist.set_bbox_to_anchor((1.0, y), transform=ax.transAxes)
        else:
            artist.set_position((1.0, y))
            artist.set_horizontalalignment("left")
            artist.set_verticalalignment(va)
            artist.set_transform(ax.transAxes + ScaledTranslation(_PAD_IN, 0, fig.dpi_scale_trans))
        return
    x, y, ha, va, loc = _SPOTS[spot]
    if isinstance(artist, Legend):
        artist.set_loc(loc)
        artist.set_bbox_to_anchor(None)
        return
    dx = {"left": _PAD_IN, "right": -_PAD_IN, "center": 0.0}[ha]
    dy = {"bottom": _PAD_IN, "top": -_PAD_IN, "center": 0.0}[va]
    artist.set_position((x, y))
    artist.set_horizontalalignment(ha)
    artist.set_verticalalignment(va)
    artist.set_transform(ax.transAxes + ScaledTranslation(dx, dy, fig.dpi_scale_trans))


def extent(artist, renderer) -> Bbox:
    """The display box an annotation covers: a text with its box patch, a legend with its frame."""
    bb = artist.get_window_extent(renderer)
    if isinstance(artist, Text) and artist.get_bbox_patch() is not None:
        artist.update_bbox_position_size(renderer)
        bb = Bbox.union([bb, artist.get_bbox_patch().get_window_extent(renderer)])
    return bb


def _clip_segments(p0: np.ndarray, p1: np.ndarray, box: Bbox) -> tuple[np.ndarray, np.ndarray]:
    """The parts of segments p0→p1 inside `box` (Liang–Barsky); segments wholly outside are dropped."""
    d = p1 - p0
    t0 = np.zeros(len(p0))
    t1 = np.ones(len(p0))
    keep = np.ones(len(p0), dtype=bool)
    for k, (lo, hi) in enumerate(((box.x0, box.x1), (box.y0, box.y1))):
        for q, r in ((p0[:, k] - lo, -d[:, k]), (hi - p0[:, k], d[:, k])):
            with np.errstate(divide="ignore", invalid="ignore"):
                t = q / r
            parallel = r == 0
            keep &= ~(parallel & (q < 0))
            entering = ~parallel & (r < 0)
            leaving = ~parallel & (r > 0)
            t0 = np.where(entering, np.maximum(t0, t), t0)
            t1 = np.where(leaving, np.minimum(t1, t), t1)
    keep &= t0 <= t1
    return (p0 + t0[:, None] * d)[keep], (p0 + t1[:, None] * d)[keep]


def _data_boxes(fig: Figure, renderer) -> list[tuple[str, np.ndarray]]:
    """Every data artist's points in display coordinates, as boxes (x0, y0, x1, y1): a scatter's markers
    with their size, a line sampled along its length with its width and its markers. What an artist's
    clipping hides is left out; reference lines (gid "guide…") and colour bars are not data."""
    px = fig.dpi / 72.0
    out = []
    for ax in fig.axes:
        if getattr(ax, "_colorbar", None) is not None or not ax.get_visible():
            continue
        for artist in list(ax.lines) + list(ax.collections):
            gid = artist.get_gid() or ""
            if not artist.get_visible() or gid.startswith("guide"):
                continue
            clip = ax.bbox if artist.get_clip_on() else fig.bbox
            name = gid or artist.get_label() or type(artist).__name__
            if isinstance(artist, Line2D):
                xy = artist.get_transform().transform(np.asarray(artist.get_xydata(), float))
                half = max(0.5, artist.get_linewidth() * px / 2)
                parts = []
                if artist.get_linestyle() not in ("None", "", " ", "none") and len(xy) > 1:
                    p0, p1 = _clip_segments(xy[:-1], xy[1:], clip)
                    ok = np.isfinite(p0).all(axis=1) & np.isfinite(p1).all(axis=1)
                    p0, p1 = p0[ok], p1[ok]
                    n = np.maximum(1, np.ceil(np.hypot(*(p1 - p0).T) / _STEP_PX)).astype(int)
                    seg = np.repeat(np.arange(len(n)), n + 1)
                    frac = np.concatenate([np.linspace(0, 1, k + 1) for k in n]) if len(n) else np.zeros(0)
                    pts = p0[seg] + frac[:, None] * (p1 - p0)[seg]
                    parts.append(np.column_stack([pts - half, pts + half]))
                if artist.get_marker() not in (None, "None", "", " ", "none"):
                    r = max(half, artist.get_markersize() * px / 2)
                    parts.append(np.column_stack([xy - r, xy + r]))
                boxes = np.vstack(parts) if parts else np.zeros((0, 4))
            elif isinstance(artist, Collection):
                offsets = np.asarray(artist.get_offsets(), float)
                if len(offsets) and artist.get_offset_transform() is not None and len(artist.get_sizes()):
                    xy = artist.get_offset_transform().transform(offsets)
                    sizes = np.broadcast_to(np.asarray(artist.get_sizes(), float), (len(xy),))
                    lw = np.asarray(artist.get_linewidths(), float)
                    r = np.sqrt(sizes) * px / 2 + (lw.max() if lw.size else 0.0) * px / 2
                    boxes = np.column_stack([xy - r[:, None], xy + r[:, None]])
                else:
                    tr = artist.get_transform()
                    pts = [tr.transform(p.vertices) for p in artist.get_paths() if len(p.vertices)]
                    xy = np.vstack(pts) if pts else np.zeros((0, 2))
                    boxes = np.column_stack([xy - 0.5, xy + 0.5])
            else:
                continue
            boxes = boxes[np.isfinite(boxes).all(axis=1)]
            cx, cy = (boxes[:, 0] + boxes[:, 2]) / 2, (boxes[:, 1] + boxes[:, 3]) / 2
            inside = (cx >= clip.x0 - 0.5) & (cx <= clip.x1 + 0.5) & (cy >= clip.y0 - 0.5) & (cy <= clip.y1 + 0.5)
            if inside.any():
                out.append((f"{name} ({ax.get_title() or 'axes'})", boxes[inside]))
    return out


def _annotations(fig: Figure) -> list[tuple[str, object]]:
    """The figure's annotations: notes and other texts, legends, titles, axis labels, figure texts."""
    found = []
    for ax in fig.axes:
        where = ax.get_title() or "axes"
        for t in ax.texts:
            found.append((f"text {t.get_text()[:30]!r} ({where})", t))
        legends = [a for a in ax.artists if isinstance(a, Legend)] + ([ax.get_legend()] if ax.get_legend() else [])
        found += [(f"legend ({where})", leg) for leg in legends]
        for t in (ax.title, ax._left_title, ax._right_title, ax.xaxis.label, ax.yaxis.label):
            found.append((f"label {t.get_text()[:30]!r} ({where})", t))
    found += [(f"figure text {t.get_text()[:30]!r}", t) for t in fig.texts]  # the suptitle is one of them
    found += [("figure legend", leg) for leg in fig.legends]
    return [(n, a) for n, a in found if a.get_visible() and not (isinstance(a, Text) and not a.get_text())]


def _hits(box: Bbox, boxes: np.ndarray, margin: float = 0.0) -> np.ndarray:
    return ((boxes[:, 2] > box.x0 - margin) & (boxes[:, 0] < box.x1 + margin)
            & (boxes[:, 3] > box.y0 - margin) & (boxes[:, 1] < box.y1 + margin))


def _layout(fig: Figure) -> None:
    engine = fig.get_layout_engine()
    if engine is not None and type(engine).__name__ != "PlaceHolderLayoutEngine":
        engine.execute(fig)
    for ax in fig.axes:
        ax.get_xlim()  # the view limits autoscaled now, as a draw would (they are computed lazily)
        ax.apply_aspect()


def finish(fig: Figure) -> Figure:
    """Lay `fig` out once and place its notes and legends where they cover no data and no other annotation:
    the first free spot of `_SPOTS`, else outside the axes (then lay out again). The layout is then fixed,
    so saving it as PNG and SVG does not lay it out twice more (`annotation_overlaps` checks the result)."""
    renderer = fig.canvas.get_renderer()
    placed = [(a.axes, a) for a in (r() for r in _PLACED.get(fig, [])) if a is not None]
    outside: dict[int, int] = {}  # placeable -> its slot outside, once it has gone there
    spots: list = []
    for _ in range(4):  # a box moved outside changes the layout, which may move the others
        _layout(fig)
        data = _data_boxes(fig, renderer)
        obstacles = np.vstack([b for _, b in data]) if data else np.zeros((0, 4))
        mine = {id(a) for _, a in placed}
        fixed = [extent(a, renderer) for _, a in _annotations(fig) if id(a) not in mine]
        taken = [[b.x0, b.y0, b.x1, b.y1] for b in fixed]
        chosen = []
        for k, (ax, artist) in enumerate(placed):
            blocked = np.vstack([obstacles, np.array(taken).reshape(-1, 4)])
            spot = None
            if k not in outside:
                for s in range(len(_SPOTS)):
                    _put(ax, artist, s)
                    if not _hits(extent(artist, renderer), blocked, _MARGIN_PX).any():
                        spot = s
                        break
            if spot is None:
                if k not in outside:
                    outside[k] = sum(1 for j in outside if placed[j][0] is ax)
                _put(ax, artist, None, outside[k])
            chosen.append(spot if spot is not None else -1 - outside[k])
            b = extent(artist, renderer)
            taken.append([b.x0, b.y0, b.x1, b.y1])
        if chosen == spots or not any(s < 0 for s in chosen):  # inside boxes do not change the layout
            break
        spots = chosen
        if fig.get_layout_engine() is None:  # fixed margins have no room outside the axes
            fig.set_layout_engine("constrained")
    fig.set_layout_engine("none")
    return fig


def annotation_overlaps(fig: Figure) -> list[str]:
    """Every annotation of `fig` that covers a data point or another annotation or is cut off by the
    figure's edge, one line each ([]: none).

    Measured with the renderer: each text's box (with its frame) and legend's window extent against the
    data artists' points in display coordinates (`_data_boxes`), after the figure's layout.
    """
    renderer = fig.canvas.get_renderer()
    fig.draw_without_rendering()  # every artist where a draw puts it (axis labels move at draw time)
    data = _data_boxes(fig, renderer)
    notes = [(n, extent(a, renderer)) for n, a in _annotations(fig)]
    found = []
    for n, box in notes:
        for d, boxes in data:
            hit = _hits(box, boxes)
            if hit.any():
                found.append(f"{n} covers {int(hit.sum())} point(s) of {d}")
    for i, (n, a) in enumerate(notes):
        for m, b in notes[i + 1:]:
            w = min(a.x1, b.x1) - max(a.x0, b.x0)
            h = min(a.y1, b.y1) - max(a.y0, b.y0)
            if w > 0.5 and h > 0.5:
                found.append(f"{n} overlaps {m}")
    page = fig.bbox
    for n, box in notes + [(f"axes {ax.get_title()!r} with its ticks", ax.get_tightbbox(renderer))
                           for ax in fig.axes]:
        if box.x0 < page.x0 - 1 or box.y0 < page.y0 - 1 or box.x1 > page.x1 + 1 or box.y1 > page.y1 + 1:
            found.append(f"{n} is cut off by the figure's edge")
    return found

