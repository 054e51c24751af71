"""nbgrader's commands through its Python API, in long-lived processes: no new Python per student.

``forcelab autograde`` ran ``nbgrader autograde`` once per student, then
``generate_feedback`` and ``export``; each command is a new process whose
start-up (~3 s) was most of its cost. :class:`InProcess` answers the same
commands (the same arguments, a ``CompletedProcess``-like result with the
log and any traceback as ``stderr``) with nbgrader's own classes and the
course's ``nbgrader_config.py``, loaded once: the ``Autograde`` and
``GenerateFeedback`` converters that ``NbGraderAPI`` runs, and the
``CsvExportPlugin``. So the callers keep their handling of a failed or locked
command (:func:`grader.coursedir.nbgrader_on_gradebook`, with the waits of
:mod:`grader.gradebook_lock`), and the gradebook rows, autograded notebooks,
feedback pages and ``grades.csv`` are those of the command line
(``tests/test_grading_at_scale.py`` compares them).

In such a process every nbgrader ``Gradebook`` of one gradebook URL shares
one SQLAlchemy engine (:func:`share_gradebook_engines`): nbgrader makes a new
engine for each of the half-dozen gradebooks a notebook opens, and each new
engine compiled every SQL statement again (a quarter of the gradebook phase).

Two differences from ``NbGraderAPI``'s own methods, both about a long-lived
process: nbgrader's log goes into the result only (as the command's stderr
did), never to this process's terminal; and an interrupt
(:class:`grader.lifetime.Interrupted`, ``KeyboardInterrupt``) stops the run
instead of being reported as one student's failed command.

:func:`generate_feedback` renders the class's feedback pages in ``jobs`` such
processes at once (:func:`grader.lifetime.worker_pool`: they die with the run).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import logging
import os
import sys
import traceback
from collections.abc import Iterable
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
    """Set attributes for the block and restore them however it ends (nbgrader's ``temp_attrs`` does not on error)."""
    saved = {name: getattr(target, name) for name in values}
    for name, value in values.items():
        setattr(target, name, value)
    try:
        yield
    finally:
        for name, value in saved.items():
            setattr(target, name, value)


def _start(app) -> tuple[bool, str]:
    """``app.start()`` with its log captured (and only captured): (succeeded, log and traceback).

    nbgrader's ``capture_log`` also lets the log reach the terminal and turns
    every exception (an interrupt too) into a failure; here a failure is an
    ``Exception`` or nbgrader's ``sys.exit(1)``, and anything else propagates.
    As on the command line, the log ends with the error nbgrader logged (its
    ``NbGraderException`` and exit add no traceback); another exception's
    traceback follows the log.
    """
    from nbgrader.converters import NbGraderException

    buffer = io.StringIO()
    handler = logging.StreamHandler(buffer)
    handler.setFormatter(logging.Formatter("[%(levelname)s] %(message)s"))
    logger = app.log
    saved_handlers, saved_propagate = logger.handlers[:], logger.propagate
    logger.handlers, logger.propagate = [handler], False
    try:
        app.start()
        succeeded = True
    except (NbGraderException, SystemExit):  # nbgrader logged why
        succeeded = False
    except Exception:  # noqa: BLE001 - reported as a failed command, as the command line would
        buffer.write(traceback.format_exc())
        succeeded = False
    finally:
        logger.handlers, logger.propagate = saved_handlers, saved_propagate
    return succeeded, buffer.getvalue()


_ENGINES: dict = {}  # {(gradebook URL, engine options): the SQLAlchemy engine of this process}


def _shared_engine(url, **options):
    """``sqlalchemy.create_engine`` once per URL and options in this process (its compiled statements kept).

    nbgrader's ``Gradebook.close`` disposes of the engine's pool: the engine
    stays usable (a new pool, the same statement cache), and connections that
    another open ``Gradebook`` holds are closed when it returns them.
    """
    import sqlalchemy

    key = (str(url), tuple(sorted(options.items())))
    if key not in _ENGINES:
        _ENGINES[key] = sqlalchemy.create_engine(url, **options)
    return _ENGINES[key]


def share_gradebook_engines() -> None:
    """From now on, nbgrader's gradebooks in this process share an engine per URL (see :func:`_shared_engine`)."""
    import nbgrader.api

    nbgrader.api.create_engine = _shared_engine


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
        share_gradebook_engines()

    def run(self, *arguments: str) -> Completed:
        """``nbgrader autograde A --student=S [--notebook=N] --force``, ``generate_feedback A --student=S
        --force`` or ``export [--to=FILE]``, answered here."""
        command, rest = arguments[0], arguments[1:]
        options = dict(a[2:].split("=", 1) for a in rest if a.startswith("--") and "=" in a)
        positional = [a for a in rest if not a.startswith("--")]
        if command == "autograde":
            succeeded, log = self._autograde(positional[0], options["student"], options.get("notebook", "*"))
        elif command == "generate_feedback":
            succeeded, log = self._generate_feedback(positional[0], options["student"])
        elif command == "export":
            succeeded, log = self._export(options.get("to", str(self.course_root / "grades.csv")))
        else:
            raise ValueError(f"nbgrader {command} is not answered in process")
        return Completed(arguments, 0 if succeeded else 1, "", log)

    def _autograde(self, assignment: str, student: str, notebook: str) -> tuple[bool, str]:
        from nbgrader.converters import Autograde

        with _attributes(self.coursedir, assignment_id=assignment, student_id=student, notebook_id=notebook):
            app = Autograde(coursedir=self.coursedir, parent=self.api)
            app.force, app.create_student = True, True
            return _start(app)

    def _generate_feedback(self, assignment: str, student: str) -> tuple[bool, str]:
        from nbgrader.converters import GenerateFeedback
        from traitlets.config import Config

        template = Config()
        template.HTMLExporter.template_name = "feedback"  # as NbGraderAPI.generate_feedback sets it
        with _attributes(self.coursedir, assignment_id=assignment, student_id=student, notebook_id="*"):
            app = GenerateFeedback(coursedir=self.coursedir, parent=self.api)
            app.update_config(template)
            app.force = True
            return _start(app)

    def _export(self, destination: str) -> tuple[bool, str]:
        from nbgrader.api import Gradebook
        from nbgrader.plugins import CsvExportPlugin

        try:
            plugin = CsvExportPlugin(config=self.config)
            plugin.to = destination
            with Gradebook(self.coursedir.db_url, self.coursedir.course_id) as gradebook:
                plugin.export(gradebook)
        except Exception:  # noqa: BLE001 - reported as a failed command, as the command line would
            return False, traceback.format_exc()
        return True, ""


# -- feedback in parallel -------------------------------------------------------------------------------------

_worker: dict = {}


def _load_worker(course_root: str, gradebook_wait: float) -> None:
    _worker.update(nbgrader=InProcess(Path(course_root)), course_root=Path(course_root), wait=gradebook_wait)


def feedback_of(course_root: Path, assignment: str, student: str, gradebook_wait: float, log, runner) -> int:
    """``nbgrader generate_feedback A --student=S --force`` through ``runner`` (an :class:`InProcess`); its exit code.

    A locked gradebook is waited for (``gradebook_wait`` [s], saying so in ``log``), then raises.
    """
    from grader.coursedir import nbgrader_on_gradebook

    completed = nbgrader_on_gradebook(
        course_root, gradebook_wait, log, "generate_feedback", assignment, f"--student={student}", "--force",
        runner=runner,
    )  # fmt: skip
    return completed.returncode


def _feedback_one(assignment: str, student: str) -> tuple[str, int]:
    return student, feedback_of(
        _worker["course_root"], assignment, student, _worker["wait"], lambda _: None, _worker["nbgrader"]
    )


def generate_feedback(
    course_root: Path, assignment: str, students: Iterable[str], jobs: int, gradebook_wait: float
) -> dict[str, int]:
    """``nbgrader generate_feedback --force`` of ``students`` in ``jobs`` processes at once; {student: return code}.

    A student nbgrader never autograded gets no page, as on the command line.
    A locked gradebook (:class:`grader.gradebook_lock.GradebookLocked`) or an
    interrupt stops every worker at once and propagates.
    """
    students = [s for s in students if (Path(course_root) / "autograded" / s / assignment).is_dir()]
    if not students:
        return {}
    pool = lifetime.worker_pool(max(1, min(jobs, len(students))), _load_worker, (str(course_root), gradebook_wait))
    try:
        done = dict(pool.map(_feedback_one, [assignment] * len(students), students))
    except BaseException:
        lifetime.stop_pool(pool)  # an interrupt or a locked gradebook: stop now
        raise
    pool.shutdown()
    return done
