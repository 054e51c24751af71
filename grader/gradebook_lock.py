"""A gradebook that another program holds locked: wait for it with a message, then give up with one.

An SQLite gradebook is one file. While another program holds it in a write
transaction (a formgrader saving a manual grade, another nbgrader command, a
database browser left open), nbgrader's own wait (SQLite's 5 s busy timeout)
runs out and its command fails with "database is locked". :func:`wait_until_free`
checks the file before each step that uses the gradebook. It says that it
waits, waits up to the run's limit, and then raises :class:`GradebookLocked`.
Nothing is lost: the grade records are kept, and a student's gradebook step
counts as done only once it has completed. Other databases (PostgreSQL) wait
for their own locks, so nothing is checked for them.
"""

from __future__ import annotations

import sqlite3
import time
from collections.abc import Callable
from pathlib import Path

import sqlalchemy.engine
import sqlalchemy.exc

POLL_SECONDS = 0.5  # [s] how often a waiting run looks at the gradebook again
LOCKED_MESSAGES = ("database is locked", "database table is locked")


class GradebookLocked(RuntimeError):
    """The gradebook stayed locked by another program for the whole wait."""

    def __init__(self, url: str, seconds: float):
        self.url, self.seconds = url, seconds
        super().__init__(
            f"the gradebook {sqlite_path(url) or url} stayed locked by another program for {seconds:g} s: close the "
            "program that holds it (a formgrader, another nbgrader command, a database browser), then run the same "
            "command again (nothing was lost: the grade records are kept, and the students already in the "
            "gradebook are not done again)"
        )

    def __reduce__(self):
        return (GradebookLocked, (self.url, self.seconds))


def sqlite_path(url: str) -> Path | None:
    """The file of an SQLite gradebook URL; None for another database (or an in-memory one)."""
    parsed = sqlalchemy.engine.make_url(url)
    if not parsed.drivername.startswith("sqlite") or not parsed.database or parsed.database == ":memory:":
        return None
    return Path(parsed.database)


def is_locked(error: BaseException | str) -> bool:
    """Is this error (or an nbgrader command's error output) SQLite's "database is locked"?"""
    return any(text in str(error) for text in LOCKED_MESSAGES)


def _free(path: Path) -> bool:
    """Could this process start writing to the SQLite file now? (Takes and releases the write lock.)"""
    try:
        connection = sqlite3.connect(path, timeout=0.0, isolation_level=None)
    except sqlite3.Error:
        return True  # not openable at all: the nbgrader command will say why
    try:
        connection.execute("BEGIN IMMEDIATE")
        connection.execute("ROLLBACK")
        return True
    except sqlite3.OperationalError as error:
        if is_locked(error):
            return False
        return True
    finally:
        connection.close()


def wait_until_free(
    url: str, seconds: float, log: Callable[[str], None] = print, *, deadline: float | None = None
) -> None:
    """Return once the gradebook at ``url`` can be written; after ``seconds`` [s] locked, :class:`GradebookLocked`.

    ``deadline``: the :func:`time.monotonic` time at which a wait that started
    earlier (a retried step) ends; the message still quotes the whole wait, ``seconds``.
    """
    path = sqlite_path(url)
    if path is None or not path.exists() or _free(path):
        return
    left = seconds if deadline is None else max(0.0, deadline - time.monotonic())  # [s]
    deadline = time.monotonic() + left
    log(
        f"the gradebook {path} is locked by another program (a formgrader, another nbgrader command, a database "
        f"browser?): waiting up to {left:.3g} s for it"
    )
    while time.monotonic() < deadline:
        time.sleep(min(POLL_SECONDS, max(0.0, deadline - time.monotonic())))
        if _free(path):
            log("the gradebook is free again: going on")
            return
    raise GradebookLocked(url, seconds)


def retry_while_locked(step: Callable[[], object], url: str, seconds: float, log: Callable[[str], None] = print):
    """Run ``step`` (which writes the gradebook in this process); while it fails on the lock, wait and retry."""
    deadline = time.monotonic() + seconds
    while True:
        wait_until_free(url, seconds, log, deadline=deadline)
        try:
            return step()
        except sqlalchemy.exc.OperationalError as error:
            if not is_locked(error):
                raise
            if time.monotonic() >= deadline:
                raise GradebookLocked(url, seconds) from None
