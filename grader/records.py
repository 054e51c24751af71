"""Grade records: one JSON file per graded submission, keyed by the submission's content.

A record holds the grade (the JSON of ``forcelab grade --json``) and the
feedback plots. ``forcelab autograde`` grades a class in parallel into
records first; nbgrader's autograde then reads them (``grader.nbgrader_plugin``),
so a submission is graded once however often nbgrader runs, and an
interrupted run resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import traceback
from pathlib import Path

from forcelab import manifest
from grader import feedback, grade, storage, submission
from grader.rubric import nothing_graded

RECORD_VERSION = 1


def submission_hash(path: Path) -> str:
    """sha256 of the submission's notebooks and code files (names and bytes)."""
    path = Path(path)
    digest = hashlib.sha256(f"forcelab-record-{RECORD_VERSION}".encode())
    files = [path] if path.is_file() else sorted(p for p in path.iterdir() if p.suffix in (".ipynb", ".py"))
    for file in files:
        digest.update(file.name.encode() + b"\0")
        try:
            digest.update(file.read_bytes())
        except OSError as error:
            digest.update(str(error).encode())
        digest.update(b"\0")
    return digest.hexdigest()


def unreadable(path: Path) -> str | None:
    """Why this machine cannot read the submission at ``path`` (permissions, I/O), or None if it can.

    Such a submission is not graded (a grade of 0 would blame the student for
    the grading machine's files); the run says so and the next run grades it.
    """
    path = Path(path)
    try:
        files = [path] if path.is_file() else [p for p in path.iterdir() if p.suffix in (".ipynb", ".py")]
        for file in files:
            if file.is_file():  # opened without blocking (a FIFO), nothing read
                os.close(os.open(file, os.O_RDONLY | os.O_NONBLOCK))
    except OSError as error:
        return f"cannot read {error.filename or path} ({error.strerror or error})"
    return None


def grade_record(path: Path, isolated: bool = True, limits=None) -> dict:
    """Grade the submission at ``path``; a record even when nothing could be graded (every point lost, with why)."""
    started = time.perf_counter()
    record = {"version": RECORD_VERSION, "hash": submission_hash(path), "path": str(path), "error": None}
    try:
        result = grade.grade(submission.load(path), isolated=isolated, limits=limits)
        record["plots"] = {name: feedback.criterion_plots(value) for name, value in result.criteria.items()}
        record["seconds"] = {name: round(value.seconds, 3) for name, value in result.criteria.items()}
    except submission.SubmissionError as error:
        result = nothing_graded(str(error), manifest.assignment_for(path).name)
        record["error"] = str(error)
        record["plots"] = {}
    except Exception as error:  # noqa: BLE001 - a grader bug must not lose the student's row; it is logged
        reason = "the grader failed on this submission; tell your instructor"
        result = nothing_graded(reason, manifest.assignment_for(path).name)
        record["error"] = "".join(traceback.format_exception(error))
        record["plots"] = {}
    record["grade"] = result.as_dict()
    record["seconds_total"] = round(time.perf_counter() - started, 3)
    return record


def records_dir(course_root: str | Path, assignment: str) -> Path:
    """Where a course keeps the grade records of an assignment (one JSON file per student)."""
    return Path(course_root) / ".forcelab" / "records" / assignment


def record_path(records_dir: Path, student: str) -> Path:
    return Path(records_dir) / f"{student}.json"


def load(records_dir: Path, student: str, path: Path | None = None) -> dict | None:
    """The student's record, if there is one (and it matches the submission at ``path``, when given)."""
    file = record_path(records_dir, student)
    try:
        record = json.loads(file.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None
    if record.get("version") != RECORD_VERSION:
        return None
    if path is not None and record.get("hash") != submission_hash(path):
        return None
    return record


def save(records_dir: Path, student: str, record: dict) -> Path:
    """Write atomically: an interrupted run leaves the old record or the new one, never half of one.

    A full disk raises :class:`grader.storage.StorageFull` naming ``records_dir``.
    """
    return storage.write_atomically(record_path(records_dir, student), json.dumps(record))


def load_or_grade(records_dir: Path, student: str, path: Path) -> dict:
    record = load(records_dir, student, path)
    if record is None:
        record = grade_record(path)
        save(records_dir, student, record)
    return record
