"""Worker processes die with their parent, however the parent ends (SIGTERM, kill -9, a crash).

On Linux a worker asks the kernel for SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``);
elsewhere a daemon thread polls the parent's pid. `die_with_parent` is the initializer of every
process pool tracktrav starts, and `kill_forked_children_with_parent` arms it in every child
``fork``ed from this process (the pipeline's pool), which is what the CLI does at start-up.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time

_PR_SET_PDEATHSIG = 1
_hook_installed = False


def die_with_parent(parent_pid: int | None = None) -> None:
    """Arrange for this process to be killed when its parent exits (call it first in a worker)."""
    parent = os.getppid() if parent_pid is None else parent_pid
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            armed = libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent:  # the parent died before the request: nobody will kill us
        os._exit(1)
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="tracktrav-parent-watch").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _after_fork_in_child() -> None:
    die_with_parent()


def kill_forked_children_with_parent() -> None:
    """Make every process forked from now on (``multiprocessing`` fork pools) die with this one."""
    global _hook_installed
    if not _hook_installed and hasattr(os, "register_at_fork"):
        os.register_at_fork(after_in_child=_after_fork_in_child)
        _hook_installed = True


def terminate_on_sigterm() -> None:
    """Turn SIGTERM into `SystemExit` (status 143) in the main thread, so ``with`` blocks and
    ``finally`` clauses run: pools shut down, temporary files and lock files are removed."""
    if threading.current_thread() is not threading.main_thread():
        return

    def handler(signum, frame):
        import multiprocessing

        for child in multiprocessing.active_children():  # else a pool's shutdown waits for every task
            child.kill()
        raise SystemExit(128 + signum)

    signal.signal(signal.SIGTERM, handler)
