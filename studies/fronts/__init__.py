"""Reference fronts of (distance, efficiency) inside the search bounds (writes results/fronts/).

    .venv/bin/python -m studies.fronts                      # the three fronts below, one after the other
    .venv/bin/python -m studies.fronts --torque-max 2 --seeds 2026,2027   # the paper body at ±2 N·m only
    .venv/bin/python -m studies.fronts --body gibbon --budget 150000
    .venv/bin/python -m studies.fronts --figure             # docs/images/front_periodicity.* from the stored fronts
    .venv/bin/python -m studies.fronts regenerate [--dry-run] [--only NAME] [--out DIR]
                                          # every part of every front in order, those stored skipped

`regenerate` (module `regenerate`, the parts declared in `plan.PARTS`) is the one command that remakes the
stored fronts: the commands below are what each part runs.

Without --torque-max and --body it computes the paper body at ±1 and ±2 N·m
and the gibbon arm at ±1 N·m (results/fronts/README.md has the commands that
made the stored fronts). For each seed one search; its front is
results/fronts/seeds/<name>_seed<N>.parquet, and the reference front is the
non-dominated set of the seeds' union. One search, on one archive:

1. a random first population (brachiate.genome.random_population) starts
   the archive;
2. ε-constraint CMA-ES (`cma`), in the unit cube mapped onto the search
   bounds: for a level D_k (a fraction of the distance ceiling C = 2 L × 60),
   maximise the efficiency subject to D >= D_k; an infeasible genome ranks
   below every feasible one by its shortfall; +inf efficiency is the top of
   the map η/(η+1) (brachiate.analysis.indicators); beside the levels, a run
   maximising distance alone (efficiency breaks ties);
3. three waves (WAVES): explore (long runs from the random start at a large
   step, a few levels), climb (chains of small rises of the level at a small
   step, each run starting from the archive's best for the level below, so an
   efficient gait is carried up the front), refine (every level of LEVELS from
   its own best); all runs of a wave go in lockstep, their genomes simulated
   in one batch, and a run that converges early restarts from its level's best;
4. at the end of each wave, the archive's non-dominated members are
   re-simulated at dt/4 (brachiate.analysis.fronts.confirm); a member whose
   swings, stop reason or distance (1e-6 relative) change is removed and
   counted, and the next ones are confirmed in turn, until the whole front is
   confirmed. Searches thus never restart from a genome that exploits the step.

Every member of the front is kept, 60-swing or not, and marked `complete`:
the reference front is the front of (D, η) inside the bounds. Deterministic
given its seeds: CMA-ES draws from its own generator, and a simulation's
result does not depend on threads. Writes results/fronts/<name>.parquet (the
genes, every measure, torque_max, complete, the confirm columns and the
objective, wave and seed that found it), results/fronts/<name>.json (the
provenance, wall time, rejects and a summary) and results/fronts/README.md from
every .json there. --reuse reads a seed's part instead of searching again
(when made with the same budget and schedule). The budget is per seed and
approximate (a run stops at the end of the generation that spends its share).

The modules: `search` (one search: the schedule, the objective, the waves), `parts` (the parts and
their merge), `readme` (results/fronts/README.md), `periodicity` (`--figure`), `plan` (the parts in order, what is
done, the HV by part) and `regenerate` (the one command).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .parts import (  # noqa: F401 - the study's API, read from here
    FRONTS,
    name_of,
    optimiser_part,
    other_parts,
    polish_part,
    run_front,
    search_part,
    summary,
)
from .periodicity import periodicity_study, periodicity_table  # noqa: F401
from .readme import write_readme  # noqa: F401
from .search import (  # noqa: F401
    DEFAULT_BUDGET,
    LEVELS,
    POLISH_WAVES,
    POPSIZE,
    RANDOM_START,
    WAVES,
    Objective,
    _climb,
    search,
)

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "results" / "fronts"
DOCS = ROOT / "docs"
IMAGES = DOCS / "images"


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["regenerate"]:
        from .regenerate import main as regenerate

        return regenerate(argv[1:])
    p = argparse.ArgumentParser(
        prog="python -m studies.fronts",
        description="Compute reference fronts of (distance, efficiency) inside the search bounds "
                    "(ε-constraint CMA-ES restarts, every member confirmed at dt/4) into results/fronts/, "
                    "or with --figure draw docs/images/front_periodicity.* from the stored fronts.",
    )
    p.add_argument("--torque-max", type=float, choices=(1.0, 2.0), help="torque bound [N m] (default: all fronts)")
    p.add_argument("--body", choices=("paper", "gibbon"), help="body preset (default: all fronts)")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                   help=f"simulations per seed (default {DEFAULT_BUDGET})")
    p.add_argument("--seeds", default="2026",
                   help="comma-separated seeds, one search each, their fronts merged (default 2026)")
    p.add_argument("--reuse", action="store_true",
                   help="read a seed's front from results/fronts/seeds/ when it is there (same budget and schedule)")
    p.add_argument("--out", type=Path, default=OUT, help="folder of the fronts (default results/fronts)")
    p.add_argument("--figure", action="store_true", help="draw the periodicity figure from the stored fronts and stop")
    p.add_argument("--from-run", action="append", default=[], metavar="ARM:BUDGET:SEED",
                   help="first store the confirmed front of this studies.optimisers run as a part (repeatable)")
    p.add_argument("--polish", type=int, metavar="SEED",
                   help="before merging, polish each front from its stored parts (POLISH_WAVES) with this seed")
    p.add_argument("--polish-budget", type=int, default=60_000, help="simulations of a polish (default 60000)")
    a = p.parse_args(argv)
    if a.figure:
        periodicity_study(a.out, IMAGES, DOCS / "optimisers.md")
        return 0
    least = RANDOM_START + 40 * POPSIZE * sum(len(lv) for _, ch in WAVES for lv in ch)
    if a.budget < least:
        p.error(f"--budget must be at least {least}")
    todo = [(b, t) for b, t in FRONTS if (a.body in (None, b)) and (a.torque_max in (None, t))]
    if not todo:
        todo = [(a.body or "paper", a.torque_max or 1.0)]
    try:
        seeds = [int(x) for x in a.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds must be comma-separated integers, got {a.seeds!r}")
    if len(set(seeds)) != len(seeds) or any(x < 0 for x in seeds):
        p.error("--seeds must be distinct integers >= 0")
    runs_ = []
    for spec in a.from_run:
        arm, _, rest = spec.partition(":")
        budget, _, seed = rest.partition(":")
        if not (arm and budget and seed.isdigit()):
            p.error(f"--from-run must be ARM:BUDGET:SEED (nsga2:10x:1, say), got {spec!r}")
        runs_.append((arm, budget, int(seed)))
    if a.polish is not None and a.polish_budget < 2000:
        p.error("--polish-budget must be at least 2000")
    for arm, budget, seed in runs_:
        optimiser_part(arm, budget, seed, a.out)
    for body, t in todo:
        if a.polish is not None:
            front_args = (f" --budget {a.budget}" if a.budget != DEFAULT_BUDGET else "") + f" --seeds {a.seeds}"
            polish_part(body, t, a.polish_budget, a.polish, a.out, front_args)
        run_front(body, t, a.budget, seeds, a.out, a.reuse)
    return 0


if __name__ == "__main__":
    sys.exit(main())
