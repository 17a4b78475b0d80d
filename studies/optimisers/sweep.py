"""The runs of a sweep measured as `studies.optimisers` measures its own, read back instead of run (``--from-sweep
ARM=DIR``), and the comparison on seeds disjoint from the tuning seeds (the section ``optimisers-disjoint`` of
docs/optimisers.md, results/optimisers/disjoint.json).

    nice -n 10 .venv/bin/python -m studies.optimisers --from-sweep epscma=runs/study/optimisers \\
        --from-sweep best=runs/study/orbitcma --from-sweep best_epscma=runs/study/best

**What is read.** DIR is a sweep's folder of run folders (`studies.study` makes them). Its runs of the arm's
algorithm are the arm's, each read as every reader reads a run (hash-checked, `brachiate.evolution.load_config`);
runs of other algorithms are left alone (a sweep may hold several). A run of the arm's algorithm whose config is
not the arm's, setting for setting (`same_arm`: the settings the algorithm does not read apart), makes DIR
refused, as does a DIR with no run of the arm. The budget is each run's own (population ×
generations); a run not yet finished is skipped and counted.

**What is measured** is `studies.optimisers.measure_archive`, the measure of an in-memory run, on the distinct
genomes of the run's individuals.parquet (every member of every generation's population, in the order first
seen). For the paper's algorithm (every child joins the population) that is everything the run simulated, the
in-memory archive. For the others it is not: NSGA-II, the CMA-ES arms and the other pymoo algorithms keep the
best of the old population and the new genomes, so a genome simulated and not kept is in no table. The measure
on those *survivors* can only be worse than or equal to the archive's: every confirmed member of the survivors
is one of the archive, so the hypervolume, the longest 60-swing brachiator and the best η can only be lower,
IGD+ and ε only higher (`studies.optimisers.from_sweep_check` measures both on one seed). Its cost columns are
the run's own (generations.parquet: simulations, distinct genomes, RK4 steps), not the survivors'.

**Cached** in results/optimisers/sweeps/<budget>/<arm>/seed<N>.json, keyed by the run's individuals.parquet
hash and the reference front's: a rerun with more runs in DIR measures only the new ones.
"""

from __future__ import annotations

import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from studies import seed_ranges

#: The arms whose settings were tuned, and on which seeds (docs/optimisers.md, "What the tuning cost").
TUNED = {"epscma": "1–3", "orbitcma": "1–3 (epscma's settings), 100", "best": "1–3, 1–6, 100",
         "best_epscma": "1–3"}
DISJOINT_SECTION = "optimisers-disjoint"


def budget_name(population: int, generations: int) -> str:
    from studies.optimisers import BUDGETS

    for name, pg in BUDGETS.items():
        if pg == (population, generations):
            return name
    return f"{population}x{generations}"


def same_arm(theirs: dict, want: dict) -> list[str]:
    """The settings in which the config `theirs` is not the arm's `want` (both `to_dict()`), leaving out the
    seed, the budget (population, generations), the sections of other algorithms, and, for an algorithm other
    than the paper's and random search, the settings only those read (`studies.optimisers.PAPER_ONLY`)."""
    from studies.optimisers import PAPER_ONLY, _key

    skip = {"seed", "population", "generations"}
    if want["algorithm"] not in ("paper", "random"):
        skip |= set(PAPER_ONLY)
    a, b = _key(theirs), _key(want)
    return sorted(k for k in set(a) | set(b) if k not in skip and a.get(k) != b.get(k))


def arm_runs(arm: str, folder: Path) -> tuple[list[tuple[Path, object]], int]:
    """The finished runs of `arm` in the sweep folder `folder` (each with its config), and how many of the arm's
    runs are not finished yet. ValueError (one line) for a folder that is not a folder of runs, a run of the
    arm's algorithm whose config is not the arm's, or no run of the arm at all."""
    from brachiate.evolution.run import is_finished, load_config
    from studies.optimisers import run_config

    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"--from-sweep {arm}={folder}: not a folder")
    want_algorithm = run_config(arm, 0, 100, 53).algorithm
    found, unfinished, others = [], 0, set()
    for run in sorted(p for p in folder.iterdir() if (p / "config.toml").is_file()):
        config = load_config(run)
        if config.algorithm != want_algorithm:
            others.add(config.algorithm)
            continue
        diff = same_arm(config.to_dict(), run_config(arm, config.seed, config.population,
                                                     config.generations).to_dict())
        if diff:
            raise ValueError(f"--from-sweep {arm}={folder}: {run.name} is not a run of arm {arm} "
                             f"(its config differs in {', '.join(diff)})")
        if is_finished(run):
            found.append((run, config))
        else:
            unfinished += 1
    if not found and not unfinished:  # runs of the arm still running are counted, not refused
        held = f"its runs are of {', '.join(sorted(others))}" if others else "it holds no run"
        raise ValueError(f"--from-sweep {arm}={folder}: no run of arm {arm} ({want_algorithm}); {held}")
    return found, unfinished


def read_tables(run: Path):
    """individuals.parquet and generations.parquet of the finished run `run`, hash-checked, and the commit
    record's hash of individuals.parquet."""
    from brachiate import runs

    _, record = runs.open_run(run)
    if record is None or "files" not in record:
        raise ValueError(f"{run}: not a finished run")
    tables = [runs.table_of(runs.read_checked(run, name, record["files"][name]), str(run / name))
              for name in ("individuals.parquet", "generations.parquet")]
    return (*tables, record["files"]["individuals.parquet"])


def archive_of(individuals) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The distinct genomes of an individuals table, in the order first seen, with their measures (the shape of
    `brachiate.analysis.archive.Recorder.archive`)."""
    from brachiate.evolution.problem import MEASURES
    from brachiate.genome import GENE_NAMES

    ind = individuals.to_pydict()
    X = np.column_stack([np.asarray(ind[g], dtype=float) for g in GENE_NAMES])
    _, first = np.unique(X, axis=0, return_index=True)
    first.sort()
    m = {}
    for k in MEASURES:
        v = np.asarray(ind[k], dtype=object if k == "stop_reason" else None)
        m[k] = v[first]
    return X[first], m


def measure_run(arm: str, run: str, front_path: str) -> dict:
    """One finished run of `arm` (its folder `run`) measured as `studies.optimisers.measure_archive` measures an
    in-memory run, on its survivors (the module's docstring says what that is)."""
    from brachiate.evolution.run import load_config
    from studies.optimisers import measure_archive, run_config

    run = Path(run)
    config = load_config(run)
    want = run_config(arm, config.seed, config.population, config.generations)
    individuals, generations, digest = read_tables(run)
    X, m = archive_of(individuals)
    # a run made before the run loop counted its work has no distinct_evaluations or steps: None, "not counted"
    last = {k: (generations.column(k)[-1].as_py() if k in generations.schema.names else None)
            for k in ("evaluations", "distinct_evaluations", "steps")}
    last = {k: None if v is None or v < 0 else int(v) for k, v in last.items()}
    out = measure_archive(want, X, m, front_path, arm=arm, budget=budget_name(config.population, config.generations),
                          evaluations=last["evaluations"], recorded=last["evaluations"],
                          distinct=last["distinct_evaluations"], steps=last["steps"])
    return {**out, "source": "sweep", "run": shown(run), "individuals_sha256": digest,
            "survivors_distinct": len(X), "individual_rows": individuals.num_rows,
            "generations_run": generations.num_rows}


def shown(path: Path) -> str:
    """A run or sweep folder as results and docs name it: its last parts from ``runs/`` (``runs/study/NAME/RUN``),
    never a machine's own path."""
    parts = Path(path).resolve().parts
    return "/".join(parts[parts.index("runs"):]) if "runs" in parts else "/".join(parts[-3:])


def cache_file(cache: Path, budget: str, arm: str, seed: int) -> Path:
    return cache / budget / arm / f"seed{seed}.json"


def cached(cache: Path, arm: str, run: Path, config, front_sha: str) -> dict | None:
    """The cached measure of `run`, or None if missing, or of other bytes or another reference front."""
    from brachiate import runs
    from studies.optimisers import HARNESS_VERSION

    p = cache_file(cache, budget_name(config.population, config.generations), arm, config.seed)
    try:
        r = json.loads(p.read_text())
        _, record = runs.open_run(run)
    except (OSError, ValueError):
        return None
    if (r.get("harness") != HARNESS_VERSION or r.get("reference_front_sha256") != front_sha or record is None
            or r.get("individuals_sha256") != record.get("files", {}).get("individuals.parquet")):
        return None
    return r


def measure_all(sweeps: list[tuple[str, Path]], cache: Path, front: Path, workers: int) -> tuple[list[dict], dict]:
    """Every finished run of each (arm, folder), measured or read from the cache; and the counts. ValueError
    (one line) for a folder refused by `arm_runs`, or two runs of one arm, budget and seed."""
    from studies.optimisers import _init_worker, sha256, write_cached

    sha = sha256(front)
    found, counts = [], {"runs": 0, "cached": 0, "computed": 0, "unfinished": 0}
    seen: dict[tuple, Path] = {}
    for arm, folder in sweeps:
        runs_, unfinished = arm_runs(arm, folder)
        counts["unfinished"] += unfinished
        for run, config in runs_:
            key = (arm, budget_name(config.population, config.generations), config.seed)
            if key in seen:
                raise ValueError(f"--from-sweep {arm}: seed {config.seed} at budget {key[1]} twice "
                                 f"({seen[key]} and {run})")
            seen[key] = run
            found.append((arm, run, config))
    counts["runs"] = len(found)
    rows, todo = [], []
    for arm, run, config in found:
        r = cached(cache, arm, run, config, sha)
        (rows.append(r) if r is not None else todo.append((arm, str(run))))
    counts["cached"] = len(rows)
    if todo:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
        with Progress(*columns, console=Console(stderr=True, width=120)) as bar:
            job = bar.add_task("sweep runs measured", total=len(todo))
            if workers <= 1:
                results = (measure_run(arm, run, str(front)) for arm, run in todo)
                for r in results:
                    write_cached(cache, r)
                    rows.append(r)
                    bar.advance(job)
            else:
                with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"),
                                         initializer=_init_worker) as pool:
                    futures = [pool.submit(measure_run, arm, run, str(front)) for arm, run in todo]
                    for f in as_completed(futures):
                        r = f.result()
                        write_cached(cache, r)
                        rows.append(r)
                        bar.update(job, advance=1, description=f"{r['budget']} {r['arm']} seed {r['seed']}")
        counts["computed"] = len(todo)
    return rows, counts


def label(r: dict) -> str:
    """The group a row is compared in: the arm, marked where it was read back from a sweep."""
    return f"{r['arm']} (sweep)" if r.get("source") == "sweep" else r["arm"]


def markdown(result: dict) -> str:
    from studies.optimisers import ALPHA, LABELS, METRICS, _cell, cost_lines, pairwise_tables, parse_budget

    st, budgets, groups, runs_ = result["stats"], result["budgets"], result["groups"], result["runs"]
    lines = ["", f"Written by `{result['command']}` ({result['date']}, commit {result['commit'][:7]}); what it "
             "reads and why: the docstring of `studies/optimisers/sweep.py`.", "",
             "Which runs: an arm marked \"(sweep)\" is a sweep's runs read back (`--from-sweep`), on the seeds "
             "that sweep ran, disjoint from every tuning seed, and measured on its *survivors* (every member of "
             "every generation's population, individuals.parquet), not on everything it simulated: for these "
             "algorithms a lower bound on the archive's measure (never better), so that a sweep row that beats "
             "an unmarked one would beat it on its archive too. An unmarked arm is one of the earlier "
             "comparison's runs, run here and measured on its archive (everything it simulated), on seeds "
             f"{seed_ranges(result['cache_seeds'])}: none of these arms was tuned (they run at defaults). The tuned "
             "arms (tuning seeds: " + "; ".join(f"{a} {s}" for a, s in TUNED.items()) + ") appear only as "
             "sweep rows here; their runs on seeds 0–9 are in the earlier section above.", ""]
    lines += ["| arm | its preset, algorithm, settings (a sweep's runs match them) | measured on | budget | seeds "
              "| runs |",
              "| --- | --- | --- | --- | --- | ---: |"]
    for b in budgets:
        for g in groups:
            mine = [r for r in runs_ if r["budget"] == b and r["group"] == g]
            if not mine:
                continue
            r0 = mine[0]
            source = (f"survivors ({'; '.join(sorted({r['run'].rsplit('/', 1)[0] for r in mine}))})"
                      if r0.get("source") == "sweep" else "archive (run here)")
            lines.append(f"| {g} | {r0['preset']}, {r0['algorithm']}{result['settings'].get(r0['arm'], '')} | "
                         f"{source} | {b} | {seed_ranges(r['seed'] for r in mine)} | {len(mine)} |")
    lines += pair_lines(result.get("survivors_against_archive", []))
    filled = {g: [r["seed"] for r in runs_ if r["group"] == g and r.get("cost_from")] for g in groups}
    filled = {g: v for g, v in filled.items() if v}
    if filled:
        lines += ["", "Distinct genomes and RK4 steps of " + ", ".join(f"{g} (seeds {seed_ranges(v)})"
                                                                   for g, v in filled.items())
                  + ": their sweeps' runs were made before the run loop counted them, so they are those of the "
                  "same runs made here in memory (the table above; a run is a function of its config and seed). "
                  "Their other runs' are \"not counted\", and the cost tables' medians are of the counted runs."]
    if result["counts"]["unfinished"]:
        lines += ["", f"Not yet finished, so left out: {result['counts']['unfinished']} run(s) of the sweeps."]
    lines += ["", "Every measure as in the section above: the front of the runs' genomes, each member confirmed "
              "at dt/4 (a member that fails is dropped and the front taken again), against "
              f"{result['reference_front']}; median [95 % bootstrap interval] over the seeds.", ""]
    for b in budgets:
        pop, gen = parse_budget(b)
        present = [g for g in groups if g in st[b]["hv_fraction"]["medians"]]
        if not present:
            continue
        lines += [f"### Disjoint seeds, budget {b} ({pop} × {gen})", "",
                  "| arm | seeds | " + " | ".join(LABELS[m] for m in METRICS) + " | rejected at dt/4 |",
                  "| --- | ---: | " + " | ".join("---:" for _ in METRICS) + " | ---: |"]
        for g in present:
            rows = [r for r in runs_ if r["budget"] == b and r["group"] == g]
            lines.append(f"| {g} | {seed_ranges(r['seed'] for r in rows)} | "
                         + " | ".join(_cell(m, st[b][m]["medians"][g]) for m in METRICS)
                         + f" | {sum(r['rejected_at_dt4'] for r in rows)} |")
        lines += cost_lines([{**r, "arm": r["group"]} for r in runs_], b, present)
        lines += ["Pairwise, two-sided Mann–Whitney U with Holm's correction over the pairs of one measure: each "
                  "cell is A (the chance that the row's run beats the column's, in the measure's better direction) "
                  f"and, bold, where the Holm-adjusted p < {ALPHA}. Rows of different seeds are independent "
                  "samples of the arms' runs; a sweep row's measure is a lower bound (above).", ""]
        lines += pairwise_tables(st[b], present)
    return "\n".join(lines)


def with_memory(sweep_rows: list[dict], memory: dict) -> tuple[list[dict], list[dict]]:
    """The sweep rows, each with the cost its run loop did not count (``distinct``, ``steps``) taken from the same
    run made in memory where there is one (`memory`: (arm, budget, seed) -> its `one_run` row; ``cost_from``
    says so), and the survivors' measures beside the archive's for every such pair."""
    from studies.optimisers import METRICS

    rows, pairs = [], []
    for r in sweep_rows:
        m = memory.get((r["arm"], r["budget"], r["seed"]))
        if m is None:
            rows.append(r)
            continue
        filled = {k: m[k] for k in ("distinct", "steps") if r.get(k) is None and m.get(k) is not None}
        rows.append({**r, **filled, **({"cost_from": "in-memory rerun"} if filled else {})})
        pairs.append({"arm": r["arm"], "budget": r["budget"], "seed": r["seed"], "run": r["run"],
                      **{f"{k}_survivors": r[k] for k in (*METRICS, "front_size")},
                      **{f"{k}_archive": m[k] for k in (*METRICS, "front_size")}})
    return rows, pairs


def pair_lines(pairs: list[dict]) -> list[str]:
    """The survivors' measures against the archive's, per arm and budget: how many runs agree exactly, the
    largest shortfall, and whether the survivors are ever better (they cannot be)."""
    from studies.optimisers import LABELS, METRICS, _num

    if not pairs:
        return []
    lines = ["", "**The survivors against the archive**, where the same run was also made here in memory "
             "(`python -m studies.optimisers --first-seed 30 ...`, cached in results/optimisers/results/): for "
             "each measure, the runs whose survivors' value equals the archive's, and the largest shortfall "
             "(survivors worse by; 0 where all agree). \"Never better\": no run's survivors beat its archive.",
             "", "| arm | budget | seeds | " + " | ".join(LABELS[m] for m in METRICS) + " | never better |",
             "| --- | --- | --- | " + " | ".join("---:" for _ in METRICS) + " | --- |"]
    for key in dict.fromkeys((p["arm"], p["budget"]) for p in pairs):
        mine = [p for p in pairs if (p["arm"], p["budget"]) == key]
        cells, never = [], True
        for m in METRICS:
            sign = 1.0 if METRICS[m] else -1.0  # shortfall > 0: the survivors' value is worse
            short = [sign * (_num(p[f"{m}_archive"]) - _num(p[f"{m}_survivors"])) for p in mine]
            never &= all(x >= -1e-12 for x in short)
            same = sum(x == 0 for x in short)
            cells.append(f"{same} of {len(mine)}, {max(short) + 0.0:.2g}")  # + 0.0: never "-0"
        lines.append(f"| {key[0]} (sweep) | {key[1]} | {seed_ranges(p['seed'] for p in mine)} | " + " | ".join(cells)
                     + f" | {'yes' if never else 'no'} |")
    return lines + [""]


def report(*, sweep_rows: list[dict], cache_rows: list[dict], budgets: list[str], front: Path, docs: Path,
           results: Path, command: str, counts: dict, cache_seeds: list[int], memory: dict | None = None) -> dict:
    """The comparison on disjoint seeds: results/optimisers/disjoint.json and the section of docs/optimisers.md.
    `memory`: the same runs made in memory ((arm, budget, seed) -> row), for their cost and the survivors'
    measures against the archive's (`with_memory`)."""
    import time

    from brachiate.docsection import write_section
    from brachiate.runs import json_safe
    from studies import git_commit
    from studies.optimisers import GOAL_D, PAST_ARMS, ROOT, front_best, sha256, statistics

    sweep_rows, pairs = with_memory(sweep_rows, memory or {})
    rows = [{**r, "group": label(r)} for r in cache_rows + sweep_rows]
    order = list(dict.fromkeys(label(r) for r in cache_rows)) + sorted(
        {label(r) for r in sweep_rows}, key=lambda g: (g.split(" ")[0] in TUNED, g))  # untuned first
    budgets = [b for b in budgets if any(r["budget"] == b for r in rows)]
    stats = statistics([{**r, "arm": r["group"]} for r in rows], budgets, order)
    settings = {a: ", " + ", ".join(f"[{s}] {k} = {v}" for s, kv in ch.items() for k, v in kv.items())
                for a, (_, _, ch) in PAST_ARMS.items()}
    result = {"command": command, "date": time.strftime("%Y-%m-%d"), "commit": git_commit(),
              "reference_front": str(front.relative_to(ROOT)) if front.is_relative_to(ROOT) else str(front),
              "reference_front_sha256": sha256(front), "budgets": budgets, "groups": order, "tuned": TUNED,
              "settings": settings, "counts": counts, "cache_seeds": sorted(set(cache_seeds)),
              "runs": [{**{k: v for k, v in r.items() if k not in ("front", "config")},
                        "front_best_efficiency_goal": front_best(r, GOAL_D)} for r in rows],
              "stats": stats, "survivors_against_archive": pairs}
    results.mkdir(parents=True, exist_ok=True)
    (results / "disjoint.json").write_text(json.dumps(json_safe(result), indent=1) + "\n")
    write_section(docs / "optimisers.md", DISJOINT_SECTION, markdown(result),
                  heading="## The tuned arms on seeds disjoint from their tuning")
    return result

