"""The resource limits a process of brachiate runs under: its address space (``ulimit -v``), its memory and
its open files (``ulimit -n``).

It imports nothing but the standard library: importing it runs `cap_blas_threads`, which must come before
NumPy is loaded (`brachiate/__init__.py` imports it first).

OpenBLAS, NumPy's and SciPy's linear algebra, reserves a buffer for each of its threads (one per core) when
it is loaded. Under an address-space limit those reservations fail, and OpenBLAS retries them forever
(OpenMathLib/OpenBLAS#5289): ``import scipy`` never returns, and SIGTERM is not heard. brachiate's linear
algebra is on matrices of a few dozen rows, so under a finite limit OpenBLAS gets one thread, unless the
user set its thread count. numba's compiler (LLVM) then still needs `min_address_space` to compile and load
the kernels; below it, a command is refused in one line (`check_address_space`) rather than aborted by
"LLVM ERROR: out of memory".
"""

from __future__ import annotations

import os
import resource

#: The variables that set OpenBLAS's thread count; if the user set one, it is left alone.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "GOTO_NUM_THREADS")
#: The address space a command needs beside its data: the interpreter, NumPy, pyarrow, pymoo, numba and
#: LLVM compiling and loading the kernels (a small evolve ran in 700 MB on two cores, not in 600 MB), and
#: the stack each further thread of numba reserves.
BASE_ADDRESS_SPACE = 800 * 2**20
PER_THREAD_ADDRESS_SPACE = 16 * 2**20


class ResourceLimitError(Exception):
    """A resource limit this process runs under is too tight for what it was asked to do."""


def address_space_limit() -> int | None:
    """The soft limit of this process's address space (RLIMIT_AS) in bytes; None if there is none."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    return None if soft == resource.RLIM_INFINITY else soft


def cap_blas_threads() -> None:
    """Under a finite address-space limit, one OpenBLAS thread (before NumPy is loaded), unless the user set
    a thread count: see the module docstring."""
    if address_space_limit() is not None and not any(v in os.environ for v in BLAS_THREAD_VARIABLES):
        os.environ["OPENBLAS_NUM_THREADS"] = "1"


def min_address_space() -> int:
    """The least address space (bytes) a command of brachiate needs on this machine, data aside."""
    return BASE_ADDRESS_SPACE + PER_THREAD_ADDRESS_SPACE * max(0, (os.cpu_count() or 1) - 1)


def check_address_space() -> None:
    """ResourceLimitError if the address-space limit is below `min_address_space`."""
    limit = address_space_limit()
    need = min_address_space()
    if limit is not None and limit < need:
        raise ResourceLimitError(f"the address-space limit (ulimit -v) is {limit // 1024:,} KiB; brachiate needs "
                                 f"at least {-(-need // 1024):,} KiB on this machine ({os.cpu_count()} cores): "
                                 f"raise it (ulimit -v {-(-need // 1024)}) or lift it")


def in_use() -> int:
    """The address space (bytes) this process has mapped now (Linux's /proc/self/statm; 0 elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def memory_total() -> int | None:
    """The machine's memory and swap together, in bytes (Linux's /proc/meminfo; None elsewhere)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            fields = {line.split(":")[0]: int(line.split()[1]) * 1024 for line in f if line.split()[1:2]}
    except (OSError, ValueError, IndexError):
        return None
    return fields.get("MemTotal", 0) + fields.get("SwapTotal", 0) or None


def check_memory(*, needed: int, what: str) -> None:
    """ResourceLimitError if `needed` more bytes (the estimate of `what`) exceed what is left under the
    address-space limit, or the machine's memory and swap."""
    limit = address_space_limit()
    if limit is not None and in_use() + needed > limit:
        raise ResourceLimitError(f"{what} needs about {_gib(needed)} of memory; the address-space limit "
                                 f"(ulimit -v {limit // 1024}) leaves {_gib(max(0, limit - in_use()))}")
    total = memory_total()
    if total is not None and needed > total:
        raise ResourceLimitError(f"{what} needs about {_gib(needed)} of memory; this machine has "
                                 f"{_gib(total)} with its swap")


def _gib(n: int) -> str:
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.0f} MiB"


cap_blas_threads()


def open_file_limit() -> int | None:
    """This process's soft open-file limit (``ulimit -n``); None if it is unlimited."""
    soft, _ = resource.getrlimit(resource.RLIMIT_NOFILE)
    return None if soft == resource.RLIM_INFINITY else soft


def raise_open_file_limit(needed: int) -> int | None:
    """Raise the soft open-file limit to `needed` where the hard limit allows it; the soft limit then (None:
    unlimited), which the caller compares with what it needs."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft != resource.RLIM_INFINITY and soft < needed and (hard == resource.RLIM_INFINITY or hard >= needed):
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (needed, hard))
        except (ValueError, OSError):
            pass
    return open_file_limit()
