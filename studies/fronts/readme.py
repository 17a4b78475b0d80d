"""results/fronts/README.md, written from the .json of every front and part there."""

from __future__ import annotations

import json
from pathlib import Path

from brachiate.analysis import indicators
from brachiate.analysis.fronts import load_front

from .plan import FRONT_ARGS, HV_TOLERANCE, PARTS, WHOLE_RANGE, hv_by_part, name_of, undeclared, verdict


def _fmt(v, digits=3):
    return "–" if v is None else f"{v:.{digits}f}"


def hv_section(out: Path, parts=PARTS) -> list[str]:
    """The README's "HV by part": for each front, its HV after each stored part is added, in the order
    merged (plan.PARTS), and whether the last part moved it by more than HV_TOLERANCE."""
    lines = ["## HV by part, in the order merged", "",
             "The front's hypervolume (`brachiate.analysis.indicators.hypervolume`, normalised (D, η)) after",
             "each part is added to the parts before it, and the increment (as a fraction of the HV before it).",
             "When the last part, or the last independent one (a search or an optimiser run over the whole range",
             "of D; a polish starts from the parts before it, so it refines the gait families found and finds no",
             "new one, and a search of the short gaits tests the front below 0.15 C only), moved the",
             f"HV by more than {HV_TOLERANCE:.0%} of the HV before it, the front is **not yet a reference**: a",
             "further search may well move it again. The table is computed from the stored parts",
             "(`studies.fronts.readme.hv_section`), no search run again.", ""]
    loaded = {}
    for body, t, *_ in FRONT_ARGS:
        mine = [q for q in parts if q.in_front(body, t) and (out / "seeds" / f"{q.name}.parquet").exists()]
        if not mine:
            continue
        data, ceiling = [], None
        for q in mine:
            if q.name not in loaded:
                loaded[q.name] = load_front(out / "seeds" / f"{q.name}.parquet")
            f = loaded[q.name]
            ceiling = indicators.distance_ceiling(f.body, f.settings)
            data.append((q.name, f.columns["distance"], f.columns["efficiency"]))
        rows = hv_by_part(data, ceiling)
        ok, why = verdict(rows, {q.name for q in mine if q.kind in WHOLE_RANGE})
        lines += [f"`{name_of(body, t)}`: {'a reference' if ok else '**not yet a reference**'} ({why}).", "",
                  "| part | members | HV after it | increment | relative |",
                  "| --- | --- | --- | --- | --- |"]
        for r in rows:
            rel = "–" if r["relative"] is None else f"{r['relative']:+.2%}"
            lines.append(f"| `{r['part']}` | {r['members']} | {r['hv']:.4f} | {r['increment']:+.4f} | {rel} |")
        lines.append("")
    extra = undeclared(out, parts) if (out / "seeds").is_dir() else []
    if extra:
        lines += [f"Stored parts not declared in `PARTS` (merged into their fronts, left out of these tables): "
                  f"{', '.join(extra)}.", ""]
    return lines


def write_readme(out: Path) -> None:
    infos = [json.loads(p.read_text()) for p in sorted(out.glob("*.json")) if p.with_suffix(".parquet").exists()]
    lines = [
        "# Reference fronts",
        "",
        "Written by `studies/fronts` (what it does: its docstring and",
        "[docs/optimisers.md](../../docs/optimisers.md#reference-fronts)); read them with",
        "`brachiate.analysis.fronts.load_front`. Each `<name>.parquet` holds the confirmed non-dominated",
        "(distance, efficiency) members of one search: the 25 genes, every measure as in",
        "individuals.parquet, `torque_max`, `complete`, the dt/4 re-simulation (`confirm_*`, `confirmed`)",
        "and `method`, the objective and wave that found it; its metadata (`brachiate.front`) holds the",
        "body, settings, bounds and provenance. `<name>.json` holds the same provenance with the wall",
        "time and a summary. This page is rewritten from the .json files by every run.",
        "",
        "To make them all again, or only what is missing: `python -m studies.fronts regenerate` (every part",
        "below in the order declared in `studies/fronts/plan.py`, `PARTS`; a part stored with its arguments",
        "is skipped, one without its .json is made again from its start; then every front is merged and",
        "this page rewritten). `--dry-run` prints the plan and the simulations it would cost; `--only NAME`",
        "does one front (its parts) or one part. The commands in the tables are those that made the stored",
        "parts (`benchmarks.fronts` was the study's name then).",
        "",
        "| front | command | budget | simulated | wall time | rejected at dt/4 | members (60-swing) |"
        " longest 60-swing [m] | its η [m/J] |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i in infos:
        s = i["summary"]
        lines.append(
            f"| `{i['name']}.parquet` | `{i['command']}` | {i['budget']} | {i['evaluations']} | {i['wall_s']:.0f} s |"
            f" {i['rejected_at_dt_over_4']} | {s['size']} ({s['complete']}) | {_fmt(s['longest_complete'])} |"
            f" {_fmt(s['efficiency_of_longest_complete'])} |"
        )
    lines += [
        "",
        "The budget is per seed; each seed is one search (studies/fronts, `search`), whose confirmed",
        "front is `seeds/<name>_seed<N>.parquet` (+ `.json`: its simulations, rejects and wall time); the",
        "reference front is the non-dominated set of the seeds' union. `--reuse` reads a seed's part",
        "instead of searching again when it was made with the same budget and schedule.",
        "",
        "Provenance:",
        "",
    ]
    for i in infos:
        lines.append(f"- `{i['name']}`: commit {i['commit']}, {i['date']}, {i['machine']}; "
                     f"{json.dumps(i['versions'])}; wall time by part {i.get('wall_s_by_part')} s, "
                     f"simulations by part {i.get('evaluations_by_part')}")
    lines += [
        "",
        "The parts, in the order to make them (the fronts above are then each one's last command with",
        "`--reuse`; every part is read back and merged, none searched again):",
        "",
        "| part | made by | simulations | wall time | members |",
        "| --- | --- | --- | --- | --- |",
    ]
    seed_cmd = {}
    for i in infos:
        for part in i.get("parts", []):
            seed_cmd.setdefault(part, i["command"])
    def order(q: Path):  # the searches, then the optimiser runs, then the polishes round by round
        command = json.loads(q.read_text()).get("command") or ""
        kind = 2 if "--polish" in command else 1 if "--from-run" in command else 0
        return kind, int(q.stem.rsplit("seed", 1)[1]) if kind == 2 else 0, q.stem

    parts = sorted((out / "seeds").glob("*.json"), key=order)
    for part in parts:
        info = json.loads(part.read_text())
        if not part.with_suffix(".parquet").exists():
            continue
        n = len(load_front(part.with_suffix(".parquet")))
        lines.append(f"| `{part.stem}` | `{info.get('command') or seed_cmd.get(part.stem + '.parquet', '–')}` |"
                     f" {info['evaluations']} | {info['wall_s']:.0f} s | {n} |")
    notes = []
    for part in sorted((out / "seeds").glob("*.json")):
        note = json.loads(part.read_text()).get("note")
        if note:
            notes.append(f"- `seeds/{part.stem}`: {note}")
    if notes:
        lines += ["", "Notes on the parts:", ""] + notes
    lines += [""] + hv_section(out)[:-1]
    lines += [
        "",
        "The wall times are of a 2-core machine shared with other work; the fronts themselves do not",
        "depend on it (the same seed gives the same file).",
        "",
    ]
    (out / "README.md").write_text("\n".join(lines))
