"""The report's periodic gaits found in a forked process while the claims, the charts and the page are made
(docs/report.md): the same files, byte for byte, as made one after another in one process."""

from __future__ import annotations

import dataclasses
import hashlib
import os
import resource
from pathlib import Path

import pytest

import brachiate
from brachiate.analysis import report as report_mod
from brachiate.evolution.config import preset


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: the report is drawn in one process")
def test_gaits_found_in_a_forked_process_give_the_same_bytes_as_serial(tmp_path, monkeypatch):
    runs = []
    for seed in (1, 2):  # two runs: per-run subfolders as well as the overview
        cfg = dataclasses.replace(preset("default"), population=16, generations=4, seed=seed)
        brachiate.evolve(cfg, out=tmp_path / f"seed{seed}")
        runs.append(tmp_path / f"seed{seed}")
    before = _children_cpu()
    report_mod.write_report(runs, tmp_path / "forked", animation_seconds=1.0)
    assert _children_cpu() > before  # the gaits were found by a child process
    monkeypatch.setenv("BRACHIATE_REPORT_SERIAL", "1")
    before = _children_cpu()
    report_mod.write_report(runs, tmp_path / "serial", animation_seconds=1.0)
    assert _children_cpu() == before
    forked, serial = _digests(tmp_path / "forked"), _digests(tmp_path / "serial")
    assert "periodic.json" in serial and "report.html" in serial
    a, b = ((tmp_path / k / "report.html").read_text() for k in ("forked", "serial"))
    at = next((i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), None)
    where = None if at is None else (a[max(0, at - 200):at + 200], b[max(0, at - 200):at + 200])
    assert at is None and len(a) == len(b), where  # where the pages differ, if they do
    assert forked == serial


def test_an_error_in_the_child_reaches_the_caller(tmp_path, monkeypatch):
    cfg = dataclasses.replace(preset("default"), population=12, generations=3, seed=0)
    brachiate.evolve(cfg, out=tmp_path / "run")

    def broken(*_, **__):
        raise RuntimeError("gaits broke")

    monkeypatch.setattr(report_mod, "_find_gaits", broken)
    with pytest.raises(RuntimeError, match="gaits broke"):
        report_mod.write_report([tmp_path / "run"], tmp_path / "rep", animation_seconds=1.0)
    assert not (tmp_path / "rep").exists()  # nothing half-written left
