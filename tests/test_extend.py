"""`--resume DIR --generations N` (docs/evolution.md, "Extending a run"): a finished run reopened,
or an unfinished one set to a new total, ends with the same bytes as a run asked for N from the start, and a
crash at any file operation of the extension leaves the old finished run or an extension that a rerun
completes (the fault injection of test_crash.py: BRACHIATE_CRASH_AT=N, every operation in turn)."""

from __future__ import annotations

import dataclasses
import json
import random
import shutil
import subprocess
from pathlib import Path

import pytest

import brachiate
from brachiate import runs
from brachiate.evolution import checkpoint, preset
from brachiate.evolution.algorithms import ALGORITHM_CLASSES
from brachiate.evolution.run import is_finished

from .test_crash import count_ops, crashed, same_tree, tree


def tiny(algorithm: str, generations: int, population: int = 8):
    return dataclasses.replace(preset("default"), algorithm=algorithm, population=population,
                               generations=generations, seed=4)


def copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst


def record(folder: Path) -> dict:
    return json.loads((folder / runs.CHECKPOINT_STATE).read_text())


def interrupted(config, folder: Path, after: int) -> None:
    """A run of `config` stopped (as Ctrl-C would) once generation `after` is committed."""
    def stop(row):
        if row["generation"] == after:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        brachiate.evolve(config, out=folder, on_generation=stop)


@pytest.mark.parametrize("algorithm", ["paper", "nsga2"])
def test_a_crash_at_every_operation_of_an_extension_leaves_a_run_that_completes_to_the_same_bytes(
        tmp_path, algorithm):
    base, whole = tmp_path / "base", tmp_path / "whole"
    brachiate.evolve(tiny(algorithm, 3), out=base)
    brachiate.evolve(tiny(algorithm, 5), out=whole)
    old = tree(base)
    total = count_ops(lambda: brachiate.resume(copy(base, tmp_path / "probe"), generations=5))
    same_tree(whole, tmp_path / "probe")
    assert total > 20, total
    rng = random.Random(algorithm)
    kinds = {"old": 0, "extension": 0, "extended": 0}
    for n in range(1, total + 1):
        folder = copy(base, tmp_path / f"c{n}")
        assert crashed(lambda folder=folder: brachiate.resume(folder, generations=5), str(n)) == runs.CRASH_EXIT, n
        state = record(folder)
        if state == json.loads(old["checkpoint/state.json"]):  # the old finished run, as a reader sees it
            kinds["old"] += 1
            assert is_finished(folder)
            for name in state["files"]:
                assert (folder / name).read_bytes() == old[name], (n, name)
            again = copy(folder, tmp_path / f"old{n}")
            brachiate.resume(again)  # a plain resume: the old run, tidied
            same_tree(base, again)
        elif state["finished"] and "extension" not in state:  # the extension's end committed, not yet tidied
            kinds["extended"] += 1
            assert state["generations"] == 5, (n, state)
        else:  # an extension under way: the record says so, or is a resumable run of 5 generations
            kinds["extension"] += 1
            assert not is_finished(folder), n
            assert state.get("extension", {}).get("generations") == 5 or (
                state["generations"] == 5 and not state["finished"]), (n, state)
        if n % 4 == 0:  # and crash the rerun too, somewhere in it
            crashed(lambda folder=folder: brachiate.resume(folder, generations=5), str(rng.randint(1, total)))
        brachiate.resume(folder, generations=5)  # the same command again
        same_tree(whole, folder)
    assert kinds["old"] > 0 and kinds["extension"] > 0, kinds
    folder = copy(base, tmp_path / "after")
    assert crashed(lambda: brachiate.resume(folder, generations=5), f"after:{total}") == runs.CRASH_EXIT
    same_tree(whole, folder)
    print(f"{algorithm}: {total + 1} crash points of an extension tested ({kinds})")


def test_an_unfinished_run_set_to_a_new_total_at_every_crash_point(tmp_path):
    base, whole = tmp_path / "base", tmp_path / "whole"
    interrupted(tiny("paper", 6), base, after=1)  # generations 0 and 1 committed of 6
    brachiate.evolve(tiny("paper", 4), out=whole)
    total = count_ops(lambda: brachiate.resume(copy(base, tmp_path / "probe"), generations=4))
    same_tree(whole, tmp_path / "probe")
    for n in range(1, total + 1):
        folder = copy(base, tmp_path / f"c{n}")
        assert crashed(lambda folder=folder: brachiate.resume(folder, generations=4), str(n)) == runs.CRASH_EXIT, n
        brachiate.resume(folder, generations=4)
        same_tree(whole, folder)
    # and longer than it was asked at first, too
    folder = copy(base, tmp_path / "longer")
    brachiate.resume(folder, generations=7)
    brachiate.evolve(tiny("paper", 7), out=tmp_path / "whole7")
    same_tree(tmp_path / "whole7", folder)


def rename_op(work, tmp_path: Path, path: Path) -> int:
    """The number of the file operation of `work` that renames `path` into place."""
    import os

    ops = tmp_path / "ops.log"
    os.environ["BRACHIATE_FILE_OPS_LOG"] = str(ops)
    try:
        count_ops(work)
    finally:
        del os.environ["BRACHIATE_FILE_OPS_LOG"]
    return next(int(line.split()[0]) for line in ops.read_text().splitlines()
                if line.split()[1:] == ["rename", str(path)])


def test_a_run_that_committed_nothing_takes_the_new_total_too(tmp_path):
    n = rename_op(lambda: brachiate.evolve(tiny("paper", 6), out=tmp_path / "probe"), tmp_path,
                  tmp_path / "probe" / runs.CONFIG)
    folder = tmp_path / "bare"
    assert crashed(lambda: brachiate.evolve(tiny("paper", 6), out=folder), f"after:{n}") == runs.CRASH_EXIT
    assert (folder / runs.CONFIG).is_file() and checkpoint.read_state(folder) is None
    brachiate.resume(folder, generations=3)
    brachiate.evolve(tiny("paper", 3), out=tmp_path / "whole")
    same_tree(tmp_path / "whole", folder)


def test_an_extension_begun_is_completed_by_a_plain_resume_and_holds_its_count(tmp_path):
    base, whole = tmp_path / "base", tmp_path / "whole"
    brachiate.evolve(tiny("paper", 3), out=base)
    brachiate.evolve(tiny("paper", 5), out=whole)
    n = rename_op(lambda: brachiate.resume(copy(base, tmp_path / "probe"), generations=5), tmp_path,
                  tmp_path / "probe" / runs.CONFIG)
    folder = copy(base, tmp_path / "cut")
    assert crashed(lambda: brachiate.resume(folder, generations=5), str(n)) == runs.CRASH_EXIT  # config not yet new
    state = record(folder)
    assert state["finished"] and state["extension"]["generations"] == 5 and not is_finished(folder)
    with pytest.raises(runs.RunFolderError, match="an extension to 5 generations was begun"):
        brachiate.resume(folder, generations=6)
    brachiate.resume(folder)  # what the interrupted run's message says to type
    same_tree(whole, folder)


def test_the_same_count_does_nothing_and_fewer_than_committed_is_refused(tmp_path):
    base = tmp_path / "base"
    brachiate.evolve(tiny("paper", 3), out=base)
    before = tree(base)
    brachiate.resume(base, generations=3)
    assert tree(base) == before
    for n, words in ((2, "has committed 3 generations; it cannot be cut to 2"), (0, "generations must be >= 1")):
        with pytest.raises((runs.RunFolderError, brachiate.ConfigError), match=words):
            brachiate.resume(base, generations=n)
        assert tree(base) == before
    cut = tmp_path / "cut"
    interrupted(tiny("paper", 6), cut, after=2)
    before = tree(cut)
    with pytest.raises(runs.RunFolderError, match="has committed 3 generations; it cannot be cut to 2"):
        brachiate.resume(cut, generations=2)
    assert tree(cut) == before


@pytest.mark.parametrize("algorithm", list(ALGORITHM_CLASSES))
def test_every_algorithm_extends_to_the_same_bytes_or_is_refused_before_anything_is_written(tmp_path, algorithm):
    """An algorithm whose state cannot be taken up from a finished run (epscma keeps every generation's state
    in parts that a finished run no longer holds, and its schedule depends on the count) is refused whole."""
    base, whole = tmp_path / "base", tmp_path / "whole"
    brachiate.evolve(tiny(algorithm, 3, population=16), out=base)
    brachiate.evolve(tiny(algorithm, 5, population=16), out=whole)
    before = tree(base)
    try:
        brachiate.resume(base, generations=5)
    except runs.RunFolderError as e:
        assert algorithm not in ("paper", "random", "nsga2", "smsemoa", "agemoea2"), e  # these keep no history
        assert f"this {algorithm} run cannot be extended to 5 generations" in str(e)
        assert tree(base).keys() - {runs.LOCK} == before.keys() - {runs.LOCK}
        assert all(tree(base)[k] == v for k, v in before.items())
        return
    same_tree(whole, base)


def test_the_command(cli, tmp_path):
    base, whole = tmp_path / "base", tmp_path / "whole"
    brachiate.evolve(tiny("paper", 2), out=base)
    brachiate.evolve(tiny("paper", 3), out=whole)

    def evolve(*args):
        return subprocess.run([cli, "evolve", "--quiet", "--no-report", *args], capture_output=True, text=True,
                              timeout=300)

    for args, words in ((["--generations", "1"], "it cannot be cut to 1"),
                        (["--generations", "3", "--seed", "1"], "--resume takes no other settings but --generations"),
                        (["--generations", "0"], "generations must be >= 1")):
        before = tree(base)
        r = evolve("--resume", str(base), *args)
        assert r.returncode == 2 and r.stdout == "", (args, r.stderr)
        assert r.stderr.count("\n") == 1 and words in r.stderr, (args, r.stderr)
        assert tree(base) == before
    r = evolve("--resume", str(base), "--generations", "3", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["config"]["generations"] == 3
    same_tree(whole, base)
    r = evolve("--resume", str(base), "--generations", "3")
    assert r.returncode == 0 and "already finished; nothing to do" in r.stdout, r.stderr
    assert checkpoint.read_state(base)["finished"]
