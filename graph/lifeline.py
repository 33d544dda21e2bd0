"""Worker processes that die with the process that started them, however it dies.

A render's pool workers (execute.py) and its local Dask cluster's workers (farm.py) are
children of the ``celtex`` process. If that process is killed (SIGKILL, the OOM killer, a
farm manager's kill), nothing tells a busy child to stop, and it lives on, holding memory,
along with multiprocessing's resource tracker (which exits once every worker holding its
pipe has). :func:`die_with_parent`, called first thing in a worker, arms two independent
guards:

- on Linux, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the kernel kills the worker the moment its
  parent goes, even while the worker is deep in C code holding the GIL (the signal follows
  the parent *thread* that started the worker, which, for both pools, lives as long as its
  workers: the thread submitting tasks, or the thread Dask starts each worker from);
- everywhere, a daemon thread that polls the parent pid every :data:`POLL_S` seconds and
  exits the process when the worker has been re-parented.

A worker is idempotent work on a write-once cache, so exiting at once loses nothing that a
render would have kept: its temporaries are debris for ``celtex cache gc``.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time

#: Seconds between two looks at the parent pid (a worker outlives its parent at most this).
POLL_S = 0.25
PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent: int) -> None:
    """Make this process exit as soon as ``parent`` (its parent process's pid) is gone."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # no prctl (an unusual libc): the poll below still holds
    if os.getppid() != parent:
        os._exit(1)  # it died before the guards were armed
    threading.Thread(target=_watch, args=(parent,), name="celtex lifeline", daemon=True).start()


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(POLL_S)
    os._exit(1)
