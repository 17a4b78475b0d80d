"""`brachiate` commands of the tests run in a forked copy of the test process, which has imported the package.

Most of the suite's commands are ``subprocess.run([cli, ...])``: the installed ``brachiate`` command in a new
process. Each such process used to pay Python's start-up, the imports of numba, pyarrow and the package and
the load of the compiled kernels from numba's cache (about 1.3 s of CPU), hundreds of times over. Here the
process is forked from the test's own, in which all of that is done, and the child calls the command's entry
point (`brachiate.cli.main`, what the installed script calls) with the call's arguments, working directory,
environment and standard streams. It is a separate process like the real one: its own pid, exit status,
files, children and signals; what it shares is what a fresh start would have built the same way.

A call runs as it is written (a real ``exec``) where forking could differ from it:

- the environment differs from this process's in a variable read when a module is imported (``NUMBA_*``,
  ``PYTHON*``, ``OMP_*``, BLAS thread counts, ``MPL*``, ``LD_*``), or a variable is removed;
- the call gives ``shell``, ``preexec_fn``, ``executable``, ``pass_fds``, ``start_new_session`` or another
  argument this module does not handle;
- the test is marked ``real_cli``, or ``BRACHIATE_TEST_REAL_CLI=1`` is set (the whole suite then runs every
  command as written, for a check of the installed script itself).

``tests/test_forked_cli.py`` runs the same commands both ways and compares their status, output and files.
"""

from __future__ import annotations

import logging
import os
import select
import signal
import subprocess
import sys
import time
import traceback
import types
import warnings

#: Environment variables read when a module is imported: a call that changes one runs as written.
IMPORT_TIME = ("NUMBA_", "PYTHON", "OMP_", "OPENBLAS_", "MKL_", "BLIS_", "VECLIB_", "NUMEXPR_", "MPL", "LD_",
               "MALLOC_", "ARROW_")
#: Commands that start other Python processes whose logging or signals a fork would route differently (Dask's
#: cluster, a server, a report rewritten as a run goes): they run as written.
AS_WRITTEN = {"sweep", "explore", "watch", "--scheduler"}
#: What subprocess.run may be given here; any other keyword makes the call run as written.
HANDLED = {"capture_output", "text", "universal_newlines", "encoding", "errors", "cwd", "env", "input", "timeout",
           "check", "stdin", "stdout", "stderr"}
#: The longest a forked command may take where the call gives no timeout (the longest command of the suite takes
#: seconds; a fork is not the hang the test would be looking for).
HANG_S = 900.0
#: The warnings filters of a fresh interpreter (this module is imported before pytest's per-test filters).
_FRESH_FILTERS = list(warnings.filters)

_real_run = subprocess.run
_command: str | None = None  # the installed brachiate's path
_enabled = True


def install(command: str) -> None:
    """Route ``subprocess.run([command, ...])`` calls through `run` from now on, unless the environment says
    ``BRACHIATE_TEST_REAL_CLI=1``."""
    global _command
    if os.environ.get("BRACHIATE_TEST_REAL_CLI") == "1":
        return
    _command = command
    subprocess.run = _run


def uninstall() -> None:
    subprocess.run = _real_run


def enabled(on: bool) -> None:
    """Switch forking on or off (the ``real_cli`` marker switches it off for one test)."""
    global _enabled
    _enabled = on


def _forkable(args, kwargs) -> bool:
    if not (_enabled and _command is not None and isinstance(args, (list, tuple)) and args
            and str(args[0]) == _command and set(kwargs) <= HANDLED) or AS_WRITTEN & set(map(str, args)):
        return False
    env = kwargs.get("env")
    if env is not None:
        for key in set(env) | set(os.environ):
            if env.get(key) != os.environ.get(key) and (key.startswith(IMPORT_TIME) or key not in env):
                return False
    for stream in ("stdin", "stdout", "stderr"):
        given = kwargs.get(stream)
        if given not in (None, subprocess.PIPE, subprocess.DEVNULL) and not hasattr(given, "fileno"):
            return False
    if kwargs.get("stderr") == subprocess.STDOUT:
        return False
    return True


def _run(args, *pos, **kwargs):
    if pos or not _forkable(args, kwargs):
        return _real_run(args, *pos, **kwargs)
    _warm()
    if kwargs.get("timeout") is None:  # a child that inherited a lock held by another thread would wait forever:
        kwargs["timeout"] = HANG_S    # a failure with a name, not a suite that never ends
    return run(list(map(str, args)), **kwargs)


_warmed = False


def _warm() -> None:
    """Import the command and load its kernels here, once, so that no child pays for them."""
    global _warmed
    if _warmed:
        return
    _warmed = True
    import numpy as np

    import brachiate
    import brachiate.cli  # noqa: F401 - what each child would import

    g = [0.5] + [0.0] * 24
    brachiate.simulate(g)
    brachiate.evaluate(np.array([g, g]))


def _target(given, capture: bool, mode: str):
    """The file descriptor a child's stream goes to, and the parent's end of its pipe (or None)."""
    if capture or given == subprocess.PIPE:
        r, w = os.pipe()
        return (w, r) if mode == "w" else (r, w)
    if given == subprocess.DEVNULL:
        return os.open(os.devnull, os.O_RDWR), None
    if given is None:
        return None, None
    return given.fileno(), None


def run(args: list[str], *, capture_output=False, text=None, universal_newlines=None, encoding=None, errors=None,
        cwd=None, env=None, input=None, timeout=None, check=False, stdin=None, stdout=None, stderr=None):
    """`subprocess.run` of the brachiate command `args`, in a child forked from this process."""
    text = bool(text or universal_newlines or encoding or errors)
    if input is not None:
        stdin = subprocess.PIPE
    child_in, parent_in = _target(stdin, False, "r")
    child_out, parent_out = _target(stdout, capture_output, "w")
    child_err, parent_err = _target(stderr, capture_output, "w")
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        _child(args, cwd, env, child_in, child_out, child_err, [p for p in (parent_in, parent_out, parent_err) if p])
    for fd, parent in ((child_in, parent_in), (child_out, parent_out), (child_err, parent_err)):
        if parent is not None or (fd is not None and fd not in (0, 1, 2) and _opened_here(fd, stdin, stdout, stderr)):
            os.close(fd)
    out, err, status = _communicate(pid, parent_in, parent_out, parent_err, input, encoding, timeout, args)
    code = os.waitstatus_to_exitcode(status)
    if text:
        out = None if out is None else _decode(out, encoding, errors)
        err = None if err is None else _decode(err, encoding, errors)
    done = subprocess.CompletedProcess(args, code, out, err)
    if check:
        done.check_returncode()
    return done


def _opened_here(fd, *given) -> bool:
    """Whether `fd` was opened by `_target` (devnull), not given by the caller."""
    return not any(hasattr(g, "fileno") and g.fileno() == fd for g in given)


def _decode(data: bytes, encoding, errors) -> str:
    text = data.decode(encoding or "utf-8", errors or "strict")
    return text.replace("\r\n", "\n").replace("\r", "\n")  # universal newlines, as subprocess gives


def _communicate(pid, fd_in, fd_out, fd_err, input, encoding, timeout, args):
    """Write `input`, read both streams to their end and wait for the child: (stdout, stderr, wait status)."""
    if fd_in is not None:
        if input is not None:
            data = input.encode(encoding or "utf-8") if isinstance(input, str) else input
            try:
                os.write(fd_in, data)  # small inputs (a genome); a large one would need the loop below
            except BrokenPipeError:
                pass
        os.close(fd_in)
    chunks = {fd: [] for fd in (fd_out, fd_err) if fd is not None}
    open_fds = set(chunks)
    deadline = None if timeout is None else time.monotonic() + timeout

    def expired():
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        for fd in open_fds:
            os.close(fd)
        raise subprocess.TimeoutExpired(args, timeout)

    while open_fds:
        wait = None if deadline is None else max(0.0, deadline - time.monotonic())
        ready, _, _ = select.select(list(open_fds), [], [], wait)
        if not ready:
            expired()
        for fd in ready:
            data = os.read(fd, 1 << 16)
            if data:
                chunks[fd].append(data)
            else:
                open_fds.discard(fd)
                os.close(fd)
    while True:  # the streams closed (or were never ours); the process may still be ending
        done, status = os.waitpid(pid, 0 if deadline is None else os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            expired()
        time.sleep(0.002)
    return (b"".join(chunks[fd_out]) if fd_out is not None else None,
            b"".join(chunks[fd_err]) if fd_err is not None else None, status)


def _child(args, cwd, env, fd_in, fd_out, fd_err, parent_ends) -> None:
    code = 1
    try:
        for fd in parent_ends:
            os.close(fd)
        for fd, target in ((fd_in, 0), (fd_out, 1), (fd_err, 2)):
            if fd is not None:
                os.dup2(fd, target)
        if cwd is not None:
            os.chdir(cwd)
        if env is not None:
            os.environ.clear()
            os.environ.update(env)
        # the streams as a fresh interpreter opens them on fds 0-2 (pytest had replaced this process's)
        sys.stdin = open(0, encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stdout = open(1, "w", encoding="utf-8", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", buffering=1, closefd=False)  # noqa: SIM115
        sys.argv = [args[0], *args[1:]]
        main_module = types.ModuleType("__main__")  # as the installed script is: no spec (click names it by argv)
        main_module.__file__, main_module.__spec__ = args[0], None
        sys.modules["__main__"] = main_module
        warnings.filters[:] = _FRESH_FILTERS
        warnings._filters_mutated()  # forget which warnings this process has shown once already
        from brachiate import runs

        runs.reset_file_ops()  # a fresh process counts its file operations (the crash points) from zero
        root = logging.getLogger()
        for handler in list(root.handlers):
            root.removeHandler(handler)
        root.setLevel(logging.WARNING)
        for name in ("SIGINT",):
            signal.signal(getattr(signal, name), signal.default_int_handler)
        for name in ("SIGTERM", "SIGHUP", "SIGQUIT", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGCHLD"):
            signal.signal(getattr(signal, name), signal.SIG_DFL)
        from brachiate.cli import main

        try:
            main()
            code = 0
        except SystemExit as e:
            if e.code is None:
                code = 0
            elif isinstance(e.code, int):
                code = e.code
            else:
                print(e.code, file=sys.stderr)
                code = 1
        except KeyboardInterrupt:  # as Python ends on one: the traceback, then killed by SIGINT
            traceback.print_exc()
            sys.stderr.flush()
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            os.kill(os.getpid(), signal.SIGINT)
    except BaseException:  # noqa: BLE001 - as Python reports an uncaught exception
        traceback.print_exc()
        code = 1
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException:  # noqa: BLE001, S110 - a closed pipe: nothing more to say
                pass
        os._exit(code & 0xFF)
