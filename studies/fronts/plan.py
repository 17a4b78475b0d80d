"""The parts of the reference fronts, declared once in the order they were merged (PARTS), the plan of
`python -m studies.fronts regenerate` (which part is done, which is to do) and the hypervolume by part.

A part is done when its .parquet and its .json are both stored (the .json is written last, so a part
interrupted mid-search has none and is made again, from its start: a search does not checkpoint) and the
arguments recorded in the .parquet's metadata are the part's own (`Part.args`). What is compared is
the arguments and the schedule, not the code: a part made by an older commit of the search, with the same
arguments, counts as done (the commit is in its .json). An argument the stored part does not record (it
was made before that argument was recorded, the search's `waves` for the first searches) is not compared,
and the plan names it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from brachiate.analysis import indicators
from brachiate.analysis.fronts import METADATA_KEY, nondominated

#: A part that moves its front's hypervolume by more than this fraction (of the HV before it), when it is
#: the last part merged or the last independent one (a search or an optimiser run: a polish starts from the
#: parts before it, so it refines the families found and finds no new one), leaves the front "not yet a
#: reference".
HV_TOLERANCE = 0.01
#: The kinds of part that are independent searches of the whole front (the "last independent one" above): a
#: search of the short gaits ("short") is independent too, but tests the front below 0.15 C only, so it is
#: checked as the last part and never stands for a search of the long gaits.
WHOLE_RANGE = ("search", "optimiser")


def name_of(body: str, torque_max: float) -> str:
    t = f"{torque_max:g}"
    return f"torque_max_{t}" if body == "paper" else f"{body}_torque_max_{t}"


@dataclass(frozen=True)
class Part:
    """One part of the fronts: `kind` "search" (one seed's search), "optimiser" (an optimiser run's
    confirmed front), "polish" or "short" (a search of the gaits below 0.15 C, `search.SHORT_WAVES`, from its
    own random start); `budget` the simulations it is asked for (the plan's estimate)."""

    kind: str
    body: str
    torque_max: float
    seed: int
    budget: int
    arm: str = ""  # optimiser parts: the arm and the budget's name (10x)
    budget_name: str = ""
    front_args: str = field(default="", compare=False)  # the front's command's arguments (a polish's command)

    @property
    def name(self) -> str:
        base = name_of(self.body, self.torque_max)
        if self.kind == "search":
            return f"{base}_seed{self.seed}"
        if self.kind == "optimiser":
            return f"{base}_{self.arm}_{self.budget_name}_seed{self.seed}"
        if self.kind == "short":
            return f"{base}_short_seed{self.seed}"
        return f"{base}_polish_seed{self.seed}"

    def in_front(self, body: str, torque_max: float) -> bool:
        """A part of that front: the same body, a bound no larger (a genome within ±1 N·m is within ±2)."""
        return self.body == body and self.torque_max <= torque_max


def _search(body, t, seed, budget):
    return Part("search", body, t, seed, budget)


def _polish(body, t, seed, budget):
    args = " --budget 150000 --seeds 2026" if body == "gibbon" else " --seeds 2026,2027"
    return Part("polish", body, t, seed, budget, front_args=args)


#: Every part of every front, in the order they were made and merged (results/fronts/README.md, "The parts").
PARTS = (
    _search("gibbon", 1.0, 2026, 150_000),
    _search("paper", 1.0, 2026, 250_000),
    _search("paper", 1.0, 2027, 250_000),
    _search("paper", 2.0, 2026, 250_000),
    _search("paper", 2.0, 2027, 250_000),
    Part("optimiser", "paper", 1.0, 1, 51_942, arm="nsga2", budget_name="10x"),
    _polish("gibbon", 1.0, 1, 60_000),
    _polish("paper", 1.0, 1, 60_000),
    _polish("paper", 2.0, 1, 60_000),
    _polish("paper", 1.0, 2, 120_000),
    _polish("paper", 2.0, 2, 120_000),
    _polish("paper", 1.0, 3, 120_000),
    _polish("paper", 2.0, 3, 120_000),
    Part("short", "paper", 1.0, 2028, 150_000),
    Part("optimiser", "paper", 1.0, 0, 51_942, arm="best", budget_name="10x"),
    Part("optimiser", "paper", 1.0, 7, 51_942, arm="best", budget_name="10x"),
)
#: Each front's own arguments: (body, torque bound, budget a seed, seeds).
FRONT_ARGS = (("paper", 1.0, 250_000, (2026, 2027)), ("paper", 2.0, 250_000, (2026, 2027)),
              ("gibbon", 1.0, 150_000, (2026,)))


def from_parts(part: Part, parts=PARTS) -> list[str]:
    """The parts a polish starts from: every part of its front declared before it (file names, sorted)."""
    i = parts.index(part)
    return sorted(f"{q.name}.parquet" for q in parts[:i] if q.in_front(part.body, part.torque_max))


def expected(part: Part, parts=PARTS) -> dict:
    """The arguments a stored part must record to be this part."""
    from .search import POLISH_WAVES, SHORT_WAVES, _schedule

    if part.kind == "short":
        return {"seed": part.seed, "budget": part.budget, "short_waves": _schedule(SHORT_WAVES)["waves"]}
    if part.kind == "search":
        s = _schedule()
        return {"seed": part.seed, "budget": part.budget, **s}
    if part.kind == "optimiser":
        return {"arm": part.arm, "budget_name": part.budget_name, "seed": part.seed}
    return {"seed": part.seed, "budget": part.budget, "from_parts": from_parts(part, parts),
            "polish_waves": _schedule(POLISH_WAVES)["waves"]}


def compare(stored: dict, want: dict) -> tuple[list[str], list[str]]:
    """(the arguments that differ, the arguments the stored part does not record)."""
    norm = json.loads(json.dumps(want))
    differ = [k for k, v in norm.items() if k in stored and stored[k] != v]
    missing = [k for k in norm if k not in stored]
    return differ, missing


def stored_metadata(path: Path) -> dict:
    raw = (pq.read_schema(path).metadata or {}).get(METADATA_KEY)
    return json.loads(raw) if raw else {}


@dataclass
class Step:
    part: Part
    state: str  # "done", "to do", "changed" (stored with other arguments: made again)
    why: str = ""

    @property
    def todo(self) -> bool:
        return self.state != "done"


def plan(out: Path, parts=PARTS) -> list[Step]:
    """The state of every part under `out`/seeds."""
    steps = []
    for part in parts:
        path = out / "seeds" / f"{part.name}.parquet"
        if not path.exists():
            steps.append(Step(part, "to do", "not stored"))
            continue
        if not path.with_suffix(".json").exists():
            steps.append(Step(part, "to do", "interrupted (no .json): made again from its start"))
            continue
        differ, missing = compare(stored_metadata(path), expected(part, parts))
        if differ:
            steps.append(Step(part, "changed", f"stored with other {', '.join(differ)}"))
        else:
            steps.append(Step(part, "done", f"{', '.join(missing)} not recorded" if missing else ""))
    # a part made again changes what every later polish of its front starts from
    for i, s in enumerate(steps):
        if s.todo:
            for later in steps[i + 1:]:
                if (later.part.kind == "polish" and not later.todo
                        and later.part.in_front(s.part.body, s.part.torque_max)):
                    later.state, later.why = "changed", f"starts from {s.part.name}, which is made again"
    return steps


def undeclared(out: Path, parts=PARTS) -> list[str]:
    """Stored parts that PARTS does not declare: the merge takes them (`parts.other_parts` reads every part
    of a front), but regenerate does not make them and the HV by part leaves them out."""
    names = {f"{q.name}.parquet" for q in parts}
    return sorted(p.name for p in (out / "seeds").glob("*.parquet") if p.name not in names)


def format_plan(steps: list[Step], extra: list[str] = ()) -> str:
    lines = [f"{'part':36} {'state':8} {'simulations':>11}  note"]
    for s in steps:
        lines.append(f"{s.part.name:36} {s.state:8} {s.part.budget if s.todo else 0:>11}  {s.why}")
    todo = sum(s.part.budget for s in steps if s.todo)
    lines.append(f"{sum(s.todo for s in steps)} of {len(steps)} parts to make, about {todo} simulations; "
                 "then every front merged from its parts and results/fronts/README.md rewritten")
    if extra:
        lines.append(f"stored but not declared in PARTS (merged, never made): {', '.join(extra)}")
    return "\n".join(lines)


def hv_by_part(parts: list[tuple[str, np.ndarray, np.ndarray]], ceiling: float) -> list[dict]:
    """The front's hypervolume after each part is added, in the order given: rows of the part, its members,
    the HV of the union so far, the increment and the increment as a fraction of the HV before it (None
    for the first part)."""
    rows, d_all, e_all, before = [], np.empty(0), np.empty(0), 0.0
    for name, d, e in parts:
        d_all, e_all = np.concatenate([d_all, np.asarray(d, float)]), np.concatenate([e_all, np.asarray(e, float)])
        keep = nondominated(d_all, e_all)
        d_all, e_all = d_all[keep], e_all[keep]
        hv = indicators.hypervolume(d_all, e_all, ceiling)
        rows.append({"part": name, "members": int(len(d)), "hv": hv, "increment": hv - before,
                     "relative": (hv - before) / before if before > 0 else None})
        before = hv
    return rows


def verdict(rows: list[dict], independent: set[str], tolerance: float = HV_TOLERANCE) -> tuple[bool, str]:
    """(whether the front is a reference, why): not when the last part, or the last of the parts named in
    `independent`, moved the HV by more than `tolerance` of the HV before it, or when that part is the first
    one (nothing independent came after the first search)."""
    if not rows:
        return False, "no part"
    checks = [("the last part", rows[-1])]
    last_free = [r for r in rows if r["part"] in independent]
    if last_free and last_free[-1] is not rows[-1]:
        checks.append(("the last search or optimiser run", last_free[-1]))
    for what, r in checks:
        if r["relative"] is None:
            return False, f"{what}, `{r['part']}`, is the first: no other search has tested it"
        if abs(r["relative"]) > tolerance:
            return False, f"{what}, `{r['part']}`, moved the HV by {r['relative']:+.2%}"
    return True, " and ".join(f"{what}, `{r['part']}`, moved the HV by {r['relative']:+.2%}" for what, r in checks)
