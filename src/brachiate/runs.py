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

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

CONFIG = "config.toml"
INDIVIDUALS = "individuals.parquet"
GENERATIONS = "generations.parquet"
BEST = "best.json"
CHECKPOINT = "checkpoint"
CHECKPOINT_STATE = "checkpoint/state.json"
LOCK = ".lock"
#: The final population's front with its check at dt/4, written only by a run with confirm_dt (--confirm-dt).
FRONT = "front.parquet"
#: A run folder's own files beside checkpoint/: nothing but its run writes them.
OWN_FILES = (CONFIG, INDIVIDUALS, GENERATIONS, BEST, FRONT, LOCK)
#: The commit record's layout; folders without it (brachiate 0.1) are read by `evolution.run` as before.
FORMAT = 2
#: The per-generation files of a running run, each in checkpoint/KIND/gNNNNNN.parquet.
PART_KINDS = ("populations",)

#: Exit status of a process that the crash hook stopped (as a SIGKILL would: 128 + 9).
CRASH_EXIT = 137

_TMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")  # what atomic_write's tempfile.mkstemp names look like


class RunFolderError(ValueError):
    """A folder that cannot be written, is not a run, or holds a damaged one."""


class DiskFull(RunFolderError):
    """No room on the disk for a file: its path, the bytes it needed, the bytes that were free.

    Raised by `atomic_write` in place of the OSError (ENOSPC, EDQUOT); nothing half-written is left, and
    what was committed before stays committed, so the command can be run again once there is room.
    """

    def __init__(self, path: Path, needed: int, free: int | None) -> None:
        there = "" if free is None else f", {size_text(free)} free there"
        #: the problem alone, without the advice, for a caller that knows better what to do next
        self.what = f"{path}: no space left on its disk ({size_text(needed)} to write{there})"
        super().__init__(f"{self.what}; what was committed before is kept: free some space and run the command "
                         "again")
        self.path, self.needed, self.free = path, needed, free


def size_text(n: int) -> str:
    """A number of bytes for a message: 512 bytes, 12.3 kB, 4.5 MB, 1.2 GB (powers of 1000)."""
    if n < 1000:
        return f"{n} bytes"
    for unit in ("kB", "MB", "GB", "TB"):
        n /= 1000
        if n < 1000 or unit == "TB":
            return f"{n:.1f} {unit}"
    raise AssertionError  # pragma: no cover


def free_bytes(folder: Path) -> int | None:
    """The bytes an unprivileged writer may still put on `folder`'s file system (None if unknown)."""
    try:
        st = os.statvfs(folder)
    except OSError:
        return None
    return st.f_bavail * st.f_frsize


#: The errors of a write that found no room: the disk is full, or the user's quota is.
NO_SPACE = (errno.ENOSPC, errno.EDQUOT)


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
    """Write `data` to `path` through a temporary file and a rename (atomic on POSIX), both durable.

    A disk with no room for it is `DiskFull`, and nothing is left of the attempt."""
    try:
        _atomic_write(path, data)
    except OSError as e:
        if e.errno not in NO_SPACE:
            raise
        folder = path.parent
        while not folder.is_dir() and folder != folder.parent:
            folder = folder.parent
        raise DiskFull(path, len(data), free_bytes(folder)) from None


def _atomic_write(path: Path, data: bytes) -> None:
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


# pyarrow's conversions between its arrays and numpy's (pa.array, Array.to_numpy) first import pandas, where it
# is installed (the study's extra installs it), to see whether they were given a pandas object: a slow import in
# every process that writes or reads a run's tables (docs/testing.md). These two make the same arrays from and to
# their buffers; anything else (a null, another type) goes to pyarrow's own conversion.
_FIXED = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float64(): np.float64}


def arrow_array(values, type: pa.DataType) -> pa.Array:
    """`pa.array(values, type=type)` for a column of numbers, booleans or strings, without importing pandas."""
    if pa.types.is_string(type):
        if any(v is None for v in values):
            return pa.array(values, type=type)
        encoded = [str(v).encode() for v in values]
        offsets = np.zeros(len(encoded) + 1, dtype=np.int32)
        np.cumsum([len(b) for b in encoded], out=offsets[1:])
        return pa.Array.from_buffers(type, len(encoded), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])
    if type not in _FIXED and not pa.types.is_boolean(type):
        return pa.array(values, type=type)
    raw = np.asarray(values)
    if raw.dtype == object or raw.ndim != 1:  # None (a null), or not a flat column
        return pa.array(values, type=type)
    dtype = np.bool_ if pa.types.is_boolean(type) else _FIXED[type]
    arr = np.ascontiguousarray(raw, dtype=dtype)
    if raw.dtype != arr.dtype and not np.can_cast(raw.dtype, arr.dtype) and not np.array_equal(arr, raw):
        return pa.array(values, type=type)  # a value the type cannot hold: pyarrow's error
    data = np.packbits(arr, bitorder="little") if dtype is np.bool_ else arr
    return pa.Array.from_buffers(type, len(arr), [None, pa.py_buffer(data)])


def numpy_array(column: pa.ChunkedArray) -> np.ndarray:
    """`column.to_numpy()` for a column of numbers or booleans without nulls, without importing pandas."""
    chunks = column.chunks
    if column.null_count or (column.type not in _FIXED and not pa.types.is_boolean(column.type)):
        return column.to_numpy()
    if pa.types.is_boolean(column.type):
        parts = [np.unpackbits(np.frombuffer(c.buffers()[1], np.uint8), count=c.offset + len(c),
                               bitorder="little")[c.offset:].astype(bool) for c in chunks if len(c)]
        dtype = np.bool_
    else:
        dtype = _FIXED[column.type]
        parts = [np.frombuffer(c.buffers()[1], dtype, count=len(c), offset=c.offset * np.dtype(dtype).itemsize)
                 for c in chunks if len(c)]
    if not parts:
        return np.zeros(0, dtype=dtype)
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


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


def check_run_folder(folder: Path, *, write: bool = True) -> None:
    """Refuse a folder that is not a run: for a writer (``write``, a resume), one it cannot write too; a reader
    needs read access alone (`open_run`)."""
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: no such folder")
    if not os.access(folder, os.R_OK | os.X_OK):
        raise RunFolderError(f"{folder}: not readable")
    if not (folder / CONFIG).is_file():
        if (folder / CONFIG).exists():
            raise RunFolderError(f"{folder}: {CONFIG} is not a file")
        if any(True for _ in folder.iterdir()) and _is_only_leftovers(folder):
            raise RunFolderError(f"{folder}: holds no run: its start was interrupted before {CONFIG} was written; "
                                 "start it again with --out")
        raise RunFolderError(f"{folder}: not a run folder (no {CONFIG})")
    if write and not os.access(folder, os.W_OK | os.X_OK):
        raise RunFolderError(f"{folder}: not writable")


def run_owning(path: Path) -> Path | None:
    """The run folder of which `path` is, or would be, one of its own files (`OWN_FILES`, or anything under
    its checkpoint/), or None. A folder is a run's if it holds config.toml."""
    p = Path(os.path.abspath(path))
    if p.name in OWN_FILES and (p.parent / CONFIG).is_file():
        return p.parent
    for folder in p.parents:
        if folder.name == CHECKPOINT and (folder.parent / CONFIG).is_file():
            return folder.parent
    return None


def check_if_committed(path: Path) -> None:
    """If `path` is a file of a run folder that the folder's commit record names (its best.json, say),
    RunFolderError unless it is the file the record committed; nothing for any other file."""
    folder = path.parent
    if not (folder / CONFIG).is_file():
        return
    record = read_record(folder)
    if record is not None and "format" in record and path.name in record["files"]:
        read_checked(folder, path.name, record["files"][path.name])


# --- the commit record ----------------------------------------------------------------------------------


def read_record(folder: Path) -> dict | None:
    """The commit record (checkpoint/state.json), checked for form; None if there is none (nothing was
    committed)."""
    path = folder / CHECKPOINT_STATE
    if not path.exists() and not path.is_symlink():
        return None
    if not path.is_file():
        raise RunFolderError(f"{folder}: {CHECKPOINT_STATE} is not a file (the folder was changed by hand?)")
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as e:
        raise RunFolderError(f"{folder}: {CHECKPOINT_STATE} unreadable "
                             f"({one_line(str(e)) or type(e).__name__})") from None
    if not isinstance(state, dict):
        raise RunFolderError(f"{folder}: {CHECKPOINT_STATE} is not a JSON object")
    for key, kind in (("generation", int), ("evaluations", int), ("finished", bool)):
        v = state.get(key)
        if not isinstance(v, kind) or (kind is int and (isinstance(v, bool) or v < 0)):
            raise RunFolderError(f"{folder}: {CHECKPOINT_STATE}: {key!r} must be "
                                 f"{'a whole number >= 0' if kind is int else 'true or false'}, got {v!r}")
    if "format" in state:
        if state["format"] != FORMAT:
            raise RunFolderError(f"{folder}: {CHECKPOINT_STATE} has format {state['format']!r}; "
                                 f"this brachiate reads format {FORMAT}")
        files = state.get("files")
        if not isinstance(files, dict) or not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
            raise RunFolderError(f"{folder}: {CHECKPOINT_STATE}: 'files' must map names to hashes")
    if "extension" in state:
        ext = state["extension"]
        if (not isinstance(ext, dict) or not isinstance(ext.get("generations"), int)
                or isinstance(ext.get("generations"), bool) or not isinstance(ext.get("config"), str)
                or ext.get("config_sha256") != sha256(ext["config"].encode())):
            raise RunFolderError(f"{folder}: {CHECKPOINT_STATE}: 'extension' must hold the generations, "
                                 "config.toml and its hash")
    return state


def check_config_committed(folder: Path, record: dict | None, config_bytes: bytes) -> None:
    """RunFolderError unless `config_bytes` (config.toml's) are those `record` commits: its own, or, while an
    extension is under way, the extension's. A record without a format (brachiate 0.1) names no hash."""
    if record is None or "format" not in record:
        return
    ext = record.get("extension")
    committed = {record.get("config_sha256")} | ({ext["config_sha256"]} if ext else set())  # mid-extension: both
    if sha256(config_bytes) not in committed:
        raise RunFolderError(f"{folder}: {CONFIG} was changed after the run started (it is not the one "
                             f"{CHECKPOINT_STATE} committed); restore it, or start a new run with --out")


def check_committed(folder: Path, record: dict | None, config_bytes: bytes) -> None:
    """Every file `record` names is the one it committed: config.toml (`check_config_committed`) and each
    file of its ``files`` by its SHA-256 (`read_checked`); RunFolderError naming the first that is not."""
    check_config_committed(folder, record, config_bytes)
    if record is None or "format" not in record:
        return
    for name, digest in sorted(record["files"].items()):
        read_checked(folder, name, digest)


def open_run(folder: Path, *, tries: int = 3) -> tuple[bytes, dict | None]:
    """How every reader of a run folder comes in: the folder checked to be a run it can read (no write access
    needed, nothing locked or written), and config.toml's bytes and the commit record, with every file the
    record names checked against its hash (`check_committed`). A record that moves on while the files are
    read (the run is running, or finishing) is read again; one that stays is a damaged folder."""
    check_run_folder(folder, write=False)
    for attempt in range(tries):
        record = read_record(folder)
        try:
            config_bytes = (folder / CONFIG).read_bytes()
        except OSError as e:
            raise RunFolderError(f"{folder}: {CONFIG} unreadable ({e.strerror})") from None
        try:
            check_committed(folder, record, config_bytes)
            return config_bytes, record
        except RunFolderError:
            if attempt == tries - 1 or read_record(folder) == record:
                raise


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
    """Within this block SIGINT and SIGTERM raise `Interrupted` (in the main thread only; else no change). A
    signal whose exception the code inside swallowed is raised again as the block ends: a stop is never lost.

    The commit protocol makes every point of a run a safe one to stop at, so
    the exception may come anywhere: what it abandons is uncommitted.
    """
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    received = []

    def handler(signum, frame):
        received.append(signum)
        raise Interrupted(signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if received:  # raised inside code that swallowed it (a library's ``except BaseException``): still a stop
        raise Interrupted(received[0])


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
