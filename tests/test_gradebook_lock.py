"""A locked SQLite gradebook: the wait says so, and giving up quotes the whole wait asked for.

A real SQLite file, held in a write transaction by another connection; no
grading runs, so this is quick. The closed-loop version (a class graded while
the gradebook is locked) is ``test_faults``.
"""

from __future__ import annotations

import sqlite3
import time

import pytest
import sqlalchemy.exc

from grader import gradebook_lock

WAIT = 1.0  # [s] the wait the run was asked for (--gradebook-wait)


@pytest.fixture
def locked_gradebook(tmp_path):
    path = tmp_path / "gradebook.db"
    holder = sqlite3.connect(path, isolation_level=None)
    holder.execute("CREATE TABLE t (x)")
    holder.execute("BEGIN EXCLUSIVE")
    yield f"sqlite:///{path}"
    holder.close()


def test_giving_up_on_a_locked_gradebook_quotes_the_wait_asked_for(locked_gradebook):
    said = []
    started = time.monotonic()
    with pytest.raises(gradebook_lock.GradebookLocked) as given_up:
        gradebook_lock.wait_until_free(locked_gradebook, WAIT, said.append)
    assert time.monotonic() - started >= WAIT
    assert f"stayed locked by another program for {WAIT:g} s" in str(given_up.value)
    assert "is locked by another program" in said[0] and f"waiting up to {WAIT:g} s" in said[0]


def test_a_step_retried_on_the_lock_still_quotes_the_whole_wait(locked_gradebook, monkeypatch):
    """The second wait of a retried step has less time left; the message still names the wait the run was given."""
    tries = []

    def step():
        tries.append(time.monotonic())
        raise sqlalchemy.exc.OperationalError("UPDATE", {}, sqlite3.OperationalError("database is locked"))

    # the lock is taken between the check and the step: the file looks free once
    free_once = iter([True])
    real_free = gradebook_lock._free
    monkeypatch.setattr(gradebook_lock, "_free", lambda path: next(free_once, None) or real_free(path))
    with pytest.raises(gradebook_lock.GradebookLocked) as given_up:
        gradebook_lock.retry_while_locked(step, locked_gradebook, WAIT, lambda line: None)
    assert len(tries) == 1
    assert f"stayed locked by another program for {WAIT:g} s" in str(given_up.value)
