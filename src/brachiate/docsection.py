"""Marked sections of a Markdown page, rewritten in place by the code that computes them.

A section is the text between ``<!-- NAME:begin -->`` and ``<!-- NAME:end -->``; a study or a benchmark
rewrites its own section and leaves the rest of the page (the prose around it) as it was.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Literal

_BLOCK = re.compile(r"<!-- (?P<name>[\w.-]+):begin -->\n.*?<!-- (?P=name):end -->\n", re.S)


def markers(name: str) -> tuple[str, str]:
    """The begin and end markers of the section `name`."""
    return f"<!-- {name}:begin -->", f"<!-- {name}:end -->"


def write_section(path: Path, name: str, body: str, *, missing: Literal["append", "skip", "error"] = "append",
                  heading: str | None = None) -> bool:
    """Put ``begin + "\\n" + body + "\\n" + end`` in place of the section `name` of the Markdown file `path`.

    Without that section, `missing` says what happens: ``"append"`` adds it at the end (after `heading`, a
    line of its own, when given), ``"skip"`` leaves the file as it is, ``"error"`` raises ValueError.
    Returns whether the file was written.
    """
    begin, end = markers(name)
    block = f"{begin}\n{body}\n{end}"
    doc = path.read_text() if path.is_file() else ""
    if begin in doc and end in doc:
        a, b = doc.index(begin), doc.index(end) + len(end)
        path.write_text(doc[:a] + block + doc[b:])
        return True
    if missing == "skip":
        return False
    if missing == "error":
        raise ValueError(f"{path} has no section {name!r} (the lines {begin} and {end})")
    head = f"{heading}\n\n" if heading else ""
    path.write_text(doc.rstrip("\n") + ("\n\n" if doc else "") + head + block + "\n")
    return True


def kept_sections(old: str, new: str) -> str:
    """`new`, with every section of `old` that `new` lacks appended: code that rewrites a whole page keeps
    the sections other code wrote into it."""
    names = {m.group("name") for m in _BLOCK.finditer(new)}
    extra = [m.group(0) for m in _BLOCK.finditer(old) if m.group("name") not in names]
    return new.rstrip("\n") + "\n\n" + "\n".join(extra) if extra else new
