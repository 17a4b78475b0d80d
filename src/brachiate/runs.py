"""Run folders on disk: atomic files, the commit record, one writer at a time, crash points.

A run folder holds (docs/evolution.md, "The run folder" and "Crash safety")::

    config.toml                       every setting, resolved, with the package versions
    individuals.parquet               one row per individual per generation (written at the end)
    generations.parquet               one row per generation
    best.json                         the longest-distance brachiator of the last generation
    checkpoint/state.json             the commit record: what is committed, with the files' hashes
    checkpoint/populations/gNNNNNN.parquet     each committed generation's population and summary row
                                      (only the last is kept once the run is finished)
    .lock                             held (flock) by the one process writing the folder

Every file is written to a temporary name beside it, flushed to disk and
renamed into place (`atomic_write`): a reader sees the whole of one version
or the whole of the next. Files of several generations are committed together
by the commit record: a generation's files carry the generation in their
names and are all written before `checkpoint/state.json`, which names them
and is renamed last. Whatever a crash leaves that the record does not name
is removed by the next writer (`tidy`).

Every file operation goes through `file_op`, which counts them: with
``BRACHIATE_CRASH_AT=N`` (or ``after:N``) the process dies with
``os._exit`` right before (after) its Nth file operation, the stand-in for a
SIGKILL that the crash tests use; ``BRACHIATE_FILE_OPS_LOG=PATH`` appends one
line per operation to PATH.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import math
import os
import re
import signal
import tempfile
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

CONFIG = "config.toml"
INDIVIDUALS = "individuals.parquet"
GENERATIONS = "generations.parquet"
BEST = "best.json"
CHECKPOINT = "checkpoint"
CHECKPOINT_STATE = "checkpoint/state.json"
LOCK = ".lock"
#: The commit record's layout; folders without it (brachiate 0.1) are read by `evolution.run` as before.
FORMAT = 2
#: The per-generation files of a running run, each in checkpoint/KIND/gNNNNNN.parquet.
PART_KINDS = ("populations",)

#: Exit status of a process that the crash hook stopped (as a SIGKILL would: 128 + 9).
CRASH_EXIT = 137

_TMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")  # what atomic_write's tempfile.mkstemp names look like


class RunFolderError(ValueError):
    """A folder that cannot be written, is not a run, or holds a damaged one."""


class Interrupted(BaseException):
    """SIGINT or SIGTERM arrived: the run stopped where it was, its folder resumable.

    A BaseException, like KeyboardInterrupt, so that no ``except Exception``
    on the way swallows it.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_status(self) -> int:
        return 128 + self.signum


def part(kind: str, generation: int) -> str:
    """Where a running run keeps generation g's file of `kind` (one of PART_KINDS)."""
    return f"{CHECKPOINT}/{kind}/g{generation:06d}.parquet"


# --- crash points ---------------------------------------------------------------------------------------

_ops = 0


def file_op(what: str, path: Path | str) -> None:
    """Count one file operation, and die here if BRACHIATE_CRASH_AT says so (see the module docstring)."""
    global _ops
    _ops += 1
    log = os.environ.get("BRACHIATE_FILE_OPS_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as f:
            f.write(f"{_ops} {what} {path}\n")
    at = os.environ.get("BRACHIATE_CRASH_AT")
    if at and not at.startswith("after:") and int(at) == _ops:
        os._exit(CRASH_EXIT)


def _after_op() -> None:
    at = os.environ.get("BRACHIATE_CRASH_AT")
    if at and at.startswith("after:") and int(at[6:]) == _ops:
        os._exit(CRASH_EXIT)


def reset_file_ops() -> None:
    """Start counting file operations from zero (the crash tests call it in each forked child)."""
    global _ops
    _ops = 0


# --- files ----------------------------------------------------------------------------------------------


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def make_dirs(folder: Path) -> None:
    """Create `folder` and its missing parents, one counted operation each."""
    missing = []
    p = folder
    while not p.is_dir():
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        file_op("mkdir", d)
        d.mkdir()
        _fsync_dir(d.parent)
        _after_op()


def atomic_write(path: Path, data: bytes) -> None:
    """Write `data` to `path` through a temporary file and a rename (atomic on POSIX), both durable."""
    make_dirs(path.parent)
    file_op("write", path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        _after_op()
        file_op("rename", path)
        os.replace(tmp, path)
        _fsync_dir(path.parent)
        _after_op()
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def remove(path: Path) -> None:
    """Remove a file or an empty folder (one counted operation), if it is there."""
    if not (path.exists() or path.is_symlink()):
        return
    file_op("remove", path)
    if path.is_dir() and not path.is_symlink():
        path.rmdir()
    else:
        path.unlink()
    _after_op()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def parquet_bytes(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def json_bytes(doc) -> bytes:
    return (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode()


def write_parquet(path: Path, table: pa.Table) -> bytes:
    data = parquet_bytes(table)
    atomic_write(path, data)
    return data


def write_json(path: Path, doc) -> bytes:
    data = json_bytes(doc)
    atomic_write(path, data)
    return data


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def read_checked(folder: Path, name: str, digest: str) -> bytes:
    """The bytes of `folder/name`, which the commit record says hash to `digest`; RunFolderError if not."""
    path = folder / name
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RunFolderError(f"{folder}: {name} is missing, though {CHECKPOINT_STATE} commits it "
                             "(the folder was changed by hand?)") from None
    except OSError as e:
        raise RunFolderError(f"{folder}: {name} unreadable ({e.strerror})") from None
    if sha256(data) != digest:
        raise RunFolderError(f"{folder}: {name} is not the file {CHECKPOINT_STATE} committed (its hash differs: "
                             "damaged, or changed by hand)")
    return data


def read_table(source: Path | bytes) -> pa.Table:
    """The Parquet table in the file `source` (or in these bytes), read on this thread alone.

    pyarrow's default read starts its thread pools, and a process that exits while their threads are still
    starting can abort in their teardown ("terminate called without an active exception", apache/arrow#34314):
    under load, an error's exit status 2 became a SIGABRT. Every table of a run is small; one thread reads it.
    """
    data = source if isinstance(source, bytes) else Path(source).read_bytes()
    with pq.ParquetFile(pa.BufferReader(data)) as f:
        return f.read(use_threads=False)


def table_of(data: bytes, where: str) -> pa.Table:
    try:
        return read_table(data)
    except (pa.ArrowException, OSError, ValueError) as e:
        raise RunFolderError(f"{where}: not a readable Parquet table ({one_line(str(e))})") from None


def one_line(text: str) -> str:
    """`text` with its line breaks (a pyarrow message's, a nested exception's) folded into spaces: error
    messages are one line."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


# --- the folder -----------------------------------------------------------------------------------------


def leftovers(folder: Path) -> list[Path]:
    """The temporary files that interrupted writes left in `folder`, its checkpoint and its report."""
    found = []
    for d in (folder, folder / CHECKPOINT, *[folder / CHECKPOINT / k for k in PART_KINDS], folder / "report"):
        if d.is_dir() and not d.is_symlink():
            found += [p for p in d.iterdir() if _TMP.match(p.name) and p.is_file()]
    return sorted(found)


def _is_only_leftovers(folder: Path) -> bool:
    """True if `folder` holds nothing but a lock file and temporary files (an interrupted start)."""
    return all(p.name == LOCK or (_TMP.match(p.name) and p.is_file()) for p in folder.iterdir())


def check_new_folder(out: Path, *, other: str = "choose another --out", resume: str = "--resume it") -> None:
    """Refuse an `--out` that exists and is not empty, or that cannot be created and written.

    Nothing is created here. A folder that holds only what an interrupted
    start left (a lock file, temporary files) counts as empty. `other` and
    `resume` are the advice the messages give (the command line's flags by
    default; the API passes its own arguments).
    """
    absolute = Path(os.path.abspath(out))
    for name in absolute.parts[1:]:
        if len(os.fsencode(name)) > 255:
            raise RunFolderError(f"{out}: cannot be created (a name in it is longer than 255 bytes)")
    if len(os.fsencode(str(absolute))) >= 4096:
        raise RunFolderError(f"{out}: cannot be created (the path is longer than 4095 bytes)")
    if out.is_symlink() and not out.exists():
        raise RunFolderError(f"{out}: a symbolic link to a missing target ({other})")
    if out.exists():
        if not out.is_dir():
            raise RunFolderError(f"{out}: exists and is not a folder")
        try:
            empty = _is_only_leftovers(out)
        except OSError as e:
            raise RunFolderError(f"{out}: cannot be read ({e.strerror})") from None
        if not empty:
            FolderLock(out).probe()
            raise RunFolderError(f"{out}: not empty ({other}, or {resume} if it is a run)")
        if not os.access(out, os.W_OK | os.X_OK):
            raise RunFolderError(f"{out}: not writable")
        return
    parent = absolute.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise RunFolderError(f"{out}: cannot be created ({parent} is not a writable folder)")
    if parent.resolve().parts[1:2] in (("proc",), ("sys",), ("dev",)):
        raise RunFolderError(f"{out}: cannot be created (under /{parent.resolve().parts[1]}, "
                             "not a file system for data)")


def create_folder(out: Path) -> None:
    """Create the run folder `out` (checked by `check_new_folder`), with its missing parents."""
    try:
        make_dirs(out)
    except OSError as e:
        raise RunFolderError(f"{out}: cannot be created ({e.strerror or e})") from None


def check_run_folder(folder: Path) -> None:
    """Refuse a `--resume` folder that is not a run."""
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such folder")
    if not (folder / CONFIG).is_file():
        if (folder / CONFIG).exists():
            raise RunFolderError(f"{folder}: {CONFIG} is not a file")
        if any(True for _ in folder.iterdir()) and _is_only_leftovers(folder):
            raise RunFolderError(f"{folder}: holds no run: its start was interrupted before {CONFIG} was written; "
                                 "start it again with --out")
        raise RunFolderError(f"{folder}: not a run folder (no {CONFIG})")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RunFolderError(f"{folder}: not writable")


class FolderLock:
    """An exclusive `flock` on `folder/.lock`: one writer per folder.

    The kernel releases it when the process dies, so no stale lock outlives a
    crash. The file stays empty (a crashed run's folder is then the same,
    byte for byte, as one never stopped); the holder's pid, for the message a
    second writer gets, comes from the kernel's table of locks.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.fd: int | None = None

    def acquire(self) -> None:
        path = self.folder / LOCK
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as e:
            raise RunFolderError(f"{self.folder}: cannot create its lock file ({e.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            os.close(fd)
            if e.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise RunFolderError(f"{self.folder}: cannot lock ({e.strerror})") from None
            raise RunFolderError(f"{self.folder} is being written by another process (pid {_holder(path)})") from None
        self.fd = fd

    def probe(self) -> None:
        """RunFolderError if another process holds the lock now; nothing changes on disk."""
        if (self.folder / LOCK).is_file():
            self.acquire()
            self.release()

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def _holder(path: Path) -> str:
    """The pid holding the flock on `path`, from Linux's /proc/locks ("unknown" elsewhere)."""
    try:
        inode = os.stat(path).st_ino
        with open("/proc/locks", encoding="ascii") as f:
            for line in f:
                parts = line.split()
                if "->" not in parts and len(parts) > 5 and parts[1] == "FLOCK" and \
                        parts[5].rsplit(":", 1)[-1] == str(inode):
                    return parts[4]
    except OSError:
        pass
    return "unknown"


@contextlib.contextmanager
def signals_interrupt():
    """Within this block SIGINT and SIGTERM raise `Interrupted` (in the main thread only; else no change).

    The commit protocol makes every point of a run a safe one to stop at, so
    the exception may come anywhere: what it abandons is uncommitted.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def remove_tree(path: Path) -> None:
    """Remove a folder and what is in it, each file one counted operation (leftovers of a crash)."""
    if not path.is_dir() or path.is_symlink():
        remove(path)
        return
    for p in sorted(path.iterdir()):
        remove_tree(p)
    remove(path)


def json_safe(value):
    """Replace non-finite floats by the strings "inf", "-inf", "nan", recursively (JSON has no inf)."""
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value
