"""The instructor's chores on an nbgrader course directory.

* :func:`release`: generate the student version of the lab with nbgrader
  (and, in this repository, ``solutions/`` from the instructor notebooks);
* :func:`drift`: what differs between the committed release / solutions and
  a fresh generation (CI fails on any);
* :func:`make_example_class`: a course with students who submitted through
  nbgrader's exchange (release, fetch, submit, collect);
* :func:`autograde`: grade a whole class - the physics in parallel into
  grade records, then nbgrader's autograde into the gradebook, feedback and
  exports - resumable, one run at a time per course.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import as_completed
from pathlib import Path

import nbformat
import sqlalchemy.exc

from forcelab import export
from grader import gradebook_lock, lifetime, records, storage
from grader.gradebook_lock import GradebookLocked  # noqa: F401 (re-exported)
from grader.layout import ASSIGNMENT, CONFIG_FILE, COURSE_ROOT, REPO_ROOT, SOLUTIONS  # noqa: F401 (re-exported)
from grader.nbgrader_plugin import records_dir
from grader.rubric import CRITERIA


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


# -- release -------------------------------------------------------------------


def release(course_root: Path = COURSE_ROOT, assignment: str = ASSIGNMENT, solutions: Path | None = None) -> Path:
    """Generate ``release/<assignment>`` from ``source/<assignment>`` with nbgrader; also ``solutions`` if given."""
    course_root = check_course(course_root)
    nbgrader(course_root, "generate_assignment", assignment, "--force")
    if solutions is not None:
        export.build_modules(course_root / "source" / assignment, solutions)
        shutil.rmtree(Path(solutions) / "__pycache__", ignore_errors=True)
    return course_root / "release" / assignment


def drift(
    course_root: Path = COURSE_ROOT, assignment: str = ASSIGNMENT, solutions: Path | None = SOLUTIONS
) -> list[str]:
    """What a fresh generation would change in the committed release (and solutions): one line per file."""
    course_root = check_course(course_root)
    problems = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        shutil.copy(course_root / CONFIG_FILE, scratch / CONFIG_FILE)
        shutil.copytree(course_root / "source" / assignment, scratch / "source" / assignment)
        nbgrader(scratch, "generate_assignment", assignment, "--force")
        fresh, committed = scratch / "release" / assignment, course_root / "release" / assignment
        names = {p.name for p in fresh.glob("*.ipynb")} | {p.name for p in committed.glob("*.ipynb")}
        for name in sorted(names):
            a, b = fresh / name, committed / name
            if not b.exists():
                problems.append(f"release/{assignment}/{name} is missing (run `forcelab release`)")
            elif not a.exists():
                problems.append(f"release/{assignment}/{name} has no source notebook")
            elif json.loads(a.read_text()) != json.loads(b.read_text()):
                problems.append(f"release/{assignment}/{name} differs from a fresh generation (run `forcelab release`)")
    if solutions is not None:
        for module, text in export.module_sources(course_root / "source" / assignment).items():
            path = Path(solutions) / f"{module}.py"
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                problems.append(f"solutions/{module}.py differs from the instructor notebooks (run `forcelab release`)")
    return problems


# -- submissions made from code ------------------------------------------------


def student_notebooks(
    course_root: Path,
    assignment: str,
    patches: Iterable[tuple[str, str, str]] = (),
    answers: dict | None = None,
    blank: bool = False,
) -> dict[str, dict]:
    """What a student hands in: the release notebooks with every solution cell filled in.

    The filled cells are the instructor's solution cells (markers removed)
    with ``patches`` applied: (module, old text, new text), as in the bank.
    ``blank`` leaves the stubs in place (a student who did nothing).
    """
    source_dir = Path(course_root) / "source" / assignment
    release_dir = Path(course_root) / "release" / assignment
    sources = {p.name: nbformat.read(p, as_version=4) for p in sorted(source_dir.glob("*.ipynb"))}
    solutions = {}
    for notebook in sources.values():
        for cell in notebook.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
            if cell.metadata.get("nbgrader", {}).get("solution") and grade_id:
                solutions[grade_id] = cell
    remaining = list(patches)
    result = {}
    for name in sorted(p.name for p in release_dir.glob("*.ipynb")):
        notebook = nbformat.read(release_dir / name, as_version=4)
        for cell in notebook.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
            if blank or grade_id not in solutions:
                continue
            text = "\n".join(
                line for line in solutions[grade_id].source.splitlines() if line.strip() not in export.SOLUTION_MARKERS
            )
            module = export.export_target(cell)
            for patch in list(remaining):
                patch_module, old, new = patch
                if patch_module == module and old in text:
                    text = text.replace(old, new)
                    remaining.remove(patch)
            if answers is not None and export.answers_cell({"cells": [cell]}) is cell:
                text = "# forcelab: answers\nANSWERS = " + repr(answers)
            cell.source = text
        result[name] = notebook
    if remaining:
        raise ValueError(f"patches that match no solution cell: {remaining}")
    return result


# -- the example class ---------------------------------------------------------


def make_example_class(
    destination: Path, students: dict[str, dict], assignment: str = ASSIGNMENT, log: Callable[[str], None] = print
) -> Path:
    """A fresh course at ``destination`` whose ``students`` submitted through nbgrader's exchange.

    ``students``: {student id: {"patches": [...], "answers": {...} | None, "blank": bool,
    "corrupt": [notebook names to truncate]}}.
    """
    destination = Path(destination).resolve()
    if destination.exists():
        shutil.rmtree(destination)
    (destination / "source").mkdir(parents=True)
    shutil.copytree(COURSE_ROOT / "source" / assignment, destination / "source" / assignment)
    config = (COURSE_ROOT / CONFIG_FILE).read_text(encoding="utf-8")
    exchange = destination / "exchange"
    exchange.mkdir()
    config += (
        f"\n# the example class's exchange folder (nbgrader release/fetch/submit/collect)\n"
        f"c.Exchange.root = {str(exchange)!r}\nc.ExchangeCollect.check_owner = False\n"
    )
    (destination / CONFIG_FILE).write_text(config, encoding="utf-8")
    log(f"course {destination}: generating the release with nbgrader")
    nbgrader(destination, "generate_assignment", assignment, "--force")
    nbgrader(destination, "release_assignment", assignment, "--force")
    homes = destination / "student_homes"
    for student, plan in students.items():
        home = homes / student
        home.mkdir(parents=True)
        shutil.copy(destination / CONFIG_FILE, home / CONFIG_FILE)  # the exchange location
        nbgrader(home, "fetch_assignment", assignment, "--course", "forcelab")
        work = home / assignment
        notebooks = student_notebooks(
            destination, assignment, plan.get("patches", ()), plan.get("answers"), plan.get("blank", False)
        )
        for name, notebook in notebooks.items():
            nbformat.write(notebook, work / name)
        for name in plan.get("corrupt", ()):
            text = (work / name).read_text(encoding="utf-8")
            (work / name).write_text(text[: len(text) // 2], encoding="utf-8")  # a save cut short
        nbgrader(home, "submit", assignment, "--course", "forcelab", f"--student={student}")
        log(f"  {student}: fetched, worked, submitted")
    nbgrader(destination, "collect", assignment, "--update")
    log(f"collected {len(students)} submissions into {destination / 'submitted'}")
    return destination


# -- autograding a class -------------------------------------------------------


@contextlib.contextmanager
def course_lock(course_root: Path, wait: bool = True, log: Callable[[str], None] = print):
    """One autograde run at a time per course: a second one waits (or, with ``wait=False``, refuses)."""
    lock_path = Path(course_root) / ".forcelab" / "autograde.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_path, "a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            if not wait:
                raise CourseError(f"another `forcelab autograde` is running on {course_root}") from None
            log("another `forcelab autograde` is running on this course: waiting for it to finish")
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def submitted_students(course_root: Path, assignment: str) -> list[str]:
    submitted = Path(course_root) / "submitted"
    if not submitted.is_dir():
        return []
    return sorted(p.name for p in submitted.iterdir() if (p / assignment).is_dir())


def _state_path(course_root: Path, assignment: str) -> Path:
    return Path(course_root) / ".forcelab" / "state" / f"{assignment}.json"


def _load_state(course_root, assignment) -> dict:
    try:
        return json.loads(_state_path(course_root, assignment).read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _save_state(course_root, assignment, state) -> None:
    storage.write_atomically(_state_path(course_root, assignment), json.dumps(state, indent=1, sort_keys=True))


def _grade_one(args):
    student, path, out_dir = args
    record = records.grade_record(Path(path))
    records.save(Path(out_dir), student, record)
    return student, record["grade"]["total"], record.get("error")


class Progress:
    """A one-line progress bar on stderr."""

    def __init__(self, total: int, label: str, stream=sys.stderr):
        self.total, self.label, self.stream, self.done = total, label, stream, 0
        self.started = time.monotonic()

    def step(self, text: str) -> None:
        self.done += 1
        width = 24
        filled = int(width * self.done / max(1, self.total))
        elapsed = time.monotonic() - self.started
        print(
            f"\r{self.label} [{'#' * filled}{'-' * (width - filled)}] {self.done}/{self.total} "
            f"{elapsed:5.0f} s  {text[:40]:<40}",
            end="",
            file=self.stream,
            flush=True,
        )
        if self.done == self.total:
            print(file=self.stream, flush=True)


def autograde(
    course_root: Path,
    assignment: str = ASSIGNMENT,
    jobs: int = 2,
    students: list[str] | None = None,
    feedback: bool = True,
    export_grades: bool = True,
    wait: bool = True,
    log: Callable[[str], None] = print,
    gradebook_wait: float = GRADEBOOK_WAIT,
) -> dict:
    """Grade every submitted student; returns {"graded", "skipped", "failed", "not_graded", "records", "csv"}.

    ``not_graded``: the students who are not in the gradebook after this run
    (an unreadable submission folder, nbgrader failing on them); the next run
    grades them. ``gradebook_wait`` [s]: how long to wait for a gradebook
    another program holds locked before giving up (:class:`GradebookLocked`).
    An interrupt (:class:`grader.lifetime.Interrupted`) stops the workers at
    once and says how far the run got; a full disk raises
    :class:`grader.storage.StorageFull`. Nothing graded before either is lost.
    """
    if not isinstance(jobs, int) or jobs < 1:
        raise CourseError(f"the number of grading workers must be a whole number of at least 1, not {jobs!r}")
    if not gradebook_wait >= 0:
        raise CourseError(f"the time to wait for a locked gradebook must be 0 s or more, not {gradebook_wait!r}")
    course_root = check_course(course_root)
    with course_lock(course_root, wait, log):
        return _autograde(course_root, assignment, jobs, students, feedback, export_grades, log, gradebook_wait)


def _autograde(course_root, assignment, jobs, students, feedback, export_grades, log, gradebook_wait) -> dict:
    everyone = submitted_students(course_root, assignment)
    if students:
        unknown = sorted(set(students) - set(everyone))
        if unknown:
            raise CourseError(f"no submission of {assignment} for {', '.join(unknown)}")
        everyone = [s for s in everyone if s in students]
    if not everyone:
        raise CourseError(
            f"no submissions in {course_root / 'submitted'} (*/{assignment}): collect them first "
            f"(`nbgrader collect {assignment}`)"
        )
    out_dir = records_dir(course_root, assignment)
    storage.remove_temporaries(out_dir)  # a killed run's half-written records (none is ever read)
    paths = {s: course_root / "submitted" / s / assignment for s in everyone}
    failed, unreadable = {}, {}
    for student in everyone:
        problem = records.unreadable(paths[student])
        if problem is not None:
            unreadable[student] = failed[student] = f"{problem}: not graded (fix it, then run the same command again)"
    readable = [s for s in everyone if s not in unreadable]
    to_grade = [s for s in readable if records.load(out_dir, s, paths[s]) is None]
    log(
        f"{len(everyone)} submissions; {len(readable) - len(to_grade)} already graded; grading {len(to_grade)} "
        f"with {jobs} worker{'s' if jobs != 1 else ''}"
    )
    for student, why in unreadable.items():
        log(f"  {student}: {why}")
    run = {"phase": "grading", "done": len(readable) - len(to_grade), "total": len(everyone)}
    try:
        if to_grade:
            _grade_records(to_grade, paths, out_dir, jobs, failed, run)
        # nbgrader: autograde (the plugin reads the records) into the gradebook, once per submission
        state = _load_state(course_root, assignment)
        done = [s for s in readable if state.get(s) == records.submission_hash(paths[s])]
        pending = [s for s in readable if s not in done]
        run.update(phase="gradebook", done=len(done))
        if pending:
            progress = Progress(len(pending), "gradebook")
            for student in pending:
                problem, note = _autograde_student(course_root, assignment, student, gradebook_wait, log)
                if problem is not None:
                    failed[student] = problem
                    progress.step(f"{student}: FAILED")
                    continue
                if note is not None:
                    failed.setdefault(student, note)
                state[student] = records.submission_hash(paths[student])
                _save_state(course_root, assignment, state)
                done.append(student)
                run["done"] = len(done)
                progress.step(student)
        result = {
            "graded": to_grade,
            "skipped": [s for s in readable if s not in to_grade],
            "failed": failed,
            "not_graded": sorted(s for s in everyone if s not in done),
            "records": out_dir,
        }
        run["done"] = len(done)
        if feedback:
            run["phase"] = "feedback"
            _nbgrader_on_gradebook(course_root, gradebook_wait, log, "generate_feedback", assignment, "--force")
            write_gradescope_results(course_root, assignment, everyone)
        if export_grades:
            run["phase"] = "export"
            result["csv"] = export_csv(course_root, gradebook_wait, log)
    except lifetime.Interrupted as stop:
        stop.phase, stop.done, stop.total = run["phase"], run["done"], run["total"]
        raise
    return result


def _grade_records(to_grade, paths, out_dir, jobs, failed, run) -> None:
    """The physics: each submission's grade record, ``jobs`` at a time, in workers that die with this process."""
    progress = Progress(len(to_grade), "grading")
    pool = lifetime.worker_pool(jobs)
    try:
        futures = {pool.submit(_grade_one, (s, str(paths[s]), str(out_dir))): s for s in to_grade}
        for future in as_completed(futures):
            student = futures[future]
            try:
                _, total, error = future.result()
            except storage.StorageFull:
                raise  # every other record would fail the same way: stop, keeping the records written
            except Exception as error:  # noqa: BLE001 - one student's failure must not stop the class
                failed[student] = f"grading failed: {error}"
                progress.step(f"{student}: FAILED")
                continue
            if error:
                failed[student] = error.strip().splitlines()[-1]
            run["done"] += 1
            progress.step(f"{student}: {total:g}/100")
    except BaseException:
        lifetime.stop_pool(pool)  # now: the submissions in flight are abandoned (their records never half-written)
        raise
    pool.shutdown()


def export_csv(course_root: Path, gradebook_wait: float = GRADEBOOK_WAIT, log: Callable[[str], None] = print) -> Path:
    """nbgrader's ``grades.csv``, written to a temporary file and renamed: never half a file."""
    target = Path(course_root) / "grades.csv"
    temporary = target.with_name(f".{target.name}{storage.TEMPORARY_SUFFIX}")
    try:
        _nbgrader_on_gradebook(course_root, gradebook_wait, log, "export", f"--to={temporary}", check=True)
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    return target


def _nbgrader_on_gradebook(course_root, gradebook_wait, log, *arguments, check=False) -> subprocess.CompletedProcess:
    """An nbgrader command that uses the gradebook: while another program holds it locked, wait, then retry."""
    url = gradebook_url(course_root)
    deadline = time.monotonic() + gradebook_wait
    while True:
        gradebook_lock.wait_until_free(url, max(0.0, deadline - time.monotonic()), log)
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


def _autograde_student(
    course_root: Path, assignment: str, student: str, gradebook_wait: float = GRADEBOOK_WAIT, log=print
) -> tuple[str | None, str | None]:
    """``nbgrader autograde`` of one student into the gradebook: (why it failed or None, a note or None).

    nbgrader fails the whole submission at its first unreadable notebook (a
    corrupt save), keeping the grades of the notebooks before it and dropping
    the rest. Such a submission is autograded one readable notebook at a time
    instead, and the unreadable notebooks score 0, as a notebook never
    submitted does. The same one-at-a-time run names the notebook when
    nbgrader fails for another reason.
    """
    course_root = Path(course_root)
    submitted = sorted((course_root / "submitted" / student / assignment).glob("*.ipynb"))
    notebooks = [path for path in submitted if (course_root / "source" / assignment / path.name).exists()]
    readable = [path for path in notebooks if _readable(path)]
    if notebooks and readable == notebooks:
        completed = _nbgrader_on_gradebook(
            course_root, gradebook_wait, log, "autograde", assignment, f"--student={student}", "--force"
        )
        if completed.returncode == 0:
            return None, None
    shutil.rmtree(course_root / "autograded" / student / assignment, ignore_errors=True)  # no stale notebooks
    failures = []
    for path in readable:
        completed = _nbgrader_on_gradebook(
            course_root,
            gradebook_wait,
            log,
            "autograde",
            assignment,
            f"--student={student}",
            f"--notebook={path.stem}",
            "--force",
        )
        if completed.returncode != 0:  # the other notebooks are still graded; this one scores 0 (retried next run)
            failures.append(f"nbgrader autograde failed on {path.name}: {_last_error(completed.stderr)}")
    gradebook_lock.retry_while_locked(
        lambda: _zero_missing_notebooks(course_root, assignment, student),
        gradebook_url(course_root),
        gradebook_wait,
        log,
    )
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


def write_gradescope_results(course_root: Path, assignment: str, students: Iterable[str]) -> list[Path]:
    """A Gradescope-style ``results.json`` per submission, in ``exports/<assignment>/<student>/``."""
    written = []
    for student in students:
        record = records.load(records_dir(course_root, assignment), student)
        if record is None:
            continue
        tests = []
        for name, criterion in record["grade"]["criteria"].items():
            for check in criterion["checks"]:
                tests.append(
                    {
                        "name": f"{name}: {check['name']}",
                        "score": check["score"],
                        "max_score": check["max"],
                        "output": check["message"],
                    }
                )
        results = {"score": record["grade"]["total"], "tests": tests, "visibility": "visible"}
        path = Path(course_root) / "exports" / assignment / student / "results.json"
        storage.write_atomically(path, json.dumps(results, indent=1))
        written.append(path)
    return written


def class_table(course_root: Path, assignment: str = ASSIGNMENT) -> list[dict]:
    """One row per student from the grade records: each criterion's score and the total."""
    rows = []
    for student in submitted_students(course_root, assignment):
        record = records.load(records_dir(course_root, assignment), student)
        if record is None:
            rows.append({"student": student, "total": None})
            continue
        row = {"student": student}
        row.update({name: record["grade"]["criteria"][name]["score"] for name in CRITERIA})
        row["total"] = record["grade"]["total"]
        rows.append(row)
    return rows


def gradebook_scores(course_root: Path) -> dict[str, float]:
    """{student: total score} as nbgrader's exported ``grades.csv`` has it."""
    scores = {}
    with open(Path(course_root) / "grades.csv", newline="") as handle:
        for row in csv.DictReader(handle):
            scores[row["student_id"]] = float(row["raw_score"] or 0.0)
    return scores
