"""nbgrader's commands through its Python API, in a long-lived process: no new Python per student.

``forcelab autograde`` runs ``nbgrader autograde`` once per student, then
``generate_feedback`` and ``export``; each command is a new process whose
start-up (~3 s) is most of its cost. :class:`InProcess` answers the same
commands (the same arguments, a ``CompletedProcess``-like result with the
log and any traceback as ``stderr``) with nbgrader's own classes and the
course's ``nbgrader_config.py``, loaded once: ``NbGraderAPI``'s ``Autograde``
and ``GenerateFeedback`` converters and the ``CsvExportPlugin``. So the
callers keep their handling of a failed or locked command
(:func:`grader.coursedir.nbgrader_on_gradebook`) and the gradebook rows,
autograded notebooks, feedback pages and ``grades.csv`` are those of the
command line (``tests/test_grading_at_scale.py`` compares them).

:class:`FeedbackPool` renders the class's feedback pages in ``jobs`` such
processes at once; they die with the run (:mod:`grader.lifetime`).
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import signal
import sys
import traceback
from collections.abc import Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from grader import lifetime
from grader.layout import CONFIG_FILE


@dataclasses.dataclass
class Completed:
    """What :func:`grader.coursedir.nbgrader` returns, for a command answered in this process."""

    args: tuple
    returncode: int
    stdout: str = ""
    stderr: str = ""


@contextlib.contextmanager
def _attributes(target, **values):
    saved = {name: getattr(target, name) for name in values}
    for name, value in values.items():
        setattr(target, name, value)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(target, name, value)


class InProcess:
    """nbgrader's API on one course, loaded once; :meth:`run` takes the command line's arguments."""

    def __init__(self, course_root: Path):
        from nbgrader.apps import NbGraderAPI
        from nbgrader.coursedir import CourseDirectory
        from traitlets.config.loader import PyFileConfigLoader

        bin_dir = str(Path(sys.executable).parent)  # nbgrader calls the `alembic` program of its environment
        if bin_dir not in os.environ.get("PATH", "").split(os.pathsep):
            os.environ["PATH"] = bin_dir + os.pathsep + os.environ.get("PATH", "")
        self.course_root = Path(course_root).resolve()
        # NbGraderAPI does not read nbgrader_config.py by itself; the preprocessors' own CourseDirectory
        # (GradeWithForceLab's) takes its root from the config, as the command line takes it from its cwd
        self.config = PyFileConfigLoader(CONFIG_FILE, path=str(self.course_root)).load_config()
        self.config.CourseDirectory.root = str(self.course_root)
        self.coursedir = CourseDirectory(config=self.config, root=str(self.course_root))
        self.api = NbGraderAPI(self.coursedir, config=self.config)

    def run(self, *arguments: str) -> Completed:
        """``nbgrader autograde A --student=S [--notebook=N] --force``, ``generate_feedback A [--student=S]
        --force`` or ``export [--to=FILE]``, answered here."""
        command, rest = arguments[0], arguments[1:]
        options = dict(a[2:].split("=", 1) for a in rest if a.startswith("--") and "=" in a)
        positional = [a for a in rest if not a.startswith("--")]
        try:
            if command == "autograde":
                with _attributes(self.coursedir, notebook_id=options.get("notebook", "*")):
                    outcome = self.api.autograde(positional[0], options["student"], force=True, create=True)
            elif command == "generate_feedback":
                outcome = self.api.generate_feedback(positional[0], options.get("student"), force=True)
            elif command == "export":
                outcome = self._export(options.get("to", str(self.course_root / "grades.csv")))
            else:
                raise ValueError(f"nbgrader {command} is not answered in process")
        except Exception:  # noqa: BLE001 - reported as a failed command, as the command line would
            return Completed(arguments, 1, "", traceback.format_exc())
        text = (outcome.get("log") or "") + (outcome.get("error") or "")
        return Completed(arguments, 0 if outcome["success"] else 1, "", text)

    def _export(self, destination: str) -> dict:
        from nbgrader.api import Gradebook
        from nbgrader.plugins import CsvExportPlugin

        plugin = CsvExportPlugin(config=self.config)
        plugin.to = destination
        with Gradebook(self.coursedir.db_url, self.coursedir.course_id) as gradebook:
            plugin.export(gradebook)
        return {"success": True}


# -- feedback in parallel -------------------------------------------------------------------------------------

_worker: dict = {}


def _start_feedback_worker(parent_pid: int, course_root: str, gradebook_wait: float) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    lifetime.die_with_parent(parent_pid)
    _worker.update(nbgrader=InProcess(Path(course_root)), course_root=Path(course_root), wait=gradebook_wait)


def _feedback_one(assignment: str, student: str) -> tuple[str, int]:
    from grader.coursedir import nbgrader_on_gradebook

    completed = nbgrader_on_gradebook(
        _worker["course_root"],
        _worker["wait"],
        lambda _: None,
        "generate_feedback",
        assignment,
        f"--student={student}",
        "--force",
        runner=_worker["nbgrader"],
    )
    return student, completed.returncode


def generate_feedback(
    course_root: Path, assignment: str, students: Iterable[str], jobs: int, gradebook_wait: float
) -> dict[str, int]:
    """``nbgrader generate_feedback --force`` of ``students`` in ``jobs`` processes at once; {student: return code}.

    A student nbgrader never autograded gets no page, as on the command line.
    """
    students = [s for s in students if (Path(course_root) / "autograded" / s / assignment).is_dir()]
    if not students:
        return {}
    pool = ProcessPoolExecutor(
        max_workers=max(1, min(jobs, len(students))),
        mp_context=multiprocessing.get_context("spawn"),  # no inherited files (the course lock), no threads
        initializer=_start_feedback_worker,
        initargs=(os.getpid(), str(course_root), gradebook_wait),
    )
    try:
        done = dict(pool.map(_feedback_one, [assignment] * len(students), students))
    except BaseException:
        lifetime.stop_pool(pool)  # an interrupt or a locked gradebook: stop now
        raise
    pool.shutdown()
    return done
