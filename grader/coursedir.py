"""An nbgrader course directory: checking it, running nbgrader in it, its gradebook and its submissions.

Shared by the instructor's jobs (:mod:`grader.release`, :mod:`grader.example_class`,
:mod:`grader.autograde`, :mod:`grader.gradebook`, :mod:`grader.exports`).
Importing it does not load nbgrader (only the gradebook functions do).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from grader import gradebook_lock, lifetime, storage
from grader.layout import CONFIG_FILE


class CourseError(RuntimeError):
    """The course directory cannot be used as it is (the message says how to fix it)."""


GRADEBOOK_WAIT = 60.0  # [s] how long a run waits for a gradebook that another program holds locked


def _environment() -> dict:
    """nbgrader calls the ``alembic`` program of its environment: put this Python's bin first on PATH."""
    environment = dict(os.environ)
    environment["PATH"] = str(Path(sys.executable).parent) + os.pathsep + environment.get("PATH", "")
    return environment


def check_course(course_root: Path) -> Path:
    course_root = Path(course_root).resolve()
    if not course_root.is_dir():
        raise CourseError(f"{course_root} is not a folder")
    if not (course_root / CONFIG_FILE).exists():
        raise CourseError(
            f"{course_root} has no {CONFIG_FILE}: it is not an nbgrader course directory "
            f"(copy notebooks/{CONFIG_FILE} from the ForceLab repository into it)"
        )
    return course_root


def nbgrader(course_root: Path, *arguments: str, check: bool = True, quiet: bool = True) -> subprocess.CompletedProcess:
    """Run an nbgrader command in the course directory (it dies with this process; a full disk raises)."""
    completed = subprocess.run(
        [sys.executable, "-m", "nbgrader", *arguments],
        cwd=course_root,
        env=_environment(),
        capture_output=True,
        text=True,
        preexec_fn=lifetime.child_setup(),
    )
    if completed.returncode != 0 and storage.is_full(completed.stderr):
        raise storage.StorageFull(course_root, f"nbgrader {arguments[0]}")
    if check and completed.returncode != 0:
        raise CourseError(f"nbgrader {' '.join(arguments)} failed:\n{completed.stderr[-3000:]}")
    return completed


def nbgrader_on_gradebook(
    course_root, gradebook_wait, log, *arguments, check=False, runner=None
) -> subprocess.CompletedProcess:
    """An nbgrader command that uses the gradebook: while another program holds it locked, wait, then retry.

    ``runner``: a :class:`grader.nbgrader_phases.InProcess` that answers the
    command through nbgrader's API in this process (no new Python process).
    """
    url = gradebook_url(course_root)
    deadline = time.monotonic() + gradebook_wait
    while True:
        gradebook_lock.wait_until_free(url, gradebook_wait, log, deadline=deadline)
        if runner is not None:
            completed = runner.run(*arguments)
            if completed.returncode != 0 and storage.is_full(completed.stderr):
                raise storage.StorageFull(course_root, f"nbgrader {arguments[0]}")
        else:
            completed = nbgrader(course_root, *arguments, check=False)
        if completed.returncode == 0 or not gradebook_lock.is_locked(completed.stderr):
            break
        if time.monotonic() >= deadline:
            raise gradebook_lock.GradebookLocked(url, gradebook_wait)
    if check and completed.returncode != 0:
        raise CourseError(f"nbgrader {' '.join(arguments)} failed:\n{completed.stderr[-3000:]}")
    return completed


def _course_directory(course_root: Path):
    from nbgrader.coursedir import CourseDirectory
    from traitlets.config.loader import PyFileConfigLoader

    course_root = check_course(course_root)
    config = PyFileConfigLoader(CONFIG_FILE, path=str(course_root)).load_config()
    return CourseDirectory(config=config, root=str(course_root))


def gradebook_url(course_root: Path) -> str:
    """The SQLAlchemy URL of the course's gradebook, as its ``nbgrader_config.py`` says."""
    return _course_directory(course_root).db_url


def open_gradebook(course_root: Path):
    """nbgrader's ``Gradebook`` of the course, where its ``nbgrader_config.py`` puts it (read here explicitly)."""
    from nbgrader.api import Gradebook

    coursedir = _course_directory(course_root)
    return Gradebook(coursedir.db_url, coursedir.course_id)


def submitted_students(course_root: Path, assignment: str) -> list[str]:
    submitted = Path(course_root) / "submitted"
    if not submitted.is_dir():
        return []
    return sorted(p.name for p in submitted.iterdir() if (p / assignment).is_dir())
