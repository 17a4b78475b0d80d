"""A new user's first time: every command of the README, as written, in a fresh clone with an empty cache.

The README's ``sh`` blocks are what a new user copies. This test clones the repository's committed HEAD
(what a new user gets) into a temporary folder, puts this venv's ``bin`` first on ``PATH`` (so that
``brachiate`` is the installed command) and the clone's ``src`` on ``PYTHONPATH`` (so that the clone's
code is what runs), and runs there every line of those blocks that starts with ``brachiate``, in the
README's order, each under a timeout. Each block starts with an empty numba cache of its own
(``NUMBA_CACHE_DIR``): a reader may start at any block, and its first command then compiles the
physics, as on a new machine. The ``make run``,
``make test`` and ``make check`` lines are left out on purpose: they are the main job and this suite. The install lines
(``python3 -m venv``, activating the venv) are left out too: this venv is the one installed. Any other
line is an error, so that nothing in a README block goes untested unnoticed.

Each command must exit with status 0, print something, print no traceback, and write what it says:
every path its comment marks with ``→`` and every path it prints as ``report: PATH`` (``sweep:``,
``study:``, ``animation:``, ``export:``) must exist afterwards. Then every subcommand that
``brachiate --help`` lists, and ``--version``, must have been run by one of those lines: a new
subcommand needs an example in the README, and a new example in the README is tested by being there.

``watch`` follows a run until the run is finished; the README's ``watch`` line names a finished run, so
it says so and returns at once (a run in progress is tests/test_report_live.py's). ``explore`` serves
until it is stopped: its line must print its address, serve its page there, and end on Ctrl-C (SIGINT)
with the shell's status for it, 130, and one line, as every command stopped by a signal does (its views
are tests/test_explore.py's).
"""

from __future__ import annotations

import json
import os
import re
import resource
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The lines of the README's sh blocks that are not run here, and why.
NOT_RUN = {
    "make run": "the main job itself (the paper's experiment, minutes)",
    "make test": "this suite itself",
    "make check": "the quick tier of this suite",
    "python3 -m venv": "the install: this venv is the one installed",
    ". .venv/bin/activate": "the install: PATH is set here instead",
}
#: The longest one README command may take, a cold numba cache and a loaded machine included: a guard against a
#: hang, not a bound under test (a cold sweep on a heavily loaded machine is slow, not broken).
TIMEOUT_S = 900
#: What a command prints when it has written a file or folder: ``report: runs/x/report/report.html``.
WROTE = re.compile(r"^[a-z]+: (?P<path>[^\s:]+)(?: \(.*\))?$")
#: What a README comment marks as written: ``# → runs/x/best.gif``.
MARKED = re.compile(r"→\s*(?P<path>[^\s,;:()]+)")


@dataclass
class Line:
    """One ``brachiate`` line of a README sh block, and what running it gave."""

    text: str
    args: list[str]
    comment: str
    returncode: int | None = None
    stdout: str = ""
    stderr: str = ""
    seconds: float = 0.0
    cpu_seconds: float = 0.0  # user + system, of the command and the processes it waited for
    cached_before: int = 0  # kernels in the block's numba cache when the line started, and when it ended
    cached_after: int = 0
    problems: list[str] = field(default_factory=list)


def readme_blocks(readme: str) -> list[list[Line]]:
    """The ``brachiate`` lines of each of the README's sh blocks, in order (blocks without one left out);
    any line that is neither one nor a known install line fails the test (a command it would skip)."""
    blocks: list[list[Line]] = []
    for block in re.findall(r"^```sh\n(.*?)^```", readme, flags=re.M | re.S):
        lines: list[Line] = []
        for raw in block.splitlines():
            text = raw.strip()
            if not text or text.startswith("#"):
                continue
            hash_mark = re.search(r"(?:^|\s)#(?:\s|$)", text)  # a shell comment: what the line does
            code, comment = (text[:hash_mark.start()], text[hash_mark.end():]) if hash_mark else (text, "")
            code = code.strip()
            if any(code.startswith(prefix) for prefix in NOT_RUN):
                continue
            args = shlex.split(code)
            if args[0] != "brachiate" or any(a in ("&&", "||", ";", "|", "&") for a in args):
                pytest.fail(f"README.md: a sh line the first-time test cannot run as one command: {text!r} "
                            "(write one `brachiate ...` command a line, or add the line to NOT_RUN with why)")
            lines.append(Line(text=text, args=args, comment=comment))
        if lines:
            blocks.append(lines)
    return blocks


def user_environment(clone: Path) -> dict:
    """A new user's environment: this venv's commands first on PATH, the clone's code, an empty cache."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("BRACHIATE_", "NUMBA_")) and k not in ("PYTHONPATH", "PYTHONHOME")}
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = str(clone / "src")
    return env


def clone_head(into: Path) -> Path:
    """The repository's committed HEAD, cloned into `into`/brachiate: what a new user gets."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=60, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError) as e:
        pytest.fail(f"tests/test_first_time.py runs the README in a fresh clone of the committed HEAD, but "
                    f"{ROOT} is not a git checkout (or git is missing): {e}")
    clone = into / "brachiate"
    subprocess.run(["git", "clone", "-q", "--no-checkout", str(ROOT), str(clone)], check=True, timeout=120)
    subprocess.run(["git", "-C", str(clone), "checkout", "-q", head], check=True, timeout=120)
    return clone


def cached_kernels(cache: Path) -> int:
    """How many compiled functions numba's cache folder `cache` holds."""
    return sum(1 for _ in cache.rglob("*.nbi"))


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


#: What ``brachiate explore`` prints once it serves.
SERVING = re.compile(r"^explore: (?P<url>http://127\.0\.0\.1:\d+/)")


def run_server(line: Line, *, cwd: Path, env: dict) -> subprocess.CompletedProcess:
    """A command that serves until stopped (``explore``): started, its page fetched from the address it
    prints, then stopped with SIGINT (Ctrl-C); what it printed and its status, as `subprocess.run` gives."""
    import urllib.request

    proc = subprocess.Popen(line.args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            stdin=subprocess.DEVNULL, text=True)
    out = []
    try:
        for text in proc.stdout:  # the address is its first line; a command that fails ends the loop
            out.append(text)
            if m := SERVING.match(text):
                with urllib.request.urlopen(m["url"], timeout=TIMEOUT_S) as page:
                    if page.status != 200 or b"<html" not in page.read(4096).lower():
                        line.problems.append(f"served no page at {m['url']}")
                break
        else:
            line.problems.append("never printed its address")
    finally:
        proc.send_signal(signal.SIGINT)
        rest, err = proc.communicate(timeout=TIMEOUT_S)
    return subprocess.CompletedProcess(line.args, proc.returncode, "".join(out) + rest, err)


def run_line(line: Line, *, cwd: Path, env: dict) -> None:
    start, cpu = time.monotonic(), _children_cpu()
    if line.args[1:2] == ["explore"]:
        r = run_server(line, cwd=cwd, env=env)
        line.seconds, line.cpu_seconds = time.monotonic() - start, _children_cpu() - cpu
        line.returncode, line.stdout, line.stderr = r.returncode, r.stdout, r.stderr
        if r.returncode != 130 or r.stderr.strip() != "brachiate: stopped by SIGINT":
            line.problems.append(f"exit status {r.returncode} on Ctrl-C, stderr {r.stderr.strip()[-200:]!r}")
        if "Traceback (most recent call last)" in r.stderr:
            line.problems.append("printed a traceback")
        return
    try:
        r = subprocess.run(line.args, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                           stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        line.seconds = time.monotonic() - start
        line.problems.append(f"did not end within {TIMEOUT_S} s")
        return
    line.seconds, line.cpu_seconds = time.monotonic() - start, _children_cpu() - cpu
    line.returncode, line.stdout, line.stderr = r.returncode, r.stdout, r.stderr
    if r.returncode != 0:
        line.problems.append(f"exit status {r.returncode}")
    if not r.stdout.strip():
        line.problems.append("printed nothing")
    if "Traceback (most recent call last)" in r.stderr:
        line.problems.append("printed a traceback")
    if "--json" in line.args:
        try:
            json.loads(r.stdout)
        except ValueError:
            line.problems.append("--json printed something other than one JSON object")
    said = [m["path"] for m in map(WROTE.match, r.stdout.splitlines()) if m]
    marked = [m["path"].rstrip(".") for m in MARKED.finditer(line.comment)]
    for path in dict.fromkeys(said + marked):
        if not (cwd / path).exists():
            line.problems.append(f"says it wrote {path}, which does not exist")


@pytest.fixture(scope="module")
def first_time(tmp_path_factory):
    """Every README command run once, in order, in a fresh clone, each block with an empty numba cache."""
    tmp = tmp_path_factory.mktemp("first-time")
    clone = clone_head(tmp)
    env = {**user_environment(clone), "NUMBA_CACHE_DIR": str(tmp / "numba-cache-probe")}  # kept from the blocks'
    where = subprocess.run([sys.executable, "-c", "import brachiate; print(brachiate.__file__)"], cwd=clone,
                           env=env, capture_output=True, text=True, timeout=120)
    assert where.stdout.strip().startswith(str(clone / "src")), f"brachiate imported from {where.stdout!r}"
    blocks = readme_blocks((clone / "README.md").read_text(encoding="utf-8"))
    for n, block in enumerate(blocks):
        cache = tmp / f"numba-cache-{n}"
        cache.mkdir()
        for line in block:
            line.cached_before = cached_kernels(cache)
            run_line(line, cwd=clone, env={**env, "NUMBA_CACHE_DIR": str(cache)})
            line.cached_after = cached_kernels(cache)
            print(f"{line.seconds:6.1f} s, CPU {line.cpu_seconds:5.1f} s, status {line.returncode}: "
                  f"{' '.join(line.args)}")  # shown with -rP, or on failure
    lines = [line for block in blocks for line in block]
    helped = subprocess.run(["brachiate", "--help"], cwd=clone, env=env, capture_output=True, text=True,
                            timeout=TIMEOUT_S)
    assert helped.returncode == 0, helped.stderr
    return lines, helped.stdout


def test_every_readme_command_runs_as_written_on_a_fresh_clone(first_time):
    lines, _ = first_time
    assert lines, "README.md has no `brachiate` line in a sh block"
    failed = [line for line in lines if line.problems]
    report = "\n\n".join(
        f"$ {line.text}\n  {'; '.join(line.problems)} ({line.seconds:.0f} s)\n  stderr: "
        + "\n  ".join(line.stderr.strip().splitlines()[-8:])
        for line in failed)
    assert not failed, f"{len(failed)} of {len(lines)} README commands failed on a fresh clone:\n\n{report}"


def test_every_subcommand_and_the_version_have_a_readme_example(first_time):
    lines, helped = first_time
    listed = re.search(r"^Commands:\n(?P<rows>(?:  .*\n?)+)", helped, flags=re.M)
    assert listed is not None, helped
    commands = {row.split()[0] for row in listed["rows"].splitlines() if row.startswith("  ") and
                not row.startswith("   ")}
    assert {"simulate", "evolve", "report"} <= commands, commands  # the help was parsed
    run = {line.args[1] for line in lines if len(line.args) > 1}
    missing = sorted(commands - run) + ([] if "--version" in run else ["--version"])
    assert not missing, (f"no README sh block runs: {', '.join(missing)} (add a small example to the README's "
                         "tour of the commands)")


def test_the_readme_sweep_is_a_first_sweep_on_several_cold_workers(first_time):
    """The README's sweep is the first command of its block: its local Dask workers start with an empty numba
    cache and compile the kernels themselves, as on a new machine. With two or more workers, each gets fewer
    numba threads than the CPU count that a worker reads by default, on any machine with more than one CPU: a
    worker given its thread count too late failed at its first compilation (every run of the sweep failed).
    tests/test_sweep_first_time.py leaves the cold sweep to this test and tests the cold `evolve --scheduler`."""
    lines, _ = first_time
    sweeps = [line for line in lines if line.args[1:2] == ["sweep"] and "--local" in line.args]
    assert sweeps, "README.md has no `brachiate sweep ... --local N` line: the cold sweep is untested"
    line = sweeps[0]
    assert int(line.args[line.args.index("--local") + 1]) >= 2, line.text
    assert line.cached_before == 0, "the sweep started with kernels in its cache: it was not a first sweep"
    assert line.cached_after > 0, "the sweep compiled nothing into its cache: its workers did not use it"
    finished = re.search(r"\((\d+) finished, (\d+) failed\)", line.stdout)
    assert finished and int(finished[1]) >= 2 and finished[2] == "0", (line.stdout, line.stderr)


def test_a_readme_line_this_test_cannot_run_fails_it_rather_than_being_skipped():
    readme = "```sh\nbrachiate --version\npython -m brachiate simulate g.json   # → g.txt\n```\n"
    with pytest.raises(pytest.fail.Exception, match="cannot run as one command"):
        readme_blocks(readme)
    with pytest.raises(pytest.fail.Exception, match="cannot run as one command"):
        readme_blocks("```sh\nbrachiate evolve --out runs/x && brachiate report runs/x\n```\n")


def test_the_suite_and_install_lines_are_left_out_and_arrows_mark_what_a_line_writes():
    readme = ("```sh\nmake run     # the main job\nmake test\n```\n\ntext\n\n```python\nbrachiate.simulate(g)\n```\n"
              "```sh\npython3 -m venv .venv && .venv/bin/pip install -e .\n. .venv/bin/activate\n"
              "# a comment line\nbrachiate export g.json --out x/g.xml   # → x/g.xml, MuJoCo\n```\n")
    (block,) = readme_blocks(readme)
    (line,) = block
    assert line.args == ["brachiate", "export", "g.json", "--out", "x/g.xml"]
    assert [m["path"] for m in MARKED.finditer(line.comment)] == ["x/g.xml"]


def test_a_command_that_does_not_write_what_it_says_is_caught(tmp_path):
    says = "print('report: runs/x/report.html'); print('finished: runs/x: the run is finished')"
    line = Line(text="", args=[sys.executable, "-c", says], comment="→ runs/x/best.gif")
    run_line(line, cwd=tmp_path, env=dict(os.environ))
    assert line.returncode == 0
    assert line.problems == ["says it wrote runs/x/report.html, which does not exist",
                             "says it wrote runs/x/best.gif, which does not exist"]
    (tmp_path / "runs" / "x").mkdir(parents=True)
    (tmp_path / "runs" / "x" / "report.html").write_text("")
    (tmp_path / "runs" / "x" / "best.gif").write_text("")
    again = Line(text="", args=line.args, comment=line.comment)
    run_line(again, cwd=tmp_path, env=dict(os.environ))
    assert again.problems == []
    failing = Line(text="", args=[sys.executable, "-c", "import sys; sys.exit(2)"], comment="")
    run_line(failing, cwd=tmp_path, env=dict(os.environ))
    assert failing.problems == ["exit status 2", "printed nothing"]
