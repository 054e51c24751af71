"""Autograding a whole class: the physics in parallel into grade records, then nbgrader's phases.

:func:`autograde` grades every submission in isolated processes into grade
records (:mod:`grader.records`), then runs ``nbgrader autograde`` once per
submission (the plugin reads the records; :mod:`grader.gradebook` repairs what
nbgrader drops), ``generate_feedback`` and ``export`` (:mod:`grader.exports`).
It resumes an interrupted run without grading anyone twice, and one run at a
time holds a course (:func:`course_lock`).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import sys
import time
from collections.abc import Callable
from concurrent.futures import as_completed
from pathlib import Path

from grader import lifetime, nbgrader_phases, records, storage
from grader.coursedir import (
    GRADEBOOK_WAIT,
    CourseError,
    check_course,
    submitted_students,
)
from grader.exports import export_csv, write_gradescope_results
from grader.gradebook import autograde_student
from grader.layout import ASSIGNMENT
from grader.records import records_dir

FILE_CLOCK_SLACK = 0.1  # [s] file modification times come from the kernel's coarser clock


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
    scheduler: str | None = None,
) -> dict:
    """Grade every submitted student; returns {"graded", "skipped", "failed", "not_graded", "records", "csv",
    "seconds"} (``seconds``: the time of each phase, see :func:`summary_line`).

    ``not_graded``: the students who are not in the gradebook after this run
    (an unreadable submission folder, nbgrader failing on them); the next run
    grades them. ``gradebook_wait`` [s]: how long to wait for a gradebook
    another program holds locked before giving up (:class:`GradebookLocked`).
    An interrupt (:class:`grader.lifetime.Interrupted`) stops the workers at
    once and says how far the run got; a full disk raises
    :class:`grader.storage.StorageFull`. Nothing graded before either is lost.

    ``scheduler``: the address of a dask.distributed scheduler (``tcp://HOST:PORT``)
    whose workers do the physics, one task per submission (:mod:`grader.cluster`);
    without it, ``jobs`` local worker processes do. Either way the gradebook,
    the feedback and the exports are made here. A scheduler that cannot be
    reached (or whose workers run another grader) raises before anything in
    the course changes.
    """
    if not isinstance(jobs, int) or jobs < 1:
        raise CourseError(f"the number of grading workers must be a whole number of at least 1, not {jobs!r}")
    if not gradebook_wait >= 0:
        raise CourseError(f"the time to wait for a locked gradebook must be 0 s or more, not {gradebook_wait!r}")
    course_root = check_course(course_root)
    client = None
    if scheduler:
        from grader import cluster

        try:
            client = cluster.connect(scheduler, log)
        except cluster.ClusterError as error:
            raise CourseError(str(error)) from None
    try:
        with course_lock(course_root, wait, log):
            return _autograde(
                course_root, assignment, jobs, students, feedback, export_grades, log, gradebook_wait, client
            )
    finally:
        if client is not None:
            client.close()


PHASES = ("physics", "gradebook", "feedback", "export")


def summary_line(result: dict) -> str:
    """The figure instructors plan with: ``graded 20 submissions in 337 s: 3.6 per minute (physics 186 s, ...)``.

    The phases are the run's own time in each (they add up to the whole run).
    """
    seconds = result["seconds"]
    total = sum(seconds.values())
    graded = len(result["graded"])
    rate = 60.0 * graded / total if total > 0 else 0.0
    skipped = f"{len(result['skipped'])} already graded; " if result["skipped"] else ""
    phases = ", ".join(f"{name} {seconds[name]:.0f} s" for name in PHASES if name in seconds)
    plural = "s" if graded != 1 else ""
    return f"graded {graded} submission{plural} in {total:.0f} s: {rate:.1f} per minute ({skipped}{phases})"


def _autograde(
    course_root, assignment, jobs, students, feedback, export_grades, log, gradebook_wait, client=None
) -> dict:
    started = time.perf_counter()
    seconds = {}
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
    where = "on the Dask cluster" if client is not None else f"with {jobs} worker{'s' if jobs != 1 else ''}"
    log(f"{len(everyone)} submissions; {len(readable) - len(to_grade)} already graded; grading {len(to_grade)} {where}")
    for student, why in unreadable.items():
        log(f"  {student}: {why}")
    run = {"phase": "grading", "done": len(readable) - len(to_grade), "total": len(everyone)}
    try:
        if to_grade and client is not None:
            _grade_records_on_cluster(client, assignment, to_grade, paths, out_dir, failed, run)
        elif to_grade:
            _grade_records(to_grade, paths, out_dir, jobs, failed, run)
        seconds["physics"] = time.perf_counter() - started
        phase = time.perf_counter()
        # nbgrader: autograde (the plugin reads the records) into the gradebook, once per submission
        state = _load_state(course_root, assignment)
        done = [s for s in readable if state.get(s) == records.submission_hash(paths[s])]
        pending = [s for s in readable if s not in done]
        run.update(phase="gradebook", done=len(done))
        in_process = nbgrader_phases.InProcess(course_root) if pending or export_grades else None
        if pending:
            progress = Progress(len(pending), "gradebook")
            for student in pending:
                problem, note = autograde_student(
                    course_root, assignment, student, gradebook_wait, log, runner=in_process
                )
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
        seconds["gradebook"] = time.perf_counter() - phase
        result = {
            "seconds": seconds,
            "graded": to_grade,
            "skipped": [s for s in readable if s not in to_grade],
            "failed": failed,
            "not_graded": sorted(s for s in everyone if s not in done),
            "records": out_dir,
        }
        run["done"] = len(done)
        if feedback:
            run["phase"], phase = "feedback", time.perf_counter()
            nbgrader_phases.generate_feedback(course_root, assignment, everyone, jobs, gradebook_wait)
            write_gradescope_results(course_root, assignment, everyone)
            seconds["feedback"] = time.perf_counter() - phase
        if export_grades:
            run["phase"], phase = "export", time.perf_counter()
            result["csv"] = export_csv(course_root, gradebook_wait, log, runner=in_process)
            seconds["export"] = time.perf_counter() - phase
    except lifetime.Interrupted as stop:
        stop.phase, stop.done, stop.total = run["phase"], run["done"], run["total"]
        raise
    return result


def _grade_records(to_grade, paths, out_dir, jobs, failed, run) -> None:
    """The physics: each submission's grade record, ``jobs`` at a time, in workers that die with this process."""
    progress = Progress(len(to_grade), "grading")
    started = time.time() - FILE_CLOCK_SLACK  # [s] wall clock, as file modification times are
    already = run["done"]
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
        # what is kept: every record a worker saved, also those whose result this process had not read yet
        run["done"] = already + sum(written_since(records.record_path(out_dir, s), started) for s in to_grade)
        raise
    pool.shutdown()


def written_since(path: Path, started: float) -> bool:
    """Was the file at ``path`` written at or after ``started`` [s, wall clock]?"""
    try:
        return path.stat().st_mtime >= started
    except OSError:
        return False


def _grade_records_on_cluster(client, assignment, to_grade, paths, out_dir, failed, run) -> None:
    """The physics on a Dask cluster: one task per submission, each record saved here as it arrives."""
    from grader import cluster

    progress = Progress(len(to_grade), "grading")

    def on_record(student, record, problem):
        if problem is not None and client.status != "running":  # its futures were cancelled: nothing more comes
            address = getattr(getattr(client, "scheduler", None), "address", "")
            raise CourseError(
                f"lost the Dask scheduler {address} after {run['done']} of {run['total']} "
                "submissions (their records are kept): start it again, or run without --scheduler, then run the "
                "same command again to resume"
            )
        if problem is not None:
            failed[student] = problem
            progress.step(f"{student}: FAILED")
            return
        if record.get("error"):
            failed[student] = record["error"].strip().splitlines()[-1]
        run["done"] += 1
        progress.step(f"{student}: {record['grade']['total']:g}/100")

    cluster.grade_on_cluster(client, assignment, {s: paths[s] for s in to_grade}, out_dir, on_record)
