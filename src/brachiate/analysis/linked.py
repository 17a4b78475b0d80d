"""The linked scatter: every individual of a run in (D, η) and (D, P), and any of them in motion on a click.

One HTML fragment (markup, its data as JSON, and its script, all inline) serves three places
(docs/explore.md):

- `brachiate explore` (`analysis.explore`) shows it with an API: a click asks the server for the
  individual, which simulates it on demand (`brachiator`);
- report.html (`report_fragment`) embeds the brachiators of each generation's front, within
  `REPORT_BUDGET` bytes, so that a click animates any of them with no server and no request;
- a notebook (`RunData._repr_html_`) shows the report's fragment inline.

The fragment loads nothing: its script is `templates/linked.js` of this package (which draws the brachiator
with `templates/brachiator.js`, as the report's player does), its style
`templates/linked.css`, both inline. This module reads no run folder (it takes a run's columns), so
that `analysis.data` can use it.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from ..genome import GENE_NAMES, KNOTS, split
from ..runs import json_safe
from ..simulation import simulate

TEMPLATES = Path(__file__).with_name("templates")
#: Frames a second of a brachiator sent by the explorer's API.
API_FPS = 25.0
#: Frames a second of a brachiator embedded in report.html (and in a notebook).
REPORT_FPS = 10.0
#: The most bytes of embedded brachiators (their JSON: trajectory, grabs, genome) in one report.html.
REPORT_BUDGET = 2 * 1024 * 1024
#: The measures of a point shown in the page, as in individuals.parquet.
MEASURES = ("distance", "energy", "efficiency", "periodicity", "cost_of_transport", "swings", "stop_reason",
            "sim_time")
#: Angles are sent as int16 in mrad (wrapped to (-π, π]), times as float32.
ANGLE_SCALE = 1000.0


class LinkedError(ValueError):
    """A request of the linked scatter that cannot be met: a row that does not exist."""


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()).decode()


def _angles(a: np.ndarray) -> str:
    wrapped = np.angle(np.exp(1j * np.asarray(a, dtype=float)))
    return _b64(np.round(wrapped * ANGLE_SCALE).astype(np.int16))


def _value(v):
    """A number for the page's JSON: finite rounded to 6 significant digits, else "inf", "-inf", "nan"."""
    v = float(v)
    return float(f"{v:.6g}") if math.isfinite(v) else json_safe(v)


def points(individuals: dict[str, np.ndarray]) -> dict:
    """The scatter's columns: every individual's generation, index, rank and D, η, P (non-finite as text)."""
    out = {"generation": individuals["generation"].astype(int).tolist(),
           "index": individuals["index"].astype(int).tolist(),
           "rank": individuals["rank"].astype(int).tolist()}
    for m in ("distance", "efficiency", "periodicity"):
        out[m] = [_value(v) for v in individuals[m]]
    return out


def genome_of(individuals: dict[str, np.ndarray], row: int) -> list[float]:
    """Row `row`'s 25 genes; LinkedError for a row that does not exist."""
    n = len(individuals["generation"])
    if isinstance(row, bool) or not isinstance(row, (int, np.integer)) or not 0 <= row < n:
        raise LinkedError(f"no individual at row {row!r} (the run has rows 0 to {n - 1})")
    return [float(individuals[g][row]) for g in GENE_NAMES]


def brachiator(individuals: dict[str, np.ndarray], row: int, *, body, settings, fps: float = API_FPS) -> dict:
    """Row `row` of individuals.parquet for the page: its genome, measures (the table's), and its motion
    simulated again (`brachiate.simulate(..., record=True)`) at about `fps` frames a second: the
    trajectory (times; the support arm, torso and free arm angles; the swing of each frame), the handholds,
    the grab states and the torque knots. LinkedError for a row that does not exist."""
    genome = genome_of(individuals, row)
    every = max(1, round(1.0 / (fps * settings.dt)))
    res = simulate(genome, body=body, settings=settings, record=True, record_every=every)
    tr = res.trajectory
    parts = split(np.asarray(genome))
    measures = {m: (individuals[m][row].item() if m != "stop_reason" else str(individuals[m][row]))
                for m in MEASURES}
    doc = {
        "row": int(row),
        "generation": int(individuals["generation"][row]),
        "index": int(individuals["index"][row]),
        "rank": int(individuals["rank"][row]),
        "genes": list(GENE_NAMES),
        "genome": genome,
        "measures": json_safe(measures),
        "resimulated": json_safe({"distance": res.distance, "efficiency": res.efficiency,
                                  "periodicity": res.periodicity, "swings": res.swings}),
        "body": body.to_dict(),
        "simulation": settings.to_dict(),
        "knot_dt": settings.knot_dt,
        "torques": {"A": [float(x) for x in parts.knots_a], "B": [float(x) for x in parts.knots_b]},
        "handholds": [float(tr.hold[0])] + [g.x for g in res.grabs],
        "grabs": {"t": [g.t for g in res.grabs], "alpha": [g.alpha for g in res.grabs],
                  "theta": [g.theta for g in res.grabs], "omega": [g.omega for g in res.grabs]},
        "start": [float(x) for x in parts.start],
        "trajectory": {
            "n": len(tr),
            "t": _b64(tr.t.astype(np.float32)),
            "phi_s": _angles(tr.phi_s),
            "theta": _angles(tr.theta),
            "phi_f": _angles(tr.phi_f),
            "swing": _b64(tr.swing.astype(np.int16)),
            "scale": ANGLE_SCALE,
        },
    }
    assert len(parts.knots_a) == KNOTS
    return doc


def reference_points(front) -> dict | None:
    """A reference front (`analysis.fronts.Front`) for the scatter: its D, η, P, sorted by distance."""
    if front is None:
        return None
    order = np.argsort(front.columns["distance"])
    return {"name": front.path.name,
            **{m: [_value(v) for v in front.columns[m][order]] for m in ("distance", "efficiency", "periodicity")}}


def matching_front(config, folders) -> object | None:
    """The first reference front in `folders` (each a folder of `<name>.parquet` fronts, results/fronts/)
    made with this run's body, step and search bounds, or None; a damaged front file is passed over."""
    import pyarrow.parquet as pq

    from ..body import Body
    from .fronts import METADATA_KEY, FrontError, load_front

    for folder in folders:
        for path in sorted(Path(folder).glob("*.parquet")):
            try:  # the metadata first (cheap): only a front of this body is read whole and checked
                meta = json.loads((pq.read_schema(path).metadata or {})[METADATA_KEY])
                if Body.from_dict(meta["body"]) != config.body:
                    continue
                front = load_front(path)
            except (FrontError, OSError, ValueError, KeyError, TypeError):
                continue
            if (front.body == config.body and front.bounds == config.genome
                    and front.settings.dt == config.simulation.dt):
                return front
    return None


def _asset(name: str) -> str:
    return (TEMPLATES / name).read_text(encoding="utf-8")


def _script_json(doc) -> str:
    """JSON safe inside a <script> element (no "</" to close it early)."""
    return json.dumps(doc, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")


def fragment(data: dict, *, uid: str | None = None) -> str:
    """The linked scatter as one HTML fragment: a <div>, its data and its script, inline.

    `data`: "name", "points" (`points`), "last_generation", and optionally "reference" (`reference_points`),
    "embedded" (row -> `brachiator`), "api" (the URL prefix of the explorer's API: a click asks it),
    "notice" (a line shown above the views). `uid`: the element's id (default: from the data, so that the
    same data give the same bytes).
    """
    text = _script_json(data)
    uid = uid or "bl" + hashlib.sha256(text.encode()).hexdigest()[:10]  # the same data, the same page bytes
    return (
        f'<div class="brachiate-linked" id="{uid}"></div>\n'
        f'<style>{_asset("linked.css")}</style>\n'
        f'<script type="application/json" id="{uid}-data">{text}</script>\n'
        f'<script>{_asset("brachiator.js")}\n{_asset("svgkit.js")}\n{_asset("linked.js")}\nwindow.brachiateLinked.mount("{uid}");</script>\n'
    )


def embed_fronts(individuals: dict[str, np.ndarray], *, body, settings, budget: int = REPORT_BUDGET,
                 fps: float = REPORT_FPS) -> tuple[dict[int, dict], int]:
    """The brachiators of each generation's front (rank 1), simulated and kept while their JSON fits in
    `budget` bytes: the last generation's first, then the earlier ones back to the first; a genome met
    before is kept once (its first row). Returns (row -> brachiator, how many front members were left out)."""
    gen, rank = individuals["generation"], individuals["rank"]
    genes = np.column_stack([individuals[g] for g in GENE_NAMES])
    embedded: dict[int, dict] = {}
    seen: set[bytes] = set()
    used, left = 0, 0
    for g in sorted(set(gen.tolist()), reverse=True):
        for row in np.flatnonzero((gen == g) & (rank == 1)):
            key = genes[row].tobytes()
            if key in seen:
                continue
            seen.add(key)
            doc = brachiator(individuals, int(row), body=body, settings=settings, fps=fps)
            size = len(_script_json(doc))
            if used + size > budget:
                left += 1
                continue
            used += size
            embedded[int(row)] = doc
    return embedded, left


def default_fronts() -> list[Path]:
    """Where reference fronts are looked for: results/fronts/ of the current folder, and of the checkout the
    package runs from (where it is one)."""
    here = [Path.cwd() / "results" / "fronts", Path(__file__).resolve().parents[3] / "results" / "fronts"]
    out: list[Path] = []
    for p in here:
        if p.is_dir() and all(not p.samefile(q) for q in out):
            out.append(p)
    return out


def run_fragment(run, *, budget: int = REPORT_BUDGET, fronts=None, uid: str | None = None) -> str:
    """The linked scatter of one run (an `analysis.data.RunData`) with each generation's front embedded:
    what report.html and a notebook show. `fronts`: folders of reference fronts to look in (None:
    `default_fronts`)."""
    cfg = run.config
    fronts = default_fronts() if fronts is None else fronts
    embedded, left = embed_fronts(run.individuals, body=cfg.body, settings=cfg.simulation, budget=budget)
    notice = (f"Each generation's front is embedded ({len(embedded)} brachiators); a click on any other point "
              "shows its measures, `brachiate explore RUN_DIR` animates every one.")
    if left:
        notice += f" {left} front members were left out to keep the page within {budget // 1024} KiB."
    data = {"name": run.name, "points": points(run.individuals), "last_generation": run.last_generation,
            "embedded": {str(k): v for k, v in embedded.items()},
            "reference": reference_points(matching_front(cfg, fronts)) if fronts else None,
            "notice": notice}
    return fragment(data, uid=uid)


def report_fragment(runs, *, budget: int = REPORT_BUDGET) -> str:
    """The linked scatter of every run of a report, one after the other, `budget` bytes shared among them."""
    runs = list(runs)
    share = budget // max(1, len(runs))
    return "\n".join(f"<h3>{_escape(r.name)}</h3>\n{run_fragment(r, budget=share)}" if len(runs) > 1
                     else run_fragment(r, budget=share) for r in runs)


def _escape(text: str) -> str:
    import html

    return html.escape(text)
