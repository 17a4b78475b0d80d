"""The process's environment (brachiate.environment): a compile cut short by a signal leaves no traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")

# An llvmlite object whose constructor never ran, as when SIGINT or SIGTERM lands in a numba compile: its
# __del__ fails on the missing handle when it is collected.
HALF_MADE = """
import gc
from llvmlite.binding import ffi
o = ffi.ObjectRef.__new__(ffi.ObjectRef)
del o
gc.collect()
"""
OTHER = """
class Bad:
    def __del__(self):
        raise ValueError("a bug of someone else's")
b = Bad()
del b
"""


def _stderr(code: str, *, with_brachiate: bool) -> str:
    head = f"import sys; sys.path.insert(0, {SRC!r}); import brachiate\n" if with_brachiate else ""
    return subprocess.run([sys.executable, "-c", head + code], capture_output=True, text=True, timeout=120).stderr


def test_llvmlites_teardown_of_a_half_made_object_prints_nothing():
    assert "_as_parameter_" in _stderr(HALF_MADE, with_brachiate=False)  # what the command used to print
    assert _stderr(HALF_MADE, with_brachiate=True) == ""


def test_any_other_ignored_exception_is_still_shown():
    err = _stderr(OTHER, with_brachiate=True)
    assert "Exception ignored" in err and "a bug of someone else's" in err
