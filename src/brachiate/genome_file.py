"""A genome file (GENOME.json) read and checked: its genome, and the body and settings it was simulated with.

A genome file is a JSON object with key ``"genome"``: 25 finite numbers
(docs/model.md, Genome). A run's ``best.json`` is one, and also holds the
``"body"`` and ``"simulation"`` it was simulated with; any other key is
left alone. `read_genome_file` reads one whole and returns a `GenomeFile`,
or raises `GenomeFileError` with one line naming the file and the problem;
`read_brachiator` adds the body and settings to simulate it with
(`GenomeFile.model`, which refuses a body or step that conflicts with the
file's own). What is refused:

- a path that is no regular file (a folder, a FIFO, a device) is refused
  before it is opened for reading, so a FIFO never blocks the caller; a run
  folder's message names its ``best.json``;
- a file larger than `MAX_BYTES` is refused before it is read (a genome
  file is a few KB; a sparse file of gigabytes would otherwise be read
  whole before it could be called "not JSON");
- a key given twice in one object is refused, naming the key (JSON's
  parsers keep the last, silently);
- text that is not UTF-8, not JSON, nested too deeply or holds a number no
  float holds; a genome that is not 25 finite numbers (`simulation.as_genome`);
  a ``"body"`` or ``"simulation"`` that is not one.
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass, replace
from pathlib import Path

from .body import Body, BodyError, get_body, preset_name
from .runs import RunFolderError, check_if_committed, one_line
from .simulation import GENOME_SIZE, GenomeError, Settings, SettingsError, as_genome

#: The largest genome file read [bytes]. A best.json with its body, settings and measures is about 2 KB.
MAX_BYTES = 1_000_000
#: The longest part of a key quoted in a message [characters].
KEY_SHOWN = 60


class GenomeFileError(ValueError):
    """A genome file that cannot be read or is not a genome file: the message names the file and why."""


@dataclass(frozen=True)
class GenomeFile:
    """A genome file, read and checked.

    ``body`` and ``settings`` are those the file says it was simulated with
    (a run's best.json holds both), or None where it says nothing; ``doc``
    is the whole JSON object.
    """

    path: Path
    genome: tuple[float, ...]
    body: Body | None
    settings: Settings | None
    doc: dict

    def model(self, *, body: str | Body | None = None, dt: float | None = None,
              changes: dict | None = None) -> tuple[Body, Settings]:
        """The body and settings to simulate the genome with: the file's own where it holds them (a run's
        best.json does), else ``body`` (default: the paper's) and the default settings with step ``dt`` and
        the settings ``changes`` (by name: ``{"inversion_stop": False}``).

        A body, step or setting that the file says otherwise about is a GenomeFileError (naming the
        command's flags, --body, --dt and --set), never silently obeyed or ignored; BodyError for an unknown
        body, SettingsError for a setting out of range.
        """
        changes = changes or {}
        if self.body is not None:
            if body is not None and get_body(body) != self.body:
                given = body if isinstance(body, str) else preset_name(body)
                raise GenomeFileError(f"{self.path} holds the body it was simulated with ({preset_name(self.body)}, "
                                      f"arm {self.body.arm_length:g} m); --body {given} conflicts with it "
                                      "(leave --body out)")
            own = self.body
        else:
            own = get_body(body or "paper")
        if self.settings is None:
            return own, replace(Settings() if dt is None else replace(Settings(), dt=dt), **changes)
        for key, value in changes.items():
            if getattr(self.settings, key) != value:
                raise GenomeFileError(f"{self.path} holds the settings it was simulated with ({key} "
                                      f"{getattr(self.settings, key)!r}); --set simulation.{key} conflicts with "
                                      "them (leave it out, or remove \"simulation\" from the file)")
        if dt is not None and dt != self.settings.dt:
            raise GenomeFileError(f"{self.path} holds the step it was simulated with ({self.settings.dt:g} s); "
                                  f"--dt {dt:g} conflicts with it (leave --dt out, or remove "
                                  "\"simulation\" from the file)")
        return own, self.settings


class _DuplicateKey(Exception):
    """Raised by the JSON parser's object hook (not a ValueError: json's own errors are those)."""

    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _no_duplicates(pairs: list[tuple[str, object]]) -> dict:
    doc: dict = {}
    for key, value in pairs:
        if key in doc:
            raise _DuplicateKey(key)
        doc[key] = value
    return doc


def _size(n: int) -> str:
    """A size in bytes as people read it: 512 bytes, 1 MB, 2.15 GB (powers of 1000)."""
    if n < 1000:
        return f"{n} bytes"
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    raise AssertionError("unreachable")  # pragma: no cover


_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"))


def _not_a_file(path: str, mode: int) -> GenomeFileError:
    """The refusal of a path that is no regular file, saying what it is."""
    if stat.S_ISDIR(mode):
        folder = Path(path)
        if (folder / "best.json").is_file():
            return GenomeFileError(f"{path}: is a folder, not a genome file (its best brachiator is "
                                   f"{folder / 'best.json'})")
        if (folder / "config.toml").is_file():
            return GenomeFileError(f"{path}: is a folder, not a genome file (a run folder with no best.json "
                                   "yet: the run has not finished)")
        return GenomeFileError(f"{path}: is a folder, not a genome file")
    kind = next((name for test, name in _KINDS if test(mode)), "not a file of data")
    return GenomeFileError(f"{path}: not a regular file ({kind}), so not a genome file")


def _unreadable(path: str, e: OSError) -> GenomeFileError:
    if isinstance(e, (FileNotFoundError, NotADirectoryError)):
        return GenomeFileError(f"{path}: no such file")
    return GenomeFileError(f"{path}: cannot be read ({e.strerror or e})")


def _too_large(path: str, size: int) -> GenomeFileError:
    return GenomeFileError(f"{path}: is {_size(size)}, too large for a genome file (at most {_size(MAX_BYTES)}; "
                           "a genome file is a few kB)")


def read_bytes(path: str | os.PathLike) -> bytes:
    """The bytes of the genome file at `path`, or GenomeFileError: no such file, no regular file (said
    without opening it, so that a FIFO never blocks), larger than MAX_BYTES (said before reading it)."""
    name = os.fspath(path)
    try:
        mode = os.stat(name).st_mode
    except OSError as e:
        raise _unreadable(name, e) from None
    if not stat.S_ISREG(mode):
        raise _not_a_file(name, mode)
    try:  # O_NONBLOCK: should a FIFO take the file's place after the check, opening it does not wait
        fd = os.open(name, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as e:
        raise _unreadable(name, e) from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _not_a_file(name, info.st_mode)
        if info.st_size > MAX_BYTES:
            raise _too_large(name, info.st_size)
        with os.fdopen(fd, "rb", closefd=False) as f:
            data = f.read(MAX_BYTES + 1)  # at most one byte more than allowed: a file that grew is refused too
    except OSError as e:
        raise _unreadable(name, e) from None
    finally:
        os.close(fd)
    if len(data) > MAX_BYTES:
        raise _too_large(name, len(data))
    return data


def parse(data: bytes, path: str) -> dict:
    """The JSON object of a genome file's bytes (GenomeFileError naming `path` and what is wrong)."""
    try:
        doc = json.loads(data.decode("utf-8"), object_pairs_hook=_no_duplicates)
    except UnicodeDecodeError:
        raise GenomeFileError(f"{path}: not UTF-8 text") from None
    except _DuplicateKey as e:
        shown = json.dumps(e.key[:KEY_SHOWN]) + ("…" if len(e.key) > KEY_SHOWN else "")
        raise GenomeFileError(f"{path}: duplicate key {shown} (given twice in one object; which one is "
                              "meant cannot be told)") from None
    except json.JSONDecodeError as e:
        raise GenomeFileError(f"{path}: not JSON ({e.msg} at line {e.lineno} column {e.colno})") from None
    except ValueError:  # an integer of more digits than Python converts (sys.get_int_max_str_digits)
        raise GenomeFileError(f"{path}: holds an integer too long to be a number of a genome") from None
    except RecursionError:
        raise GenomeFileError(f"{path}: nested too deeply to be a genome file") from None
    if not isinstance(doc, dict) or "genome" not in doc:
        raise GenomeFileError(f'{path}: expected an object with key "genome"')
    return doc


def _genome(doc: dict, path: str) -> tuple[float, ...]:
    genome = doc["genome"]
    if not isinstance(genome, list):
        raise GenomeFileError(f'{path}: "genome" must be a list of {GENOME_SIZE} numbers')
    if len(genome) != GENOME_SIZE:
        raise GenomeFileError(f'{path}: "genome" has {len(genome)} numbers, expected {GENOME_SIZE}')
    try:
        checked = as_genome(genome)  # the API's own check: real, finite numbers
    except GenomeError as e:
        raise GenomeFileError(f"{path}: {e}") from None
    return tuple(checked.tolist())


def _section(doc: dict, path: str, key: str, *, holds: str, make, errors: tuple, what: str):
    """``doc[key]`` made into an object by `make` (None where the file has no `key`): GenomeFileError if it
    is no JSON object (an object of `holds`) or `make` refuses it with one of `errors` (it is not `what`)."""
    if key not in doc:
        return None
    if not isinstance(doc[key], dict):
        raise GenomeFileError(f'{path}: "{key}" must be an object of {holds}')
    try:
        return make(doc[key])
    except errors as e:
        raise GenomeFileError(f'{path}: "{key}" is not {what} ({one_line(str(e))})') from None


def _body(doc: dict, path: str) -> Body | None:
    return _section(doc, path, "body", holds="body parameters", make=Body.from_dict,
                    errors=(BodyError, TypeError, ValueError), what="a body")


def _settings(doc: dict, path: str) -> Settings | None:
    return _section(doc, path, "simulation", holds="simulation settings", make=lambda d: Settings(**d),
                    errors=(SettingsError, TypeError, ValueError), what="a set of simulation settings")


def read_genome_file(path: str | os.PathLike) -> GenomeFile:
    """The genome file at `path`, read whole and checked (the module's docstring lists what is refused).

    Raises GenomeFileError, one line naming the file and the problem.
    """
    name = os.fspath(path)
    data = read_bytes(name)  # checks first that it is a regular file of a genome file's size
    try:
        check_if_committed(Path(name))  # a run's best.json: the one its commit record names
    except RunFolderError as e:
        raise GenomeFileError(str(e)) from None
    doc = parse(data, name)
    genome = _genome(doc, name)
    return GenomeFile(path=Path(name), genome=genome, body=_body(doc, name), settings=_settings(doc, name), doc=doc)


@dataclass(frozen=True)
class Brachiator:
    """A genome and the body and settings to simulate it with."""

    genome: tuple[float, ...]
    body: Body
    settings: Settings


def read_brachiator(path: str | os.PathLike, *, body: str | Body | None = None, dt: float | None = None,
                    changes: dict | None = None) -> Brachiator:
    """The genome file at `path` (`read_genome_file`) with the body and settings to simulate it with
    (`GenomeFile.model`): GenomeFileError, BodyError or SettingsError, one line naming the problem."""
    gf = read_genome_file(path)
    return Brachiator(gf.genome, *gf.model(body=body, dt=dt, changes=changes))
