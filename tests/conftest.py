"""Fixtures: the reference cases in tests/data and the installed CLI."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data"
# The reference cases, kept in the repository (tests/data/README.md says where they come from).
VECTORS_PATH = DATA / "simulate_cases.json"


def load_vectors() -> dict:
    return json.loads(VECTORS_PATH.read_text())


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
