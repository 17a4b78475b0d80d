"""The `brachiate` command line: parse, call the API, print. Nothing else lives here.

Bad input is one line on stderr naming the problem and exit status 2, with
nothing on stdout (README, "Errors").
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import typer

from .body import PRESETS, BodyError, get_body
from .simulate import GENOME_SIZE, GenomeError, SettingsError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Simulate and evolve a planar three-link brachiator (Timm & Lipson).",
)


@app.callback()
def _root() -> None:
    """Simulate and evolve a planar three-link brachiator (Timm & Lipson)."""


class InputError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def fail(message: str) -> None:
    print(f"brachiate: error: {message}", file=sys.stderr)
    raise typer.Exit(2)


def json_safe(value):
    """Replace non-finite floats by the strings "inf", "-inf", "nan", recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def read_genome(path: str) -> list[float]:
    """The "genome" list of a GENOME.json file, checked to be 25 finite numbers."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such file")
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{path}: not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    if not isinstance(doc, dict) or "genome" not in doc:
        raise InputError(f'{path}: expected an object with key "genome"')
    genome = doc["genome"]
    if not isinstance(genome, list):
        raise InputError(f'{path}: "genome" must be a list of {GENOME_SIZE} numbers')
    if len(genome) != GENOME_SIZE:
        raise InputError(f'{path}: "genome" has {len(genome)} numbers, expected {GENOME_SIZE}')
    for i, v in enumerate(genome):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f'{path}: "genome"[{i}] is not a number ({json.dumps(v)})')
        if not math.isfinite(v):
            raise InputError(f'{path}: "genome"[{i}] is not finite ({v})')
    return [float(v) for v in genome]


@app.command()
def simulate(
    genome_file: str = typer.Argument(..., metavar="GENOME.json", help='a JSON object with key "genome": 25 numbers'),
    body: str = typer.Option("paper", "--body", help=f"body preset: {' | '.join(PRESETS)}"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object (the simulate contract)"),
    dt: float = typer.Option(None, "--dt", help="RK4 step [s] (default: the converged default)"),
) -> None:
    """Simulate one brachiator and print its measures."""
    from .simulate import simulate as run_one

    try:
        genome = read_genome(genome_file)
        body_obj = get_body(body)
        result = run_one(genome, body=body_obj, dt=dt)
    except (InputError, BodyError, GenomeError, SettingsError) as e:
        fail(str(e))
    if as_json:
        print(json.dumps(json_safe(result.measures()), allow_nan=False))
        return
    _print_result(result, genome_file)


def _print_result(result, title: str) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"{title} (body: {body_name(result.body)})", show_header=False)
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("unit")
    rows = [
        ("distance", f"{result.distance:.6g}", "m"),
        ("energy (to last grab)", f"{result.energy:.6g}", "J"),
        ("energy (whole run)", f"{result.energy_total:.6g}", "J"),
        ("efficiency", f"{result.efficiency:.6g}", "m/J"),
        ("periodicity", f"{result.periodicity:.6g}", "1/|Δs|"),
        ("cost of transport", f"{result.cost_of_transport:.6g}", "1"),
        ("swings", str(result.swings), ""),
        ("stop reason", result.stop_reason, ""),
        ("simulated time", f"{result.sim_time:.6g}", "s"),
    ]
    if result.swing_durations:
        d = result.swing_durations
        rows.append(("swing duration, mean", f"{sum(d) / len(d):.6g}", "s"))
    for row in rows:
        table.add_row(*row)
    Console().print(table)


def body_name(body) -> str:
    for name, preset in PRESETS.items():
        if preset == body:
            return name
    return "custom"


def main() -> None:
    app()


if __name__ == "__main__":
    main()
