"""nbgrader's gradebook, one submission at a time: ``nbgrader autograde`` and the repairs it needs.

nbgrader fails a whole submission at its first unreadable notebook; here such
a submission is autograded one readable notebook at a time, and every
notebook nbgrader did not autograde scores 0 in the gradebook, so that no
student's row is lost.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import sqlalchemy.exc

from forcelab import export
from grader import gradebook_lock, storage
from grader.coursedir import GRADEBOOK_WAIT, gradebook_url, nbgrader_on_gradebook, open_gradebook


def autograde_student(
    course_root: Path, assignment: str, student: str, gradebook_wait: float = GRADEBOOK_WAIT, log=print, runner=None
) -> tuple[str | None, str | None]:
    """``nbgrader autograde`` of one student into the gradebook: (why it failed or None, a note or None).

    nbgrader fails the whole submission at its first unreadable notebook (a
    corrupt save), keeping the grades of the notebooks before it and dropping
    the rest. Such a submission is autograded one readable notebook at a time
    instead, and the unreadable notebooks score 0, as a notebook never
    submitted does. The same one-at-a-time run names the notebook when
    nbgrader fails for another reason. ``runner``: nbgrader's API in this
    process (:class:`grader.nbgrader_phases.InProcess`) instead of a command.
    """
    course_root = Path(course_root)
    submitted = sorted((course_root / "submitted" / student / assignment).glob("*.ipynb"))
    notebooks = [path for path in submitted if (course_root / "source" / assignment / path.name).exists()]
    readable = [path for path in notebooks if _readable(path)]
    if notebooks and readable == notebooks:
        completed = nbgrader_on_gradebook(
            course_root, gradebook_wait, log, "autograde", assignment, f"--student={student}", "--force", runner=runner
        )
        if completed.returncode == 0:
            return None, None
    shutil.rmtree(course_root / "autograded" / student / assignment, ignore_errors=True)  # no stale notebooks
    failures = []
    for path in readable:
        completed = nbgrader_on_gradebook(
            course_root,
            gradebook_wait,
            log,
            "autograde",
            assignment,
            f"--student={student}",
            f"--notebook={path.stem}",
            "--force",
            runner=runner,
        )
        if completed.returncode != 0:  # the other notebooks are still graded; this one scores 0 (retried next run)
            failures.append(f"nbgrader autograde failed on {path.name}: {_last_error(completed.stderr)}")
    try:
        gradebook_lock.retry_while_locked(
            lambda: _zero_missing_notebooks(course_root, assignment, student),
            gradebook_url(course_root),
            gradebook_wait,
            log,
        )
    except sqlalchemy.exc.OperationalError as error:
        if storage.is_full(error):
            raise storage.StorageFull(course_root, "the gradebook") from None
        raise
    if failures:
        return "; ".join(failures), None
    unreadable = [path.name for path in notebooks if path not in readable]
    if unreadable:
        return None, f"{', '.join(unreadable)}: not a readable notebook (scored 0); the other notebooks were graded"
    return None, None


def _readable(path: Path) -> bool:
    try:
        export.read_notebook(path)
    except export.NotebookError:
        return False
    return True


def _last_error(stderr: str) -> str:
    """The exception line of nbgrader's log (its last line only says to read the traceback)."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if not line.startswith("[")]
    return (errors or lines or ["(no output)"])[-1]


def _zero_missing_notebooks(course_root: Path, assignment: str, student: str) -> None:
    """Score 0 (as nbgrader does for a notebook never submitted) every notebook nbgrader has not autograded.

    Also puts the student's submission into the gradebook when none of their
    notebooks could be read, so that the export still has their row.
    """
    autograded = Path(course_root) / "autograded" / student / assignment
    timestamp = Path(course_root) / "submitted" / student / assignment / "timestamp.txt"
    when = {"timestamp": timestamp.read_text().strip()} if timestamp.is_file() else {}
    with open_gradebook(course_root) as gradebook, warnings.catch_warnings():
        # nbgrader's add_submission trips SQLAlchemy's "not in session" warnings; the rows are made all the same
        warnings.simplefilter("ignore", sqlalchemy.exc.SAWarning)
        gradebook.update_or_create_student(student)
        submission = gradebook.update_or_create_submission(assignment, student, **when)
        for notebook in submission.notebooks:
            if (autograded / f"{notebook.name}.ipynb").exists():
                continue
            for grade in notebook.grades:
                grade.auto_score = 0.0
                grade.needs_manual_grade = False
        gradebook.db.commit()
