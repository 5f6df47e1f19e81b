"""Worker processes that die with the process that started them.

A SIGKILL of ``cadgen`` runs no cleanup code, so its workers must be told by
the kernel: on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` makes a child get
SIGKILL the moment its parent dies. Elsewhere this is a no-op (the pool's own
shutdown still runs on every ordinary exit, including SIGTERM and Ctrl-C).
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys

_PR_SET_PDEATHSIG = 1


def die_with_parent(parent_pid: int | None = None) -> None:
    """Ask the kernel to SIGKILL this process when its parent dies.

    Args:
        parent_pid: The parent's pid as the parent saw it; if the parent is
            already gone when this runs (a race at start-up), exit at once.
    """
    if not sys.platform.startswith("linux"):
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        return
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)
