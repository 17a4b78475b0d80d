"""A front's parts (each seed's search, an optimiser run's front, a polish) and their merge into the
reference front, with its provenance."""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import cma
import moocore
import numba
import numpy as np

import brachiate
from brachiate.analysis import indicators
from brachiate.analysis.archive import Archive, Recorder
from brachiate.analysis.fronts import load_front, nondominated, write_front
from brachiate.body import get_body
from brachiate.evolution.problem import MEASURES
from brachiate.evolution.tables import CONFIRM_SCHEMA
from brachiate.simulation import Settings
from studies import git_commit

from .plan import compare, name_of
from .readme import write_readme
from .search import POLISH_WAVES, SHORT_LEVELS, SHORT_WAVES, _schedule, search

FRONTS = (("paper", 1.0), ("paper", 2.0), ("gibbon", 1.0))
#: Efficiency of the paper's showcase brachiator (figure 2: 160 m at 0.26 m/J), to compare the fronts with.
SHOWCASE = (160.0, 0.26)

def summary(d, e, complete, ceiling) -> dict:
    d, e, complete = np.asarray(d, float), np.asarray(e, float), np.asarray(complete, bool)

    def best_eff(at_least):
        s = d >= at_least
        return float(e[s].max()) if s.any() else None

    def longest(min_eff):
        s = complete & (e >= min_eff)
        return float(d[s].max()) if s.any() else None

    showcase = bool(np.any((d >= SHOWCASE[0]) & (e >= SHOWCASE[1]) & ((d > SHOWCASE[0]) | (e > SHOWCASE[1]))))
    return {
        "size": int(d.size),
        "complete": int(complete.sum()),
        "longest_complete": longest(0.0),
        "longest_complete_eff_0.5": longest(0.5),
        "efficiency_of_longest_complete": float(e[complete][np.argmax(d[complete])]) if complete.any() else None,
        "best_efficiency_d100": best_eff(100.0),
        "best_efficiency_d160": best_eff(160.0),
        "best_efficiency_d163": best_eff(163.0),
        "best_efficiency_d164": best_eff(164.0),
        "best_efficiency_d_0.99_ceiling": best_eff(0.99 * ceiling),
        "dominates_showcase": showcase,
        "hypervolume": indicators.hypervolume(d, e, ceiling),
    }

def _versions() -> dict:
    return {"brachiate": brachiate.__version__, "cma": cma.__version__, "moocore": moocore.__version__,
            "numpy": np.__version__}


def search_part(body: str, torque_max: float, budget: int, seed: int, out: Path, reuse: bool) -> dict:
    """One seed's confirmed front, as results/fronts/seeds/<name>_seed<seed>.parquet (+ .json: wall time, rejects).

    With `reuse`, a part already there is read instead of searched again, if it was made with this budget
    and schedule (else it is an error: remove it or leave out --reuse).
    """
    name = name_of(body, torque_max)
    path = out / "seeds" / f"{name}_seed{seed}.parquet"
    side = path.with_suffix(".json")
    want = {"seed": seed, "budget": budget, **_schedule()}
    if reuse and path.exists():
        f = load_front(path)
        if compare(f.metadata, want)[0]:  # an argument it does not record (made before it was) is not compared
            raise SystemExit(f"{path}: made with another budget or schedule; remove it or leave out --reuse")
        print(f"  seed {seed}: reused {path.name} ({len(f)} members)", flush=True)
        return _part_of(path, json.loads(side.read_text()))
    print(f"  seed {seed}:", flush=True)
    r = search(body, torque_max, budget, seed, log=lambda s: print(s, flush=True))
    r["method"] = np.array([f"{m} s{seed}" for m in r["method"]], dtype=object)
    provenance = {**want, "evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"],
                  "versions": _versions()}
    write_front(path, r["X"], r["measures"], r["confirmed"], r["method"], torque_max=torque_max, body=r["body"],
                settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    side.write_text(json.dumps({"evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"],
                                "wall_s": round(r["wall_s"], 1), "date": time.strftime("%Y-%m-%d"),
                                "commit": git_commit()}, indent=1) + "\n")
    return r


def _write_part(path: Path, r: dict, torque_max: float, provenance: dict, note: str) -> dict:
    provenance = {**provenance, "evaluations": int(r["evaluations"]), "rejected_at_dt_over_4": int(r["rejected"])}
    write_front(path, r["X"], r["measures"], r["confirmed"], r["method"], torque_max=torque_max, body=r["body"],
                settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    path.with_suffix(".json").write_text(json.dumps(
        {"evaluations": r["evaluations"], "rejected_at_dt_over_4": r["rejected"], "wall_s": round(r["wall_s"], 1),
         "date": time.strftime("%Y-%m-%d"), "commit": git_commit(), "command": provenance["command"], "note": note},
        indent=1) + "\n")
    r["part"] = path.name
    return r


def optimiser_part(arm: str, budget: str, seed: int, out: Path) -> dict:
    """The confirmed archive front of one run of studies.optimisers (`--from-run ARM:BUDGET:SEED`), as the
    part seeds/<name>_<arm>_<budget>_seed<seed>.parquet: a run that found what the searches missed (NSGA-II at
    10x, seed 1, beat the first reference front) is part of the reference from then on."""
    from studies import optimisers

    population, generations = optimisers.parse_budget(budget)
    config = optimisers.run_config(arm, seed, population, generations)
    from brachiate.body import PRESETS

    body = next(k for k, b in PRESETS.items() if b == config.body)
    name = name_of(body, config.genome.torque_max)
    path = out / "seeds" / f"{name}_{arm}_{budget}_seed{seed}.parquet"
    print(f"{path.name}: {arm} at {budget} ({population} x {generations}), seed {seed}", flush=True)
    rec = Recorder()
    t0 = time.perf_counter()
    brachiate.evolve(config, evaluator=rec)
    X, m = rec.archive()
    archive = Archive()
    archive.add(X, {k: m[k] for k in MEASURES}, f"{arm} {budget} s{seed}")
    # not pruned to a few layers first: where more layers than that fail at dt/4 (a run's archive can hold
    # hundreds of step artefacts), a member the run's own front holds would be lost (studies.optimisers
    # confirms the whole archive the same way)
    rejected = archive.confirm_front(config.body, config.simulation)
    r = {**archive.confirmed_front(),
         "evaluations": int(sum(len(x) for x in rec.X)), "rejected": rejected, "wall_s": time.perf_counter() - t0,
         "body": config.body, "settings": config.simulation, "bounds": config.genome}
    command = f"python -m studies.fronts --from-run {arm}:{budget}:{seed}"
    note = (f"the confirmed front of every genome one studies.optimisers run simulated ({arm}, {budget}, "
            f"seed {seed}), made by `{command}`")
    _write_part(path, r, config.genome.torque_max, {"command": command, "arm": arm, "budget_name": budget,
                                                    "seed": seed, "versions": _versions()}, note)
    print(f"  {len(r['X'])} members, {rejected} rejected at dt/4, {r['wall_s']:.0f} s", flush=True)
    return r


def polish_part(body: str, torque_max: float, budget: int, seed: int, out: Path, front_args: str = "",
                from_parts: list[str] | None = None) -> dict:
    """A polish (`--polish SEED`): POLISH_WAVES from the non-dominated members of every stored part of this
    front (searches, optimiser runs, parts of a smaller bound), as seeds/<name>_polish_seed<seed>.parquet;
    with `from_parts`, of those parts only (`regenerate`: the parts declared before it)."""
    name = name_of(body, torque_max)
    path = out / "seeds" / f"{name}_polish_seed{seed}.parquet"
    parts = other_parts(body, torque_max, out, [path.name])
    if from_parts is not None:
        parts = [p for p in parts if p["part"] in from_parts]
    if not parts:
        raise SystemExit(f"{name}: no stored part to polish (compute the front first)")
    X = np.vstack([p["X"] for p in parts])
    m = {k: np.concatenate([np.asarray(p["measures"][k]) for p in parts]) for k in MEASURES}
    method = np.concatenate([np.asarray(p["method"], dtype=object) for p in parts])
    keep = nondominated(m["distance"], m["efficiency"])
    print(f"{path.name}: from {int(keep.sum())} members of {len(parts)} parts, budget {budget}", flush=True)
    r = search(body, torque_max, budget, seed, log=lambda t: print(t, flush=True),
               start=(X[keep], {k: v[keep] for k, v in m.items()}, method[keep]), waves=POLISH_WAVES)
    r["method"] = np.array([x if x.startswith(("random", "start")) or " s" in x else f"{x} polish s{seed}"
                            for x in r["method"]], dtype=object)
    command = (f"python -m studies.fronts --body {body} --torque-max {torque_max:g}{front_args} --reuse "
               f"--polish {seed} --polish-budget {budget}")
    note = (f"a polish (POLISH_WAVES) from the {int(keep.sum())} non-dominated members of the parts "
            f"{', '.join(p['part'] for p in parts)}, made by `{command}`")
    return _write_part(path, r, torque_max, {"command": command, "seed": seed, "budget": budget,
                                             "from_parts": [p["part"] for p in parts],
                                             "polish_waves": _schedule(POLISH_WAVES)["waves"],
                                             "versions": _versions()}, note)


def short_part(body: str, torque_max: float, budget: int, seed: int, out: Path) -> dict:
    """A search of the short gaits (SHORT_WAVES: the ε rungs below 0.15 C) from its own random start, as
    seeds/<name>_short_seed<seed>.parquet: independent of every other part."""
    name = name_of(body, torque_max)
    path = out / "seeds" / f"{name}_short_seed{seed}.parquet"
    print(f"{path.name}: the short gaits, budget {budget}, seed {seed}", flush=True)
    r = search(body, torque_max, budget, seed, log=lambda t: print(t, flush=True), waves=SHORT_WAVES)
    r["method"] = np.array([f"{m} short s{seed}" for m in r["method"]], dtype=object)
    command = f"python -m studies.fronts regenerate --only {path.stem}"
    note = (f"a search of the short gaits (SHORT_WAVES: ε rungs {', '.join(f'{k:g}' for k in SHORT_LEVELS)} C) "
            f"from its own random start, made by `{command}`")
    return _write_part(path, r, torque_max, {"command": command, "seed": seed, "budget": budget,
                                             "short_waves": _schedule(SHORT_WAVES)["waves"],
                                             "versions": _versions()}, note)


def _part_of(path: Path, info: dict) -> dict:
    """A stored part (another search's confirmed front) as `run_front` merges it."""
    f = load_front(path)
    conf = {k: f.columns[k] for k in CONFIRM_SCHEMA.names}
    return {"X": f.X, "measures": f.measures, "confirmed": conf, "method": f.columns["method"],
            "evaluations": info["evaluations"], "rejected": info["rejected_at_dt_over_4"], "wall_s": info["wall_s"],
            "body": f.body, "settings": f.settings, "bounds": f.bounds, "part": path.name,
            "ceiling": indicators.distance_ceiling(f.body, f.settings)}


def other_parts(body: str, torque_max: float, out: Path, searched: list[str]) -> list[dict]:
    """Every stored part of `body` inside these bounds that is not one of the seeds' searches (`searched`):
    an optimiser run's front (`optimiser_part`), a polish (`polish_part`), and the parts of a smaller torque
    bound (a genome within ±1 N·m lies within ±2 N·m: it is a member of that front's search space too)."""
    parts = []
    for t in sorted({1.0, 2.0, torque_max}):
        if t > torque_max:
            continue
        for path in sorted((out / "seeds").glob(f"{name_of(body, t)}_*.parquet")):
            if path.name in searched:
                continue
            f = load_front(path)
            if f.body != get_body(body) or f.settings != Settings():
                raise SystemExit(f"{path}: another body or settings than the front {name_of(body, torque_max)}")
            parts.append(_part_of(path, json.loads(path.with_suffix(".json").read_text())))
    return parts


def run_front(body: str, torque_max: float, budget: int, seeds: list[int], out: Path, reuse: bool = False) -> dict:
    """The front of every part merged: the non-dominated members of their union (all confirmed).

    The parts: each seed's search (`search_part`), and every other part stored for this body inside these
    bounds (`other_parts`)."""
    name = name_of(body, torque_max)
    print(f"{name}: body {body}, torques within ±{torque_max:g} N m, budget {budget} a seed, seeds {seeds}",
          flush=True)
    parts = [search_part(body, torque_max, budget, seed, out, reuse) for seed in seeds]
    searched = [f"{name}_seed{seed}.parquet" for seed in seeds]
    for p, part in zip(parts, searched, strict=True):  # a reused part is named already
        p.setdefault("part", part)
    extra = other_parts(body, torque_max, out, searched)
    for p in extra:
        print(f"  part {p['part']}: {len(p['X'])} members", flush=True)
    parts += extra
    X = np.vstack([p["X"] for p in parts])
    measures = {k: np.concatenate([np.asarray(p["measures"][k]) for p in parts]) for k in MEASURES}
    conf = {k: np.concatenate([np.asarray(p["confirmed"][k]) for p in parts]) for k in parts[0]["confirmed"]}
    method = np.concatenate([np.asarray(p["method"], dtype=object) for p in parts])
    keep = nondominated(measures["distance"], measures["efficiency"])
    seeds_arg = ",".join(str(s) for s in seeds)
    command = (f"python -m studies.fronts --body {body} --torque-max {torque_max:g} --budget {budget} "
               f"--seeds {seeds_arg}")
    provenance = {
        "command": command,
        "seeds": list(seeds),
        "parts": [p["part"] for p in parts],
        "budget": budget,
        "evaluations": int(sum(p["evaluations"] for p in parts)),
        "rejected_at_dt_over_4": int(sum(p["rejected"] for p in parts)),
        **_schedule(),
        "versions": _versions(),
    }
    r = parts[0]
    path = write_front(out / f"{name}.parquet", X[keep], {k: v[keep] for k, v in measures.items()},
                       {k: v[keep] for k, v in conf.items()}, method[keep], torque_max=torque_max, body=r["body"],
                       settings=r["settings"], bounds=r["bounds"], provenance=provenance)
    front = load_front(path)  # what was written reads back and validates
    c = front.columns
    info = {
        **provenance,
        "name": name,
        "body": body,
        "torque_max": torque_max,
        "ceiling": r["ceiling"],
        "wall_s": round(sum(p["wall_s"] for p in parts), 1),
        "wall_s_by_part": {p["part"]: round(p["wall_s"], 1) for p in parts},
        "evaluations_by_part": {p["part"]: int(p["evaluations"]) for p in parts},
        "machine": f"{platform.machine()}, {platform.system()}, Python {platform.python_version()}, "
                   f"{numba.get_num_threads()} threads",
        "commit": git_commit(),
        "date": time.strftime("%Y-%m-%d"),
        "summary": summary(c["distance"], c["efficiency"], c["complete"], r["ceiling"]),
        "summary_by_part": {p["part"]: summary(p["measures"]["distance"], p["measures"]["efficiency"],
                                               np.asarray(p["measures"]["stop_reason"]) == "complete", r["ceiling"])
                            for p in parts},
    }
    (out / f"{name}.json").write_text(json.dumps(info, indent=1) + "\n")
    print(json.dumps(info["summary"], indent=1), flush=True)
    write_readme(out)
    return info
