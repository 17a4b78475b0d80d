"""Benchmarks and studies, run on demand (not tests); each writes its tables into docs/."""

from __future__ import annotations

import re
from pathlib import Path

_BLOCK = re.compile(r"<!-- (?P<name>[\w.-]+):begin -->\n.*?<!-- (?P=name):end -->\n", re.S)


def write_section(path: Path, name: str, body: str) -> None:
    """Put `body` between ``<!-- name:begin -->`` and ``<!-- name:end -->`` in the Markdown file `path`: in
    place of the block of that name if there is one, else at the end. The rest of the file is kept."""
    block = f"<!-- {name}:begin -->\n{body.rstrip()}\n<!-- {name}:end -->\n"
    text = path.read_text() if path.is_file() else ""
    found = [m for m in _BLOCK.finditer(text) if m.group("name") == name]
    if found:
        m = found[0]
        text = text[: m.start()] + block + text[m.end():]
    else:
        text = text.rstrip("\n") + ("\n\n" if text else "") + block
    path.write_text(text)


def kept_sections(old: str, new: str) -> str:
    """`new`, with every marked block of `old` that `new` lacks appended: a benchmark that rewrites a whole
    page keeps the sections other benchmarks wrote into it."""
    names = {m.group("name") for m in _BLOCK.finditer(new)}
    extra = [m.group(0) for m in _BLOCK.finditer(old) if m.group("name") not in names]
    return new.rstrip("\n") + "\n\n" + "\n".join(extra) if extra else new
