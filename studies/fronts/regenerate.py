"""`python -m studies.fronts regenerate`: every part of every front (plan.PARTS) made in the order declared,
a part already stored with its arguments skipped, then every front merged from its parts and
results/fronts/README.md rewritten, with the hypervolume by part.

Resuming: a part interrupted mid-search (no .json beside its .parquet) is made again from its start (the
search does not checkpoint); the parts before it are not. Every member of every part was confirmed at dt/4
when the part was made (`search`'s waves, `Archive.confirm_front`); the merge keeps the non-dominated
confirmed members of their union (`parts.run_front`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .plan import FRONT_ARGS, PARTS, format_plan, from_parts, name_of, plan, undeclared

PROG = "python -m studies.fronts regenerate"


def _selected(only: str | None, parts=PARTS):
    """The parts `--only` names (a part, or a front: its parts), and the fronts to merge after them."""
    fronts = [(b, t, budget, seeds) for b, t, budget, seeds in FRONT_ARGS]
    if only is None:
        return list(parts), fronts
    for b, t, budget, seeds in fronts:
        if only == name_of(b, t):
            return [p for p in parts if p.in_front(b, t)], [(b, t, budget, seeds)]
    for p in parts:
        if only == p.name:
            return [p], [f for f in fronts if p.in_front(f[0], f[1])]
    return None, None


def make_part(part, out: Path, parts=PARTS) -> None:
    from .parts import optimiser_part, polish_part, search_part, short_part

    if part.kind == "short":
        short_part(part.body, part.torque_max, part.budget, part.seed, out)
    elif part.kind == "search":
        search_part(part.body, part.torque_max, part.budget, part.seed, out, reuse=False)
    elif part.kind == "optimiser":
        optimiser_part(part.arm, part.budget_name, part.seed, out)
    else:
        polish_part(part.body, part.torque_max, part.budget, part.seed, out, part.front_args,
                    from_parts=from_parts(part, parts))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=None, help="folder of the fronts (default results/fronts)")
    p.add_argument("--only", metavar="NAME", help="one front (torque_max_2, say: its parts) or one part")
    p.add_argument("--dry-run", action="store_true", help="print the plan (parts, done or to do, simulations)")
    a = p.parse_args(argv)
    if a.out is None:
        from . import OUT

        a.out = OUT
    todo_parts, fronts = _selected(a.only)
    if todo_parts is None:
        names = [name_of(b, t) for b, t, *_ in FRONT_ARGS] + [q.name for q in PARTS]
        print(f"{PROG}: error: --only {a.only!r} is neither a front nor a part (one of {', '.join(names)})",
              file=sys.stderr)
        return 2
    if (a.out / "seeds").exists() and not (a.out / "seeds").is_dir():
        print(f"{PROG}: error: {a.out / 'seeds'} is not a folder", file=sys.stderr)
        return 2
    steps = [s for s in plan(a.out) if s.part in todo_parts]
    print(format_plan(steps, undeclared(a.out) if (a.out / "seeds").is_dir() else []), flush=True)
    if a.dry_run:
        return 0
    from .parts import run_front

    (a.out / "seeds").mkdir(parents=True, exist_ok=True)
    for s in steps:
        if s.todo:
            print(f"{s.part.name}: {s.state} ({s.why})", flush=True)
            make_part(s.part, a.out)
    for body, t, budget, seeds in fronts:
        run_front(body, t, budget, list(seeds), a.out, reuse=True)
    return 0
