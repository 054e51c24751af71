"""Autograding a whole class: the physics in parallel into grade records, then nbgrader's phases.

:func:`autograde` grades every submission in isolated processes into grade
records (:mod:`grader.records`) and runs ``nbgrader autograde`` once per
submission (the plugin reads the records; :mod:`grader.gradebook` repairs what
nbgrader drops), ``generate_feedback`` and ``export`` (:mod:`grader.exports`).
The gradebook rows and feedback pages of the submissions whose records are in
are made in this process while the workers do the physics of the others
(:class:`_BesideThePhysics`); what is left after the physics is done then.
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
# [pages] at most this many feedback pages left after the physics are rendered in the run's own process, more in
# `-j` feedback processes: each of those starts up in ~3 s of CPU, a page takes ~0.4 s (README, "the arithmetic")
FEEDBACK_HERE_AT_MOST_PER_JOB = 1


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

    The four phases add up to the whole run: physics (until the last record
    is in), then the gradebook, feedback and export time the instructor still
    waits for. The gradebook rows and feedback pages made while the physics
    ran (:class:`_BesideThePhysics`: in this process, beside the workers) are
    inside the physics time; the line says of how many students and how long
    this process spent on them then, e.g. ``...; beside the physics: the
    gradebook and feedback of 19 students, 14 s``.
    """
    seconds = result["seconds"]
    total = sum(seconds.values())
    graded = len(result["graded"])
    rate = 60.0 * graded / total if total > 0 else 0.0
    skipped = f"{len(result['skipped'])} already graded; " if result["skipped"] else ""
    phases = ", ".join(f"{name} {seconds[name]:.0f} s" for name in PHASES if name in seconds)
    plural = "s" if graded != 1 else ""
    beside = result.get("beside_physics") or {}
    if beside.get("students"):
        what = "gradebook and feedback" if beside.get("feedback") else "gradebook"
        many = "s" if beside["students"] != 1 else ""
        spent = beside.get("gradebook", 0.0) + beside.get("feedback", 0.0)
        phases += f"; beside the physics: the {what} of {beside['students']} student{many}, {spent:.0f} s"
    return f"graded {graded} submission{plural} in {total:.0f} s: {rate:.1f} per minute ({skipped}{phases})"


class _BesideThePhysics:
    """The gradebook rows (then the feedback pages) of the submissions whose records are in, made in this process
    while the workers grade the others: the same ``nbgrader`` steps as after the physics, student by student.

    ``pending`` is taken in its own order (that of the gradebook phase, so the
    gradebook gets its students in the same order), as far as the records are
    in (a student whose physics failed is taken like the others, as the
    gradebook phase takes them); the last record's student is left to the
    gradebook phase (nothing runs beside it any more). After an error (a locked gradebook: nothing waits for it
    here; a full disk; anything else) the student and the rest are left to
    the gradebook and feedback phases, which meet it as they did before (wait
    and say so, or stop naming it), the physics going on meanwhile. A student
    counts as done once their step has completed (``on_done``); an interrupt
    stops the run at once. Each student's pages are made once a run, here or
    after the physics.
    """

    def __init__(self, course_root, assignment, pending, recorded, feedback, runner, on_done):
        self.course_root, self.assignment, self.runner, self.on_done = course_root, assignment, runner, on_done
        self.pending, self.recorded, self.feedback = list(pending), set(recorded), feedback
        self.attempted: set[str] = set()  # their gradebook step ran here (failed or not): not again this run
        self.fed: set[str] = set()  # their feedback pages were made here
        self.seconds = {"gradebook": 0.0, "feedback": 0.0}  # [s] this process's time on each, beside the physics
        self.stopped = False

    def record_in(self, student: str, more_to_come: bool) -> None:
        """``student``'s record was saved; ``more_to_come``: other submissions are still being graded."""
        self.recorded.add(student)
        while more_to_come and not self.stopped and self.pending and self.pending[0] in self.recorded:
            try:
                self._one(self.pending[0])
            except Exception:  # noqa: BLE001 - left to the phases after the physics, which meet it as before
                self.stopped = True
                return
            self.pending.pop(0)

    def _one(self, student: str) -> None:
        quiet, now = (lambda _: None), time.perf_counter()
        problem, note = autograde_student(self.course_root, self.assignment, student, 0.0, quiet, runner=self.runner)
        self.on_done(student, problem, note)
        self.attempted.add(student)
        self.seconds["gradebook"] += time.perf_counter() - now
        if self.feedback and problem is None:
            now = time.perf_counter()
            nbgrader_phases.feedback_of(self.course_root, self.assignment, student, 0.0, quiet, self.runner)
            self.fed.add(student)
            self.seconds["feedback"] += time.perf_counter() - now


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
    state = _load_state(course_root, assignment)
    done = [s for s in readable if state.get(s) == records.submission_hash(paths[s])]
    pending = [s for s in readable if s not in done]
    in_process = nbgrader_phases.InProcess(course_root) if pending or export_grades else None

    def gradebook_step_done(student, problem, note) -> bool:
        if problem is not None:
            failed[student] = problem
            return False
        if note is not None:
            failed.setdefault(student, note)
        state[student] = records.submission_hash(paths[student])
        _save_state(course_root, assignment, state)
        done.append(student)
        return True

    beside = _BesideThePhysics(
        course_root, assignment, pending, [s for s in readable if s not in to_grade], feedback, in_process,
        gradebook_step_done,
    )  # fmt: skip
    try:
        if to_grade and client is not None:
            _grade_records_on_cluster(client, assignment, to_grade, paths, out_dir, failed, run, beside.record_in)
        elif to_grade:
            _grade_records(to_grade, paths, out_dir, jobs, failed, run, beside.record_in)
        seconds["physics"] = time.perf_counter() - started
        phase = time.perf_counter()
        # nbgrader: autograde (the plugin reads the records) into the gradebook, once per submission
        run.update(phase="gradebook", done=len(done))
        left = [s for s in pending if s not in beside.attempted]
        if left:
            progress = Progress(len(left), "gradebook")
            for student in left:
                problem, note = autograde_student(
                    course_root, assignment, student, gradebook_wait, log, runner=in_process
                )
                if gradebook_step_done(student, problem, note):
                    run["done"] = len(done)
                    progress.step(student)
                else:
                    progress.step(f"{student}: FAILED")
        seconds["gradebook"] = time.perf_counter() - phase
        result = {
            "seconds": seconds,
            "beside_physics": dict(beside.seconds, students=len(beside.attempted)),
            "graded": to_grade,
            "skipped": [s for s in readable if s not in to_grade],
            "failed": failed,
            "not_graded": sorted(s for s in everyone if s not in done),
            "records": out_dir,
        }
        run["done"] = len(done)
        if feedback:
            run["phase"], phase = "feedback", time.perf_counter()
            unfed = [s for s in everyone if s not in beside.fed]
            autograded = [s for s in unfed if (course_root / "autograded" / s / assignment).is_dir()]
            if in_process is not None and len(autograded) <= FEEDBACK_HERE_AT_MOST_PER_JOB * jobs:
                for student in autograded:  # a page or two: no feedback process to start
                    nbgrader_phases.feedback_of(course_root, assignment, student, gradebook_wait, log, in_process)
            else:
                nbgrader_phases.generate_feedback(course_root, assignment, unfed, jobs, gradebook_wait)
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


def _grade_records(to_grade, paths, out_dir, jobs, failed, run, record_in=None) -> None:
    """The physics: each submission's grade record, ``jobs`` at a time, in workers that die with this process.

    ``record_in(student, more_to_come)`` after each record is saved (its work runs while the workers go on).
    """
    progress = Progress(len(to_grade), "grading")
    started = time.time() - FILE_CLOCK_SLACK  # [s] wall clock, as file modification times are
    already = run["done"]
    pool = lifetime.worker_pool(jobs)
    try:
        futures = {pool.submit(_grade_one, (s, str(paths[s]), str(out_dir))): s for s in to_grade}
        for finished, future in enumerate(as_completed(futures), start=1):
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
            if record_in is not None:
                record_in(student, finished < len(futures))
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


def _grade_records_on_cluster(client, assignment, to_grade, paths, out_dir, failed, run, record_in=None) -> None:
    """The physics on a Dask cluster: one task per submission, each record saved here as it arrives.

    ``record_in(student, more_to_come)`` after each record is saved (its work runs while the cluster goes on).
    """
    from grader import cluster

    progress = Progress(len(to_grade), "grading")
    answered: set[str] = set()

    def on_record(student, record, problem):
        answered.add(student)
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
        if record_in is not None:
            record_in(student, len(answered) < len(to_grade))

    cluster.grade_on_cluster(client, assignment, {s: paths[s] for s in to_grade}, out_dir, on_record)
