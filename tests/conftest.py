"""Shared fixtures: the reference vectors in ../shared and the installed CLI."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BRACHIATE_SHARED", ROOT.parent / "shared"))


def load_vectors() -> dict:
    path = SHARED / "vectors" / "simulate_cases.json"
    if not path.is_file():
        # Needed, not optional: fail loudly rather than skip.
        raise FileNotFoundError(
            f"reference cases not found at {path}; check out ../shared beside the project "
            "or set BRACHIATE_SHARED to its location"
        )
    return json.loads(path.read_text())


@pytest.fixture(scope="session")
def vectors() -> dict:
    return load_vectors()


@pytest.fixture(scope="session")
def cli() -> str:
    """The installed `brachiate` command, beside the running interpreter."""
    exe = Path(sys.executable).with_name("brachiate")
    if exe.is_file():
        return str(exe)
    found = shutil.which("brachiate")
    if not found:
        raise FileNotFoundError("the brachiate command is not installed (run `make install`)")
    return found


def number(v) -> float:
    """A number of the JSON contract: non-finite ones come as strings."""
    return float(v)
