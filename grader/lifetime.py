"""A run's processes live and die with it, and Ctrl-C or SIGTERM stops it cleanly.

* Every process a run starts (its grading workers, each ``nbgrader`` command,
  and through them the student processes) gets the kernel's parent-death
  signal (``PR_SET_PDEATHSIG`` = SIGKILL). However the run ends (Ctrl-C,
  ``kill -9``, a scheduler's time limit, a closed SSH session, a container
  stop), nothing it started goes on running. A child whose parent is already
  gone when it starts exits at once.
* Those processes ignore SIGINT. A Ctrl-C at the terminal reaches the whole
  foreground process group, and only the run decides what happens: it stops
  its workers, says how far it got and exits.
* :func:`interruptible` turns SIGINT, SIGTERM and SIGHUP into
  :class:`Interrupted` in the main thread. The first signal starts the
  clean-up, and further ones are ignored until it is done.

Linux has the parent-death signal. Elsewhere a thread in each child polls its
parent instead (:data:`PARENT_POLL_SECONDS`).
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor

PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_POLL_SECONDS = 1.0  # [s] how often a child checks its parent where there is no parent-death signal
INTERRUPTED_EXIT_CODE = 130  # what a shell reports for a program stopped by Ctrl-C (128 + SIGINT)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


class Interrupted(BaseException):
    """The run was told to stop (Ctrl-C, SIGTERM, SIGHUP). A BaseException, so no ``except Exception`` swallows it.

    Whoever knows how far the run got fills in ``done``, ``total`` and ``phase``.
    """

    def __init__(self, signal_number: int):
        super().__init__(signal_number)
        self.signal_number = signal_number
        self.done: int | None = None
        self.total: int | None = None
        self.phase: str | None = None

    def message(self) -> str:
        """One line for the instructor: how far the run got and what to do next."""
        if self.total is None:
            return "interrupted: run the same command again to resume"
        where = f" in the {self.phase} phase" if self.phase and self.phase != "grading" else ""
        return f"interrupted after {self.done} of {self.total} submissions{where}: run the same command again to resume"


def die_with_parent(parent_pid: int) -> None:
    """In a child: be killed (SIGKILL) when ``parent_pid`` dies, and exit now if it already has."""
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    else:  # pragma: no cover - no parent-death signal outside Linux
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the signal was armed
        os._exit(1)


def _watch_parent(parent_pid: int) -> None:  # pragma: no cover - Linux uses the parent-death signal
    while os.getppid() == parent_pid:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)


def child_setup():
    """A ``preexec_fn`` for ``subprocess``: the child dies with this process and ignores the terminal's Ctrl-C.

    Built in the parent, so that the forked child runs no import and takes no lock before ``exec``.
    """
    parent_pid = os.getpid()

    def setup():
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        die_with_parent(parent_pid)

    return setup


def _start_worker(parent_pid: int, initializer=None, initargs: tuple = ()) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent_pid)
    if initializer is not None:
        initializer(*initargs)


def worker_pool(jobs: int, initializer=None, initargs: tuple = ()) -> ProcessPoolExecutor:
    """A pool of ``jobs`` worker processes that die with this process (see the module's docstring).

    They are started with ``spawn``: they inherit none of this process's open
    files (the course lock among them) and no thread state. Every worker is
    started by the thread that submits the tasks; a parent-death signal
    follows that thread, so use the pool from one thread and stop it there.
    ``initializer(*initargs)`` (picklable) runs in each worker once it is
    bound to this process (e.g. to load something every task of it uses).
    """
    return ProcessPoolExecutor(
        max_workers=jobs,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(os.getpid(), initializer, initargs),
    )


def stop_pool(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's workers now (their student processes go with them) and drop the tasks not yet done."""
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError, AttributeError):
            process.kill()
    pool.shutdown(wait=True, cancel_futures=True)


@contextlib.contextmanager
def interruptible():
    """SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted` in the main thread while inside (elsewhere: no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signal_number, frame):
        for number in STOP_SIGNALS:  # the clean-up that follows is not itself interrupted
            signal.signal(number, signal.SIG_IGN)
        raise Interrupted(signal_number)

    previous = {number: signal.signal(number, stop) for number in STOP_SIGNALS}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
