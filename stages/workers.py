"""Worker processes that never outlive the command that started them.

A pool's workers block on a pipe that their siblings also hold open, so when the parent is
killed (SIGKILL, the OOM killer) they would wait for work for ever. Every pool the stages start
runs :func:`pool_initializer` in its workers: on Linux the kernel sends the worker SIGKILL when
its parent dies (``prctl(PR_SET_PDEATHSIG)``), and everywhere a daemon thread polls the parent
and exits the worker once it is gone.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

PR_SET_PDEATHSIG = 1  # linux/prctl.h
POLL_S = 0.5


def _parent_alive(parent_pid: int, direct: bool) -> bool:
    if direct:  # our parent's death re-parents us: getppid() changes, and pid reuse cannot fool it
        return os.getppid() == parent_pid
    try:  # started through a fork server: the parent is not our direct parent
        os.kill(parent_pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def exit_with_parent(parent_pid: int, poll_s: float = POLL_S) -> None:
    """Make this process exit when process ``parent_pid`` dies."""
    direct = os.getppid() == parent_pid
    if direct and sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the polling thread below still covers it
    if not _parent_alive(parent_pid, direct):  # it died before the line above took effect
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if not _parent_alive(parent_pid, direct):
                os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def pool_initializer(parent_pid: int, initializer: Callable[..., Any] | str | None = None,
                     initargs: tuple | bytes = ()) -> None:
    """A pool worker's initializer: exit with the parent, then run the pool's own ``initializer``.

    ``initializer`` may be named (``"module:function"``) and ``initargs`` pickled (see :func:`deferred`):
    then they are imported only once the guard is on, so that a worker whose parent dies while it
    imports heavy modules (seconds, in a spawned process) exits too.
    """
    exit_with_parent(parent_pid)
    if isinstance(initializer, str):
        module, _, name = initializer.partition(":")
        initializer = getattr(importlib.import_module(module), name)
    if isinstance(initargs, bytes):
        initargs = pickle.loads(initargs)
    if initializer is not None:
        initializer(*initargs)


def deferred(fn: Callable[..., Any], *args: Any) -> tuple[int, str, bytes]:
    """``initargs`` for a pool whose initializer is :func:`pool_initializer` running ``fn(*args)``."""
    return os.getpid(), f"{fn.__module__}:{fn.__qualname__}", pickle.dumps(args)


def process_pool(workers: int, initializer: Callable[..., Any] | None = None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A ProcessPoolExecutor whose workers exit when this process dies."""
    return ProcessPoolExecutor(max_workers=workers, initializer=pool_initializer,
                               initargs=(os.getpid(), initializer, initargs))
