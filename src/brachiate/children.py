"""Child processes that end with their parent, however the parent ends.

A helper process (the numba cache's cold-start compiler, the report's figure
worker) that outlives its parent works on for nobody, or sleeps for good
holding its memory. `die_with_parent` asks Linux for the parent-death signal
(``prctl(PR_SET_PDEATHSIG, SIGKILL)``), which the kernel delivers whatever the
child is doing, even while it holds the GIL or hangs inside a library's
start-up; elsewhere a daemon thread watches the parent's pid. Generic: it
imports nothing of brachiate.
"""

from __future__ import annotations

import ctypes
import os
import signal
import threading
import time

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent: int) -> None:
    """End this process when its parent `parent` ends (SIGKILL too); nothing for a `parent` <= 0."""
    if parent <= 0:
        return
    try:
        if ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0:
            if os.getppid() != parent:  # it died before the signal was asked for
                os._exit(1)
            return
    except (OSError, AttributeError):  # not Linux: watch instead
        pass

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.1)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()
