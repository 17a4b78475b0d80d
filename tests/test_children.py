"""A helper process ends with its parent, even while it holds the GIL (brachiate.children)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")

# The parent starts a child that asks to die with it and then blocks in C holding the GIL (ctypes.PyDLL keeps
# it), so that only the kernel's parent-death signal can end it; the parent prints the child's pid and waits.
PARENT = r"""
import subprocess, sys
child = subprocess.Popen([sys.executable, "-c", '''
import ctypes, os, sys
sys.path.insert(0, sys.argv[1])
from brachiate.children import die_with_parent
die_with_parent(os.getppid())
print("ready", flush=True)
ctypes.PyDLL(None).sleep(600)
''', sys.argv[1]], stdout=subprocess.PIPE, text=True)
assert child.stdout.readline() == "ready\n"
print(child.pid, flush=True)
child.wait()
"""


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the parent-death signal is Linux's")
def test_a_child_holding_the_gil_dies_with_its_killed_parent():
    parent = subprocess.Popen([sys.executable, "-c", PARENT, SRC], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert _alive(child)
        parent.kill()
        parent.wait(timeout=30)
        deadline = time.monotonic() + 10
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), "the child outlived its parent"
    finally:
        parent.kill()


def test_a_parent_of_zero_asks_for_nothing():
    from brachiate.children import die_with_parent

    assert die_with_parent(0) is None and die_with_parent(-1) is None
    assert os.getpid() > 0  # still alive: nothing was armed against this process
