"""The `brachiate` command line: parse, call the API, print. Nothing else lives here.

Bad input is one line on stderr naming the problem and exit status 2, with
nothing on stdout (docs/cli.md, "Errors").
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import signal
import sys
import warnings
from importlib.metadata import version as installed_version
from pathlib import Path
from typing import Literal

import typer

try:  # typer >= 0.2x carries its own click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError, UsageError
except ImportError:  # pragma: no cover - older typer, on click itself
    from click.exceptions import ClickException, UsageError

    NoArgsIsHelpError = ()  # click < 8.2 prints the help and exits itself

from . import cluster, return_map, runs
from . import sweep as sweep_mod
from .body import LENGTH_MAX, PRESETS, BodyError, get_body, preset_name
from .evolution import ConfigError, registry
from .evolution import run as evolution
from .evolution.config import PRESET_NAMES, simulation_changes
from .genome_file import GenomeFileError, read_brachiator
from .limits import ResourceLimitError, check_address_space, open_file_limit
from .runs import DiskFull, Interrupted, RunFolderError, json_safe, one_line, signals_interrupt
from .simulation import MEASURES, GenomeError, SettingsError, check_device
from .simulation import simulate as simulate_one
from .validation import export as exporting

# Imports inside functions are kept for start-up alone: `brachiate --help` (and every command) imports
# the package above, but not `analysis` (matplotlib, the heaviest of all) nor rich (its tables and progress
# bars), which only the commands that draw or print them import, in their bodies (docs/speed.md: the
# start-up time measured).

#: The names an option takes, as typer choices: `--help` lists them, and any other value is one line,
#: exit status 2, naming them. Algorithms come from the registry, so a new one is a choice at once.
BodyName = Literal[tuple(PRESETS)]
PresetName = Literal[PRESET_NAMES]
AlgorithmName = Literal[registry.names()]
ExportFormat = Literal[exporting.FORMATS]

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Simulate and evolve a planar three-link brachiator (Timm & Lipson).",
)


def _version(value: bool) -> None:
    if value:
        print(f"brachiate {installed_version('brachiate')}")
        raise typer.Exit(0)


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                 help="print the version and exit"),
) -> None:
    """Simulate and evolve a planar three-link brachiator (Timm & Lipson)."""
    try:  # before any command: under too tight a ulimit -v, numba's compiler would abort
        check_address_space()
    except ResourceLimitError as e:
        fail(str(e))


#: The most starts `periodic --basin` samples and the most steps `--steps` takes: each is a run of 60
#: swings or a Newton solve, so beyond these a command can only run for days.
BASIN_MAX = 1_000_000
#: The most local Dask workers `sweep --local` starts: each is a process of a few hundred MB.
LOCAL_MAX = 256
STEPS_MAX = 10_000


class InputError(Exception):
    """Bad input from the user: reported in one line, exit status 2."""


def fail(message: str) -> None:
    print(f"brachiate: error: {one_line(message)}", file=sys.stderr)
    raise typer.Exit(2)


def _check_scheduler(address: str | None) -> None:
    """A --scheduler address checked, its form and that something listens there, before anything is written."""
    if address is not None:
        try:
            cluster.check_scheduler(address)
        except cluster.ClusterError as e:
            raise InputError(str(e)) from None


@app.command()
def simulate(
    genome_file: str = typer.Argument(..., metavar="GENOME.json", help='a JSON object with key "genome": 25 numbers'),
    body: BodyName = typer.Option(None, "--body", help="body preset (default: the file's, else paper)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object (the simulate contract)"),
    dt: float = typer.Option(None, "--dt", help="RK4 step [s] (default: the file's, else the converged default)"),
    assignments: list[str] = typer.Option(None, "--set", metavar="simulation.KEY=VALUE",
                                          help="a simulation setting: --set simulation.inversion_stop=false"),
) -> None:
    """Simulate one brachiator and print its measures (with the body and settings its file holds, if any)."""
    try:
        changes = simulation_changes(assignments)
        b = read_brachiator(genome_file, body=body, dt=dt, changes=changes)
        result = simulate_one(b.genome, body=b.body, settings=b.settings)
    except (ConfigError, GenomeFileError, BodyError, GenomeError, SettingsError) as e:
        fail(str(e))
    if as_json:
        print(json.dumps(json_safe(result.measures()), allow_nan=False))
        return
    _print_result(result, genome_file)


def _print_result(result, title: str) -> None:
    rows = [(m.label, f"{v:.6g}" if isinstance(v := getattr(result, m.name), float) else str(v), m.unit)
            for m in MEASURES if m.contract]
    if result.swing_durations:
        d = result.swing_durations
        rows.append(("swing duration, mean", f"{sum(d) / len(d):.6g}", "s"))
    _print_table(f"{title} (body: {preset_name(result.body)})", rows)


def _print_table(title: str, rows) -> None:
    """Rows of (measure, value, unit), as a rich table on stdout."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title, show_header=False)
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_column("unit")
    for row in rows:
        table.add_row(*row)
    Console().print(table)


@app.command()
def evolve(
    preset: PresetName = typer.Option(None, "--preset", help="settings preset (default: the config's, else paper)"),
    config: str = typer.Option(None, "--config", metavar="FILE.toml", help="settings overriding the preset"),
    seed: int = typer.Option(None, "--seed", help="random seed (default 0)"),
    generations: int = typer.Option(None, "--generations", help="generations, the first included (default 53)"),
    population: int = typer.Option(None, "--population", help="population size (default 100)"),
    algorithm: AlgorithmName = typer.Option(None, "--algorithm", help="the optimiser (default: the config's, "
                                            "else paper)"),
    out: str = typer.Option(None, "--out", metavar="DIR", help="run folder (default runs/PRESET-seedN, "
                     "runs/PRESET-ALGORITHM-seedN for an algorithm other than the preset's)"),
    resume: str = typer.Option(None, "--resume", metavar="DIR", help="continue the run in DIR from its checkpoint "
                               "(with --generations N: extend it, a finished run too, to N generations)"),
    assignments: list[str] = typer.Option(None, "--set", metavar="KEY=VALUE",
                                          help="any setting, as in a config file: --set mutation.rate=0.2"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON summary of the run on stdout"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
    no_report: bool = typer.Option(False, "--no-report", help="do not write the report at the end"),
    scheduler: str = typer.Option(None, "--scheduler", metavar="ADDRESS",
                                  help="evaluate each generation on this Dask cluster, in chunks"),
    chunk_size: int = typer.Option(None, "--chunk-size", help="rows per Dask task (default: 4 tasks a thread)"),
    device: str = typer.Option("cpu", "--device", help="cpu | cuda (one GPU thread per brachiator)"),
    confirm_dt: bool = typer.Option(False, "--confirm-dt", help="re-simulate the final population at dt/4: "
                                    "front.parquet marks each front member confirmed or not; best.json is confirmed"),
) -> None:
    """Evolve brachiators (docs/model.md#evolution) into a run folder, committed every generation, then report."""
    given = {"--preset": preset, "--config": config, "--seed": seed, "--population": population,
             "--algorithm": algorithm, "--out": out, "--set": assignments or None, "--confirm-dt": confirm_dt or None}
    try:
        extra = [k for k, v in given.items() if v is not None] if resume is not None else []
        if extra:
            raise InputError(f"--resume takes no other settings but --generations (the run's config.toml "
                             f"holds them), got {extra[0]}")
        plan = evolution.plan(resume=resume, generations=generations, preset=preset, config_file=config,
                              overrides={"seed": seed, "generations": generations, "population": population,
                                         "algorithm": algorithm, "confirm_dt": confirm_dt or None},
                              assignments=assignments, out=out)
        _check_scheduler(scheduler)
    except (InputError, ConfigError, RunFolderError, ResourceLimitError) as e:
        fail(str(e))
    if plan.finished:
        print(f"{plan.folder}: the run is already finished; nothing to do", file=sys.stderr if as_json else sys.stdout)
    _warn_checkpoints(plan.config, plan.folder)
    if chunk_size is not None and chunk_size < 1:
        fail(f"--chunk-size must be >= 1, got {chunk_size}")
    try:
        check_device(device)
    except SettingsError as e:
        fail(f"--{e}")
    if device == "cuda" and scheduler is not None:
        fail("--device cuda and --scheduler cannot be combined")
    with contextlib.ExitStack() as stack:
        try:
            evaluator = stack.enter_context(cluster.evaluator(device=device, scheduler=scheduler,
                                                              chunk_size=chunk_size))
        except cluster.ClusterError as e:
            fail(str(e))
        bar = stack.enter_context(_GenerationProgress(plan.config, quiet=quiet or plan.finished))
        try:
            result = evolution.carry_out(plan, on_generation=bar.update, evaluator=evaluator)
        except DiskFull as e:
            bar.stop()
            fail(f"{e.what}; what was committed is kept: free some space, then brachiate evolve --resume {plan.folder}")
        except (RunFolderError, ResourceLimitError) as e:
            fail(str(e))
        except Interrupted as e:
            bar.stop()
            print(f"brachiate: interrupted ({e}); the run folder is resumable: brachiate evolve --resume "
                  f"{plan.folder}", file=sys.stderr)
            raise typer.Exit(e.exit_status) from None
    page = None
    if not no_report:
        from .analysis.report import write_report

        page = write_report([plan.folder], on_step=None if quiet else _say("report"))
    if as_json:
        print(json.dumps(json_safe(run_summary(result, page)), allow_nan=False))
        return
    _print_run(result)
    if page is not None:
        print(f"report: {page}")


@app.command()
def report(
    run_dirs: list[str] = typer.Argument(..., metavar="RUN_DIR...",
                                         help="one or more run folders (finished or not), or one sweep folder"),
    out: str = typer.Option(None, "--out", metavar="DIR",
                            help="default: RUN_DIR/report (a run, finished or not), SWEEP_DIR/report "
                                 "(SWEEP_DIR-report while the sweep runs), else beside the runs"),
    animation_seconds: float = typer.Option(None, "--animation-seconds",
                                            help="also best.gif, the first seconds of the best brachiator [s]"),
    video: bool = typer.Option(False, "--video", help="also best.mp4: the whole run (needs brachiate[video])"),
    video_fps: float = typer.Option(25.0, "--video-fps", help="frames per second of best.mp4"),
    video_width: int = typer.Option(960, "--video-width", help="width of best.mp4 [px], a multiple of 4"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON summary (the page, the runs) on stdout"),
    run_figures: bool = typer.Option(True, "--run-figures/--no-run-figures",
                                     help="a sweep's report: each run's own figures too (about 4 s a run)"),
) -> None:
    """Figures, animation, claims table and report.html for one run or across several; a sweep's comparison."""
    from .analysis.animation import AnimationError
    from .analysis.report import PooledRunsWarning, write_report

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", PooledRunsWarning)
            page, run_dirs = _report(run_dirs, out, animation_seconds=animation_seconds, video=video,
                                     video_fps=video_fps, video_width=video_width, run_figures=run_figures,
                                     write_report=write_report)
    except (InputError, RunFolderError, AnimationError) as e:
        fail(str(e))
    except Interrupted as e:
        print(f"brachiate: report stopped by {e}; no report was half-written (an old one is left as it was)",
              file=sys.stderr)
        raise typer.Exit(e.exit_status) from None
    for w in caught:
        if issubclass(w.category, PooledRunsWarning):
            print(f"brachiate: warning: {one_line(str(w.message))}", file=sys.stderr)
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if as_json:
        claims = Path(page).parent / "claims.json"
        doc = {"report": str(page), "runs": [str(d) for d in run_dirs],
               "claims": json.loads(claims.read_text()) if claims.is_file() else None}
        print(json.dumps(doc, allow_nan=False))
        return
    print(f"report: {page}")


def _report(run_dirs, out, *, animation_seconds, video, video_fps, video_width, run_figures, write_report):
    """The report command's work: a sweep's comparison, or the report of the runs; (report.html, the runs)."""
    if animation_seconds is not None and not animation_seconds > 0:
        raise InputError(f"--animation-seconds must be > 0, got {animation_seconds}")
    if len(run_dirs) == 1 and (Path(run_dirs[0]) / "sweep.parquet").is_file():  # a sweep: its comparison
        from .analysis.study import StudyError, read_sweep_runs
        from .analysis.sweep_report import write_sweep_report

        try:
            swept = read_sweep_runs(run_dirs[0])
            run_dirs = [str(Path(run_dirs[0]) / name) for name in swept.finished]
            page = write_sweep_report(swept.folder, out, run_figures=run_figures, on_step=_say("report"))
        except StudyError as e:
            raise InputError(str(e)) from None
    elif not run_figures:
        raise InputError("--no-run-figures is for a sweep folder's report (a run's report is its figures)")
    else:
        page = write_report(run_dirs, out, animation_seconds=animation_seconds, video=video,  # every folder
                            video_fps=video_fps, video_width=video_width,  # read first
                            on_step=_say("report"))
    return page, run_dirs


@app.command()
def animate(
    run_dir: str = typer.Argument(..., metavar="RUN_DIR", help="a finished run folder"),
    out: str = typer.Option(None, "--out", metavar="FILE.mp4|FILE.gif",
                            help="default: RUN_DIR/report/best.mp4, kept there by later reports"),
    fps: float = typer.Option(25.0, "--fps", help="frames per second"),
    width: int = typer.Option(960, "--width", help="frame width [px], a multiple of 4; the height is half"),
    seconds: float = typer.Option(None, "--seconds", help="only the first seconds of the run (default: all of it)"),
) -> None:
    """The best brachiator of a run in motion, its whole run: MP4 (imageio-ffmpeg's ffmpeg) or GIF."""
    from .analysis.animation import AnimationError, check_options
    from .analysis.animation import animate as draw
    from .analysis.data import load_run

    path = Path(out) if out is not None else Path(run_dir) / "report" / "best.mp4"
    shown = []  # the tenths of the frames said so far
    say = _say("animate")

    def frame(done: int, total: int) -> None:
        if say is not None and (done * 10 // total > len(shown) or done == total):
            shown.append(done)
            say(f"frame {done:,} of {total:,}")

    try:
        fmt = path.suffix.lower().lstrip(".")
        if fmt not in ("mp4", "gif"):
            raise InputError(f"--out {path}: the file name must end in .mp4 or .gif")
        check_options(fps=fps, width=width, seconds=seconds, fmt=fmt)  # before the run is read
        run = load_run(run_dir)
        if say is not None:
            say(f"simulating the best brachiator of {run_dir}")
        (written,) = draw(run, path.parent / path.stem, fps=fps, seconds=seconds, width=width, formats=(fmt,),
                          on_frame=frame)
        if out is None:
            from .analysis.report import keep

            keep(written)
    except (InputError, RunFolderError, AnimationError) as e:
        fail(str(e))
    print(f"animation: {written}")


@app.command()
def watch(
    run_dir: str = typer.Argument(..., metavar="RUN_DIR", help="a run folder, running or not"),
    out: str = typer.Option(None, "--out", metavar="DIR", help="default: RUN_DIR/report"),
    interval: float = typer.Option(2.0, "--interval", help="seconds between looks at the run's commit record"),
    animation_seconds: float = typer.Option(None, "--animation-seconds",
                                            help="also best.gif, the first seconds of the best brachiator [s]"),
) -> None:
    """Rewrite the report of a run as its generations commit, until it finishes (Ctrl-C: exit status 130).

    Reads only what the run commits and writes RUN_DIR/report, nothing else of its folder (docs/report.md)."""
    from .analysis.report import watch as run_watch

    if not (interval > 0 and math.isfinite(interval)):
        fail(f"--interval must be a number of seconds > 0, got {interval}")
    if animation_seconds is not None and not animation_seconds > 0:
        fail(f"--animation-seconds must be > 0, got {animation_seconds}")
    try:
        with signals_interrupt():
            for event, detail in run_watch(Path(run_dir), out, interval=interval,
                                           animation_seconds=animation_seconds):
                print(f"{event}: {detail}", flush=True)
    except RunFolderError as e:
        fail(str(e))
    except Interrupted as e:
        print(f"brachiate: watch stopped ({e})", file=sys.stderr)
        raise typer.Exit(e.exit_status) from None


@app.command()
def sweep(
    sweep_file: str = typer.Argument(..., metavar="SWEEP.toml", help="a base preset or config and a [grid]"),
    scheduler: str = typer.Option(None, "--scheduler", metavar="ADDRESS", help="a running Dask scheduler"),
    local: int = typer.Option(None, "--local", metavar="N", help="start a local Dask cluster of N workers"),
    out: str = typer.Option(None, "--out", metavar="DIR", help="where the run folders go (default runs/STEM)"),
    no_report: bool = typer.Option(False, "--no-report", help="no combined report at the end"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress display"),
) -> None:
    """Run every point of a grid as an evolve run on a Dask cluster; resumable; one table of results."""
    try:
        if scheduler is not None and local is not None:
            raise InputError("give --scheduler or --local, not both")
        if local is not None and not 1 <= local <= LOCAL_MAX:
            raise InputError(f"--local must lie within [1, {LOCAL_MAX}] (worker processes on this machine), "
                             f"got {local:,}")
        plan = sweep_mod.plan(sweep_file, out=out, scheduler=scheduler, local=local)
    except (InputError, ConfigError, RunFolderError, cluster.ClusterError) as e:
        fail(str(e))
    folder, points, todo = plan.folder, plan.points, plan.todo
    if not todo:
        print(f"{folder}: all {len(points)} runs already finished; nothing to do")
        return
    resumed = sum(plan.status[p.name] == "resumable" for p in todo)
    progress = _SweepProgress(len(points), quiet=quiet)
    try:
        progress.start_line = (f"{folder}: {len(points)} runs, {len(points) - len(todo)} finished, "
                               f"{resumed} to resume, {len(todo) - resumed} to start")
        with signals_interrupt(), progress:
            outcome = sweep_mod.run(points, folder, cluster=lambda: cluster.client(scheduler=scheduler, local=local),
                                    on_progress=progress.update)
    except (cluster.ClusterError, RunFolderError) as e:
        fail(str(e))
    except Interrupted as e:
        progress.stop()
        print(f"brachiate: interrupted ({e}); run the same command again to finish the sweep in {folder}",
              file=sys.stderr)
        raise typer.Exit(e.exit_status) from None
    finals, errors = outcome.finals, outcome.errors
    for name, err in errors.items():
        print(f"brachiate: run {name} failed: {err}", file=sys.stderr)
    print(f"sweep: {folder / 'sweep.parquet'} ({len(finals)} finished, {len(errors)} failed)")
    if not no_report and finals:
        from .analysis.study import StudyError
        from .analysis.sweep_report import write_sweep_report

        try:
            page = write_sweep_report(folder, folder / "report", on_step=_say("report"))
            print(f"report: {page}")
        except (RunFolderError, StudyError) as e:
            fail(str(e))
    if errors:
        raise typer.Exit(1)


def _say(command: str):
    """A function printing a long step's name on stderr as it starts, as ``COMMAND: STEP``, where stderr is a
    terminal; else None (piped or captured, stderr holds only what went wrong, in one line)."""
    if not sys.stderr.isatty():
        return None
    return lambda step: print(f"{command}: {step}", file=sys.stderr, flush=True)


def _stderr_console():
    """Progress goes to stderr, so that stdout can be piped; on a terminal, its width (or COLUMNS, as rich
    reads it); into a file or a pipe, lines of 120 columns (rich would take 80, or a COLUMNS that a parent
    process's readline set, and cut the status)."""
    from rich.console import Console

    return Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def _status_column():
    """The status text as a progress column that gives way first: where the line is too narrow, the
    status is cut (ending in …), never the label, the count or the time."""
    from rich.progress import ProgressColumn
    from rich.table import Column
    from rich.text import Text

    class StatusColumn(ProgressColumn):
        def render(self, task) -> Text:
            return Text(task.fields["status"], no_wrap=True, overflow="ellipsis")

    # A column that may wrap is the one rich narrows; its text, unwrappable, is cut instead of wrapped.
    return StatusColumn(table_column=Column(no_wrap=False, overflow="ellipsis", min_width=1))


#: The progress bar's width in columns, and what its line holds beside it (a generation's label, count,
#: statistics and time): a line too narrow for all of it shortens the bar to BAR_MIN, then cuts the status.
BAR_MIN, BAR_MAX, LINE_BESIDE_BAR = 10, 40, 90


class _Progress:
    """A rich progress bar on stderr: LABEL done/total, a bar, a status text, the time taken."""

    def __init__(self, label: str, total: int, *, quiet: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        console = _stderr_console()
        bar = max(BAR_MIN, min(BAR_MAX, console.width - LINE_BESIDE_BAR))  # narrow lines: a shorter bar first
        self.progress = Progress(TextColumn(label), MofNCompleteColumn(), BarColumn(bar_width=bar), _status_column(),
                                 TimeElapsedColumn(), disable=quiet, console=console)
        self.task = self.progress.add_task(label, total=total, status="")

    def __enter__(self):
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def stop(self) -> None:
        self.progress.stop()

    def set(self, completed: int, status: str = "") -> None:
        self.progress.update(self.task, completed=completed, status=status)


class _SweepProgress(_Progress):
    """The sweep's runs: done of total, how many are running and how many failed."""

    def __init__(self, total: int, *, quiet: bool) -> None:
        super().__init__("runs", total, quiet=quiet)
        self.start_line: str | None = None  # printed once the sweep holds its folder

    def update(self, done: int, total: int, running: int, failed: int) -> None:
        if self.start_line is not None:
            print(self.start_line)
            self.start_line = None
        self.set(done, f"running {running}, failed {failed}")


@app.command()
def study(
    sweep_dir: str = typer.Argument(..., metavar="SWEEP_DIR", help="a folder written by brachiate sweep"),
    null_samples: int = typer.Option(20_000, "--null-samples", metavar="N",
                                     help="random brachiators drawn for the null model (0: skip it)"),
    out: str = typer.Option(None, "--out", metavar="DIR", help="where to write the study [default: SWEEP_DIR/study]"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress display"),
    measure: str = typer.Option("paper", "--measure", metavar="NAME", help="periodicity measure: paper, steady, "
                                "scaled, fixed_point (docs/study.md)"),
    calibration_samples: int = typer.Option(300, "--calibration-samples", metavar="N",
                                            help="null studies per test for the calibration (0: skip it)"),
) -> None:
    """Which readings reproduce which claims: calibrated tests across runs, hold rates (docs/study.md)."""
    from .analysis.study import StudyError, check_measure, read_sweep_runs, summary_of, write_study

    try:
        check_measure(measure)
        if not 0 <= calibration_samples <= 100_000:
            raise InputError(f"--calibration-samples must lie within [0, 100000], got {calibration_samples}")
        if not 0 <= null_samples <= 1_000_000:
            raise InputError(f"--null-samples must lie within [0, 1000000], got {null_samples}")
        try:
            import statsmodels  # noqa: F401
        except ImportError:
            raise InputError("brachiate study needs statsmodels: pip install 'brachiate[study]'") from None
        n = len(read_sweep_runs(sweep_dir).finished)
        done = []
        with _Progress("study", n, quiet=quiet) as progress:
            page = write_study(sweep_dir, out=out, null_samples=null_samples, measure=measure,
                               calibration_samples=calibration_samples,
                               on_run=lambda name: (done.append(name), progress.set(len(done), name)))
    except (InputError, StudyError, RunFolderError) as e:
        fail(str(e))
    for line in summary_of(page.parent):
        print(line)
    print(f"study: {page}")


@app.command()
def periodic(
    genome_file: str = typer.Argument(..., metavar="GENOME.json", help='a JSON object with key "genome"'),
    body: BodyName = typer.Option(None, "--body", help="body preset (default: the file's, else paper)"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    basin_samples: int = typer.Option(0, "--basin", metavar="N", help="also sample N starts around s* (basin)"),
    continue_to: float = typer.Option(None, "--continue-arm-length", metavar="L",
                                      help="follow s* while the arm length goes to L [m]"),
    steps: int = typer.Option(40, "--steps", help="continuation steps"),
) -> None:
    """The periodic gait of a genome's torques: fixed point s* of the swing map, multipliers, stability."""
    try:
        b = read_brachiator(genome_file, body=body)
        if not 0 <= basin_samples <= BASIN_MAX:
            raise InputError(f"--basin must lie within [0, {BASIN_MAX:,}], got {basin_samples:,}")
        if continue_to is not None and not (math.isfinite(continue_to) and 0 < continue_to <= LENGTH_MAX):
            raise InputError(f"--continue-arm-length must lie within (0, {LENGTH_MAX:g}] m, got {continue_to:g}")
        if not 1 <= steps <= STEPS_MAX:
            raise InputError(f"--steps must lie within [1, {STEPS_MAX:,}], got {steps:,}")
    except (InputError, GenomeFileError, BodyError, SettingsError) as e:
        fail(str(e))
    search = return_map.fixed_points_of(b.genome, body=b.body, settings=b.settings)
    doc = search.to_dict(b.genome, body=b.body, settings=b.settings, basin_samples=basin_samples,
                         continue_to=continue_to, steps=steps)
    if as_json:
        print(json.dumps(json_safe(doc), allow_nan=False))
        return
    _print_periodic(doc, genome_file)


def _print_periodic(doc: dict, title: str) -> None:
    rows = [("converged", f"{doc['converged']} ({doc['status']}, {doc['iterations']} Newton iterations)", "")]
    if doc["converged"]:
        a, t, w = doc["fixed_point"]
        mults = ", ".join(f"{re:.4g}{im:+.4g}i" if im else f"{re:.4g}" for re, im in doc["multipliers"])
        rows += [
            ("fixed point s* (α, θ, ω)", f"{a:.10g}, {t:.10g}, {w:.10g}", "rad, rad, rad/s"),
            ("residual ‖P(s*) − s*‖", f"{doc['residual']:.3g}", ""),
            ("multipliers", mults, ""),
            ("largest |multiplier|", f"{doc['spectral_radius']:.6g}", ""),
            ("stable", str(doc["stable"]), ""),
            ("distance per swing", f"{doc['distance_per_swing']:.6g}", "m"),
            ("energy per swing", f"{doc['energy_per_swing']:.6g}", "J"),
            ("efficiency of the gait", f"{doc['efficiency']:.6g}", "m/J"),
            ("swing duration", f"{doc['swing_duration']:.6g}", "s"),
            ("genome's start to s*", f"{doc['start_distance']:.6g}", "‖Δs‖"),
            ("the genome's run settles on s*", str(doc["run_settles_on_it"]), ""),
        ]
        for o in doc["others"]:
            a, t, w = o["fixed_point"]
            rows.append(("other fixed point", f"{a:.6g}, {t:.6g}, {w:.6g}; max |μ| {o['spectral_radius']:.4g}", ""))
        if "basin" in doc:
            b = doc["basin"]
            rows.append(("basin (60 swings)", f"{b['converged']}/{b['samples']} converge", ""))
        if "continuation" in doc:
            c = doc["continuation"]
            last = c[-1]
            lost = [p for p in c if not p["converged"]]
            unstable = [p for p in c if p["converged"] and not p["stable"]]
            rows.append(("continuation", f"{len(c)} steps to arm {last['arm_length']:.4g} m", ""))
            rows.append(("  lost at", f"{lost[0]['arm_length']:.4g} m" if lost else "not lost", ""))
            rows.append(("  unstable from", f"{unstable[0]['arm_length']:.4g} m" if unstable else "stable throughout",
                         ""))
    else:
        rows.append(("residual where Newton stopped", f"{doc['residual']:.3g}", ""))
    _print_table(f"{title}: periodic gait", rows)


@app.command()
def passive(
    body: BodyName = typer.Option("paper", "--body", help="body preset"),
    as_json: bool = typer.Option(False, "--json", help="print one JSON object"),
    grid: str = typer.Option("8x5x9", "--grid", metavar="AxTxW", help="starts along α, θ and ω, each over the "
                             "default grid's range (docs/periodic.md)"),
) -> None:
    """Search fixed points of the zero-torque swing map (perfectly efficient gaits) from a grid of starts."""
    try:
        body_obj = get_body(body)
    except BodyError as e:
        fail(str(e))
    try:
        axes = return_map.passive_grid(grid)
    except ValueError as e:
        fail(f"--grid {e}")
    say = _say("passive")
    if say is not None:
        say(f"Newton from each of {len(axes[0]) * len(axes[1]) * len(axes[2])} starts of an α × θ × ω grid; "
            "this takes a while")
    res = return_map.passive_search(body=body_obj, alphas=axes[0], thetas=axes[1], omegas=axes[2])
    if as_json:
        print(json.dumps(json_safe(res), allow_nan=False))
        return
    rows = [("starts (α × θ × ω grid)", str(res["starts"]), ""), ("made a swing", str(res["swung"]), ""),
            ("Newton or least squares converged", str(res["converged"]), ""),
            ("distinct fixed points", str(len(res["fixed_points"])), ""),
            ("smallest residual seen", f"{res['smallest_residual']:.3g}", "")]
    if res["smallest_residual_at"]:
        rows.append(("  at (α, θ, ω)", ", ".join(f"{x:.6g}" for x in res["smallest_residual_at"]), ""))
    _print_table(f"passive gaits, body {body}", rows)
    if not res["fixed_points"]:
        print("passive: none found: with zero torque, energy is lost at every grab, so a passive gait exists only "
              "as the limit of a lossless grab (docs/periodic.md); `brachiate periodic GENOME.json` finds the gait "
              "of a genome's torques", file=sys.stderr)


@app.command()
def export(
    genome_file: str = typer.Argument(..., metavar="GENOME.json", help='a JSON object with key "genome"'),
    format: ExportFormat = typer.Option("mjcf", "--format", help="mjcf: a MuJoCo model of the body, with the "
                                        "genome's torque schedule (docs/export.md)"),
    out: str = typer.Option(None, "--out", metavar="FILE", help="default: GENOME.xml beside GENOME.json"),
    body: BodyName = typer.Option(None, "--body", help="body preset (default: the file's, else paper)"),
    force: bool = typer.Option(False, "--force", help="replace the file at --out if there is one"),
) -> None:
    """Write the brachiator in another tool's format, so that another simulator can replay its gait."""
    try:
        b = read_brachiator(genome_file, body=body)
        path = exporting.write(Path(out) if out is not None else Path(genome_file).with_suffix(".xml"), b.genome,
                               body=b.body, settings=b.settings, force=force)
    except (GenomeFileError, BodyError, GenomeError, SettingsError, exporting.ExportError) as e:
        fail(str(e))
    print(f"export: {path}")


@app.command()
def explore(
    folder: str = typer.Argument(..., metavar="DIR", help="a run folder (running or not), or a sweep folder"),
    port: int = typer.Option(0, "--port", help="the port on 127.0.0.1 (default 0: a free one)"),
    fronts: list[str] = typer.Option(None, "--fronts", metavar="DIR",
                                     help="a folder of reference fronts (default: results/fronts)"),
) -> None:
    """A local web app of every brachiator of a run or sweep: linked views, a click animates (docs/explore.md)."""
    from .analysis.explore import ExploreError, check_extra, serve
    from .analysis.linked import default_fronts

    try:
        check_extra()
        serve(Path(folder), port=port, fronts=[Path(f) for f in fronts] if fronts else default_fronts(),
              on_ready=lambda url: print(f"explore: {url} (Ctrl-C stops it)", flush=True))
    except ExploreError as e:
        fail(str(e))


@app.command()
def figures(
    run_dir: str = typer.Argument(..., metavar="RUN_DIR", help="a run folder"),
    fmt: str = typer.Option("png", "--format", metavar="png|svg|pdf", help="the figures' file format"),
    dpi: int = typer.Option(300, "--dpi", help="resolution of a PNG (and of the pictures in an SVG or PDF)"),
    out: str = typer.Option(None, "--out", metavar="DIR", help="default: RUN_DIR/figures (a finished run)"),
    only: list[str] = typer.Option(None, "--figure", metavar="NAME", help="only this figure (repeatable)"),
) -> None:
    """The paper's figures and the run's others at publication quality, one file each (docs/report.md)."""
    from .analysis.figures import FigureError, write_figures
    from .runs import RunFolderError

    say = _say("figures")

    def told(name: str, path) -> None:
        if path is None:  # said wherever stderr goes: a figure asked for is not there
            print(f"figures: {name}: nothing to draw, left out", file=sys.stderr, flush=True)
        elif say is not None:
            say(name)

    try:
        written = write_figures(run_dir, out, fmt=fmt, dpi=dpi, names=only, on_figure=told)
    except (FigureError, RunFolderError) as e:
        fail(str(e))
    print(f"figures: {len(written)} in {Path(written[0]).parent if written else out}")


class _GenerationProgress(_Progress):
    """The generations: the longest brachiator (at its efficiency), the most efficient, the 60-swing count."""

    def __init__(self, config, *, quiet: bool) -> None:
        super().__init__("gen", config.generations, quiet=quiet)

    def update(self, row: dict) -> None:
        status = (  # two different brachiators, each named for what it is best at
            f"longest {row['max_distance']:5.1f} m (at {row['efficiency_of_longest']:.3g} m/J), "
            f"most efficient {row['max_efficiency']:.3g} m/J, 60-swing {row['complete']}"
        )
        self.set(row["generation"] + 1, status)


#: Above this many generations `evolve` says how many checkpoint files the run keeps while it runs.
CHECKPOINTS_WARN = 10_000


def _warn_checkpoints(cfg, folder: Path) -> None:
    """A warning on stderr for a run of more than CHECKPOINTS_WARN generations: each generation is committed
    as its own file, and all are kept until the run finishes (docs/evolution.md, "Crash safety")."""
    if cfg.generations > CHECKPOINTS_WARN:
        print(f"brachiate: warning: {cfg.generations:,} generations: each is committed as its own file in "
              f"{folder / 'checkpoint' / 'populations'}, and all are kept until the run finishes (then only the "
              f"last): up to {cfg.generations:,} files there", file=sys.stderr)


def run_summary(result, page=None) -> dict:
    """What `evolve --json` prints: the folder, the settings, the last generation and the best brachiator."""
    return {
        "folder": str(result.folder),
        "config": result.config.to_dict(),
        "evaluations": result.evaluations,
        "last_generation": result.generations.to_pylist()[-1],
        "best": result.best,
        "report": None if page is None else str(page),
    }


def _print_run(result) -> None:
    cfg = result.config
    last = result.generations.to_pylist()[-1]
    best = result.best["measures"]
    rows = (
        ("generations", f"{cfg.generations}", ""),
        ("evaluations", f"{last['evaluations']}", ""),
        ("best distance", f"{float(best['distance']):.4g}", "m"),
        ("its efficiency", f"{float(best['efficiency']):.4g}", "m/J"),
        ("its swings", f"{best['swings']}", ""),
        ("60-swing brachiators", f"{last['complete']}", ""),
        ("best efficiency of those", f"{last['best_complete_efficiency']:.4g}", "m/J"),
        ("hypervolume", f"{last['hypervolume']:.4f}", "of the unit square"),
    )
    _print_table(f"{result.folder}: {cfg.algorithm}, preset {cfg.preset}, seed {cfg.seed}", rows)


#: The signals that stop a command with one line on stderr and exit status 128 + the signal's number.
STOP_SIGNALS = ("SIGINT", "SIGTERM", "SIGHUP")


def _stop_on_signals() -> None:
    """Make SIGINT, SIGTERM and SIGHUP raise `runs.Interrupted` in the main thread: commands that can say
    what is left (a run is resumable) catch it; `main` reports the others in one line."""
    def handler(signum, frame):
        raise Interrupted(signum)

    for name in STOP_SIGNALS:
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), handler)


def _open_file_limit_hit(e: BaseException) -> bool:
    """Whether `e`, or an exception it came from, is "too many open files"."""
    seen = set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        if isinstance(e, OSError) and e.errno in (errno.EMFILE, errno.ENFILE):
            return True
        if "too many open files" in str(e).lower():
            return True
        e = e.__cause__ or e.__context__
    return False


def _open_file_limit() -> str:
    soft = open_file_limit()
    return "unlimited" if soft is None else str(soft)


def _os_error(e: OSError) -> None:
    """An OSError that reached `main`: a full disk, a read-only place or one without permission is one line
    and exit status 2 (what was committed before is kept, the run folders are resumable); anything else is a
    bug, and keeps its traceback."""
    where = e.filename if e.filename is not None else "a file"
    if e.errno in runs.NO_SPACE:
        parent = Path(os.path.abspath(where)).parent if e.filename is not None else Path.cwd()
        free = runs.free_bytes(parent)
        room = "" if free is None else f", {runs.size_text(free)} free there"
        print(f"brachiate: error: {where}: no space left on its disk{room}; what was committed before is kept "
              "(a run folder is resumable): free some space and run the command again", file=sys.stderr)
        sys.exit(2)
    if e.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        print(f"brachiate: error: {where}: {e.strerror}", file=sys.stderr)
        sys.exit(2)
    raise e


def main() -> None:
    """The `brachiate` command: click's usage errors too are one line on stderr, exit status 2; a stopping
    signal is one line and 128 + its number; the open-file limit reached is one line naming it, status 2."""
    for stream in (sys.stdout, sys.stderr):  # paths that are not UTF-8 are printed as their bytes
        with contextlib.suppress(AttributeError, ValueError):
            stream.reconfigure(errors="surrogateescape")
    _stop_on_signals()
    try:
        _main()
    except Interrupted as e:
        print(f"brachiate: stopped by {e}", file=sys.stderr)
        sys.exit(e.exit_status)
    except Exception as e:
        if not _open_file_limit_hit(e):
            raise
        print(f"brachiate: error: too many open files: the open-file limit (ulimit -n) is {_open_file_limit()}; "
              "raise it (ulimit -n 1024) and run the command again", file=sys.stderr)
        sys.exit(2)


def _main() -> None:
    try:
        code = app(standalone_mode=False)
    except NoArgsIsHelpError as e:  # plain `brachiate`: the help, on stderr, status 2
        e.show()
        sys.exit(2)
    except UsageError as e:
        hint = f" (see: {e.ctx.command_path} --help)" if e.ctx is not None else ""
        message = one_line(e.format_message()).replace("Value error, ", "")  # typer's choice check says so
        print(f"brachiate: error: {message}{hint}", file=sys.stderr)
        sys.exit(2)
    except ClickException as e:
        print(f"brachiate: error: {one_line(e.format_message())}", file=sys.stderr)
        sys.exit(e.exit_code)
    except typer.Abort:  # as click reports it
        print("Aborted!", file=sys.stderr)
        sys.exit(1)
    except OSError as e:  # a full disk or an unwritable place that no command caught: one line, status 2
        _os_error(e)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
