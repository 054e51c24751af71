"""Fault injection: a real `forcelab autograde` killed, interrupted or starved at a chosen point, then run again.

Each case starts the instructor's command as a separate process (its own
process group, as a shell job is), waits for an observable event (a grade
record appearing, a student's gradebook rows being written, a feedback file,
the run's own message), and then does what a crash, a Ctrl-C, a scheduler's
time limit, a full disk or another program does. After the rerun,
:func:`assert_recovered` checks the same things in every case:

* the gradebook holds every student exactly once, with the totals of the
  uninterrupted run (the ``baseline`` fixture);
* no process of the run is left: none in its process group, and none running
  the project's virtual environment that was not running before the case;
* every grade record reads back whole for its submission, and no temporary
  file is left.

The class is small and cheap to grade: three students whose code stops after
the Jacobian notebook (one correct, one with a Jacobian bug, one blank), so
the physics of a submission takes a few seconds. Cases about a later phase
start from the baseline's grade records.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
from bank import variants
from nbgrader.api import Gradebook

from grader import course, records
from grader.nbgrader_plugin import records_dir

pytestmark = pytest.mark.slow

A = course.ASSIGNMENT
VENV = Path(sys.executable).parent.parent  # the project's virtual environment
TIMESTAMP = "2026-12-01 10:00:00.000000 UTC"
JACOBIAN_NOTEBOOKS = ("01_force_sensing.ipynb", "02_jacobian.ipynb")  # what these students did; the rest is blank
STUDENTS = {  # student: the bank bug in their Jacobian (None: correct; "blank": nothing done)
    "ada": None,
    "ben": "jacobian_rows_swapped",
    "dee": "blank",
}
EVENT_TIMEOUT = 900.0  # [s] for an injection point to be reached (a loaded machine is slow)
STOP_TIMEOUT = 10.0  # [s] for an interrupted run to exit, and for its processes to be gone
INTERRUPTED = re.compile(r"^interrupted after (\d+) of 3 submissions.*: run the same command again to resume$")


# -- the class -------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    """A released course with the four submissions collected, nothing graded."""
    root = tmp_path_factory.mktemp("faults") / "template"
    root.mkdir()
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, root / course.CONFIG_FILE)
    shutil.copytree(course.COURSE_ROOT / "source" / A, root / "source" / A)
    course.release(root, A)
    release = {p.name: nbformat.read(p, as_version=4) for p in sorted((root / "release" / A).glob("*.ipynb"))}
    for student, bug in STUDENTS.items():
        notebooks = dict(release)
        if bug != "blank":
            patches = variants.VARIANTS[bug].patches if bug else ()
            solved = course.student_notebooks(root, A, patches)
            notebooks.update({name: solved[name] for name in JACOBIAN_NOTEBOOKS})
        folder = root / "submitted" / student / A
        folder.mkdir(parents=True)
        (folder / "timestamp.txt").write_text(TIMESTAMP)
        for name, notebook in notebooks.items():
            nbformat.write(notebook, folder / name)
    return root


@pytest.fixture(scope="module")
def baseline(template, tmp_path_factory) -> dict:
    """The uninterrupted run: its gradebook totals and its grade records (which later-phase cases start from)."""
    root = _copy(template, tmp_path_factory.mktemp("baseline"))
    before = venv_processes()
    run = Run(root, "-j", "2")
    run.wait(timeout=600)
    assert run.returncode == 0, run.log()
    assert_no_process_left(run, before)
    totals = gradebook_totals(root)
    assert sorted(totals) == sorted(STUDENTS)
    assert totals["ada"] > totals["ben"] > totals["dee"] == 0.0  # a correct Jacobian, a buggy one, nothing
    return {"root": root, "totals": totals, "records": records_dir(root, A)}


def _copy(template: Path, destination: Path) -> Path:
    root = destination / "course"
    shutil.copytree(template, root, symlinks=True)
    return root


def fresh_course(template: Path, tmp_path: Path, baseline: dict | None = None, complete: bool = False) -> Path:
    """A copy of the ungraded class; with ``baseline``, the physics already done (its grade records copied).

    ``complete``: the whole baseline (gradebook and the run's state as well): a class graded to the end.
    """
    if complete:
        root = tmp_path / "course"
        shutil.copytree(baseline["root"], root, symlinks=True)
        return root
    root = _copy(template, tmp_path)
    if baseline is not None:
        shutil.copytree(baseline["records"], records_dir(root, A))
    return root


# -- running the command -----------------------------------------------------------------------------------------


RUNS: list[Run] = []  # every run a case started: one still going when its case ends is killed


@pytest.fixture(autouse=True)
def no_run_outlives_its_case():
    yield
    while RUNS:
        run = RUNS.pop()
        if run.process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(run.pid, signal.SIGKILL)
            run.process.wait()


class Run:
    """``forcelab autograde`` on a course, as its own process group; its stderr goes to a file.

    Feedback and exports are left out unless ``feedback`` (the cases are about the gradebook).
    """

    def __init__(self, root: Path, *arguments: str, wrapper: tuple[str, ...] = (), feedback: bool = False):
        self.root = root
        self.log_path = root.parent / f"run-{time.monotonic_ns()}.log"
        self.before = venv_processes()
        script = Path(sys.executable).parent / "forcelab"
        command = [str(script), "autograde", "--course", str(root), *arguments]
        if not feedback:
            command += ["--no-feedback", "--no-export"]
        with open(self.log_path, "w") as log:
            self.process = subprocess.Popen(
                [*wrapper, *command], stdout=subprocess.DEVNULL, stderr=log, start_new_session=True
            )
        self.pid = self.process.pid
        RUNS.append(self)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def lines(self) -> list[str]:
        """The lines of its stderr (a progress bar's carriage returns end a line too)."""
        return [line.strip() for line in re.split(r"[\r\n]", self.log()) if line.strip()]

    @property
    def returncode(self) -> int | None:
        return self.process.poll()

    def wait(self, timeout: float) -> int:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.pid, signal.SIGKILL)
            self.process.wait()
            pytest.fail(f"forcelab autograde did not end within {timeout:g} s:\n{self.log()[-3000:]}")

    def wait_for(self, what: str, happened, timeout: float = EVENT_TIMEOUT):
        """Poll until ``happened()`` is true (returns its value); fail if the run ends first."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = happened()
            if value:
                return value
            if self.process.poll() is not None:
                pytest.fail(f"the run ended (exit {self.returncode}) before {what}:\n{self.log()[-3000:]}")
            time.sleep(0.02)
        pytest.fail(f"no {what} within {timeout:g} s:\n{self.log()[-3000:]}")

    def signal(self, number: int, group: bool = False) -> float:
        """Send a signal to the run (or, as a terminal's Ctrl-C does, to its whole process group); the time sent."""
        (os.killpg if group else os.kill)(self.pid, number)
        return time.monotonic()


def rerun(root: Path, *arguments: str, feedback: bool = False) -> Run:
    """The instructor's next run, to its end: it must succeed."""
    run = Run(root, "-j", "2", *arguments, feedback=feedback)
    run.wait(timeout=600)
    assert run.returncode == 0, run.log()[-3000:]
    assert "Traceback" not in run.log()
    return run


# -- observable events ---------------------------------------------------------------------------------------------


def record_files(root: Path) -> list[Path]:
    folder = records_dir(root, A)
    return sorted(folder.glob("*.json")) if folder.is_dir() else []


def done_in_gradebook(root: Path) -> list[str]:
    """The students whose gradebook step the run has finished (its state file)."""
    try:
        return sorted(json.loads((root / ".forcelab" / "state" / f"{A}.json").read_text()))
    except (OSError, json.JSONDecodeError):
        return []


def submissions_in_gradebook(root: Path) -> list[str]:
    """The students with a submission row in the gradebook (written first, before the grades)."""
    try:
        with sqlite3.connect(f"file:{root / 'gradebook.db'}?mode=ro", uri=True, timeout=5.0) as connection:
            rows = connection.execute(
                "SELECT student_id FROM submitted_assignment JOIN assignment "
                "ON submitted_assignment.assignment_id = assignment.id WHERE assignment.name = ?",
                (A,),
            ).fetchall()
    except sqlite3.Error:
        return []
    return sorted(row[0] for row in rows)


# -- what every case checks ----------------------------------------------------------------------------------------


def gradebook_totals(root: Path) -> dict[str, float]:
    """{student: total score}; each student must have exactly one submission of the lab."""
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}", "forcelab") as gradebook:
        submissions = gradebook.find_assignment(A).submissions
        students = [s.student.id for s in submissions]
        assert len(students) == len(set(students)), f"a student graded twice: {sorted(students)}"
        return {s.student.id: s.score for s in submissions}


def _proc_stat(pid: int) -> tuple[str, int, int] | None:
    """(state, process group, parent) of a process, or None if it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()
    return fields[0], int(fields[2]), int(fields[1])


def descendants(pid: int) -> list[int]:
    """The live processes under ``pid`` (children, theirs, ...)."""
    children = {int(e.name): _proc_stat(int(e.name)) for e in Path("/proc").iterdir() if e.name.isdigit()}
    found, frontier = [], [pid]
    while frontier:
        parent = frontier.pop()
        for child, stat in children.items():
            if stat and stat[2] == parent and stat[0] not in "ZX":
                found.append(child)
                frontier.append(child)
    return found


def venv_processes() -> dict[int, str]:
    """{pid: command line} of every live process running the project's virtual environment, except this one."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:
            continue
        stat = _proc_stat(int(entry.name))
        if stat and stat[0] not in "ZX" and str(VENV) in command:
            found[int(entry.name)] = command
    return found


def run_leftovers(run: Run, before: dict[int, str], others: tuple[int, ...] = ()) -> dict[int, str]:
    """The run's processes still alive: in its process group, or new processes of the virtual environment.

    ``others``: processes that are not the run's (a Dask cluster's), whose descendants are theirs too.
    """
    left = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            stat = _proc_stat(int(entry.name))
            if stat and stat[0] not in "ZX" and stat[1] == run.pid:
                left[int(entry.name)] = f"in the run's process group: {(entry / 'cmdline').read_bytes()[:200]!r}"
    theirs = {child for pid in others for child in descendants(pid)}
    for pid, command in venv_processes().items():
        if pid not in before and pid not in theirs:
            left.setdefault(pid, f"a new process of the virtual environment: {command[:200]}")
    return left


def assert_no_process_left(run: Run, before: dict[int, str], others: tuple[int, ...] = ()) -> None:
    deadline = time.monotonic() + STOP_TIMEOUT
    while (left := run_leftovers(run, before, others)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not left, f"processes of the run are still running: {left}"


def assert_records_whole(root: Path, temporaries_allowed: bool = False) -> None:
    """Every grade record reads back whole for its submission; no temporary file is left (unless allowed)."""
    folder = records_dir(root, A)
    for path in sorted(folder.glob("*.json")):
        student = path.stem
        assert records.load(folder, student, root / "submitted" / student / A) is not None, f"corrupt record {path}"
    leftovers = sorted(p.name for p in folder.iterdir() if p.suffix != ".json")
    assert temporaries_allowed or not leftovers, f"temporary files left in the records folder: {leftovers}"


def assert_recovered(root: Path, baseline: dict, runs: list[Run], before: dict[int, str]) -> None:
    """The three guarantees of every case (see the module's docstring)."""
    assert gradebook_totals(root) == pytest.approx(baseline["totals"])
    for run in runs:
        assert_no_process_left(run, before)
    assert_records_whole(root)
    assert sorted(done_in_gradebook(root)) == sorted(STUDENTS)


def assert_stopped_cleanly(run: Run, sent: float) -> None:
    """Exit 130 within a few seconds, one line saying how far it got, no traceback."""
    run.wait(timeout=60)
    stopped_after = time.monotonic() - sent
    assert run.returncode == 130, run.log()[-3000:]
    assert stopped_after < STOP_TIMEOUT, f"the run took {stopped_after:.1f} s to stop"
    assert "Traceback" not in run.log(), run.log()[-3000:]
    assert INTERRUPTED.match(run.lines()[-1]), run.lines()[-1]


# -- the cases -----------------------------------------------------------------------------------------------------


def test_kill_9_in_the_physics_phase_leaves_nothing_running_and_the_rerun_completes(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path)
    before = venv_processes()
    run = Run(root, "-j", "2")
    run.wait_for("a first grade record", lambda: record_files(root))
    run.signal(signal.SIGKILL)  # the run's process only: its workers must go by themselves
    run.wait(timeout=60)
    assert_no_process_left(run, before)
    written = len(record_files(root))
    assert written < len(STUDENTS), "the kill came too late to test anything"
    assert_records_whole(root, temporaries_allowed=True)  # a killed writer's temporary file is no record
    again = rerun(root)
    assert f"{written} already graded" in again.log()
    assert_recovered(root, baseline, [run, again], before)


def test_kill_9_while_a_students_gradebook_rows_are_half_written_is_redone_once(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path, baseline)
    before = venv_processes()
    run = Run(root, "-j", "2")

    def half_written():  # a student's submission row is in the gradebook, their gradebook step not finished
        return set(submissions_in_gradebook(root)) - set(done_in_gradebook(root))

    caught = run.wait_for("a student's gradebook rows being written", half_written)
    run.signal(signal.SIGKILL)
    run.wait(timeout=60)
    assert_no_process_left(run, before)
    assert caught - set(done_in_gradebook(root)), "the student caught half-way was marked done"
    again = rerun(root)
    assert "3 already graded" in again.log()  # the physics is not done again
    assert_recovered(root, baseline, [run, again], before)


def test_kill_9_in_the_feedback_phase_and_the_rerun_writes_all_feedback(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path, baseline)
    before = venv_processes()
    run = Run(root, "-j", "2", feedback=True)
    run.wait_for("a first feedback file", lambda: list((root / "feedback").glob(f"*/{A}/*.html")))
    run.signal(signal.SIGKILL)
    run.wait(timeout=60)
    assert_no_process_left(run, before)
    again = rerun(root, feedback=True)
    assert_recovered(root, baseline, [run, again], before)
    for student in STUDENTS:
        pages = sorted((root / "feedback" / student / A).glob("*.html"))
        assert len(pages) == len(list((root / "release" / A).glob("*.ipynb"))), student
        for page in pages:
            assert page.read_text().rstrip().endswith("</html>"), f"half-written feedback {page}"


@pytest.mark.parametrize(
    "stop, group",
    [(signal.SIGTERM, False), (signal.SIGINT, True)],
    ids=["SIGTERM to the run", "SIGINT to its process group (Ctrl-C)"],
)
def test_an_interrupt_stops_the_run_in_seconds_with_one_line_and_the_rerun_resumes(
    template, baseline, tmp_path, stop, group
):
    root = fresh_course(template, tmp_path)
    before = venv_processes()
    run = Run(root, "-j", "2")
    run.wait_for("a first grade record", lambda: record_files(root))
    sent = run.signal(stop, group=group)
    assert_stopped_cleanly(run, sent)
    assert_no_process_left(run, before)
    done = int(INTERRUPTED.match(run.lines()[-1]).group(1))
    assert done == len(record_files(root)) < len(STUDENTS)
    assert "leaked" not in run.log()  # the workers were stopped, not abandoned
    again = rerun(root)
    assert f"{done} already graded" in again.log()
    assert_recovered(root, baseline, [run, again], before)


def test_a_truncated_record_and_a_killed_writers_temporary_file_are_graded_again(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path, baseline, complete=True)
    before = venv_processes()
    path = records.record_path(records_dir(root, A), "ben")
    text = path.read_text()
    path.write_text(text[: len(text) // 2])  # a record cut short (a disk error, a copy that did not finish)
    (path.parent / ".dee.json.k1ll3d.tmp").write_text(text[:100])  # what a writer killed mid-write leaves
    again = rerun(root)
    assert "2 already graded; grading 1" in again.log()
    assert records.load(records_dir(root, A), "ben")["grade"]["total"] == pytest.approx(baseline["totals"]["ben"])
    assert_recovered(root, baseline, [again], before)


def _lock_gradebook(root: Path) -> subprocess.Popen:
    """Another program holding the SQLite gradebook in a write transaction until its stdin closes."""
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sqlite3, sys\n"
            f"connection = sqlite3.connect({str(root / 'gradebook.db')!r}, isolation_level=None)\n"
            "connection.execute('BEGIN EXCLUSIVE')\n"
            "print('locked', flush=True)\n"
            "sys.stdin.read()\n",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert holder.stdout.readline().strip() == "locked"
    return holder


def _unlock(holder: subprocess.Popen) -> None:
    holder.stdin.close()
    holder.wait(timeout=30)


def test_a_gradebook_locked_by_another_program_is_waited_for_then_given_up_losing_nothing(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path, baseline)
    before = venv_processes()
    holder = _lock_gradebook(root)
    try:
        gave_up = Run(root, "-j", "2", "--gradebook-wait", "2")
        gave_up.wait(timeout=120)
        assert gave_up.returncode == 2, gave_up.log()[-3000:]
        assert "Traceback" not in gave_up.log()
        assert any(f"the gradebook {root / 'gradebook.db'} is locked" in line for line in gave_up.lines())
        assert "stayed locked by another program for 2 s" in gave_up.lines()[-1]
        assert done_in_gradebook(root) == []
        assert_records_whole(root)
        waits = Run(root, "-j", "2", "--gradebook-wait", "300")
        waits.wait_for("the message that it waits", lambda: "is locked by another program" in waits.log())
    finally:
        _unlock(holder)
    waits.wait(timeout=600)
    assert waits.returncode == 0, waits.log()[-3000:]
    assert "the gradebook is free again" in waits.log()
    assert_recovered(root, baseline, [gave_up, waits], before)


@pytest.fixture
def tiny_tmpfs():
    """Mount tmpfs file systems of a given size (the test runs as root); unmounted afterwards."""
    mounted = []

    def mount(where: Path, size_bytes: int) -> Path:
        where.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={size_bytes}", "tmpfs", str(where)], capture_output=True, text=True
        )
        if done.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {done.stderr.strip()}")
        mounted.append(where)
        return where

    yield mount
    for where in reversed(mounted):
        subprocess.run(["umount", "-l", str(where)], check=False)


PAGE = 4096  # [B] tmpfs counts whole pages


def test_a_full_records_folder_stops_the_run_naming_it_and_the_rerun_completes(
    template, baseline, tmp_path, tiny_tmpfs
):
    root = fresh_course(template, tmp_path)
    folder = records_dir(root, A)
    sizes = {p.stem: p.stat().st_size for p in record_files(baseline["root"])}
    first, second = sorted(STUDENTS)[:2]  # -j 1 grades in this order
    pages = -(-sizes[first] // PAGE) + 1  # room for the first record (and its temporary file), not the second
    assert sizes[second] > PAGE, "the second record must not fit in the page to spare"
    tiny_tmpfs(folder, pages * PAGE)
    before = venv_processes()
    full = Run(root, "-j", "1")
    full.wait(timeout=300)
    assert full.returncode == 2, full.log()[-3000:]
    assert "Traceback" not in full.log()
    assert f"no space left in {folder}" in full.lines()[-1]
    assert [p.stem for p in record_files(root)] == [first]
    assert_records_whole(root)
    subprocess.run(["mount", "-o", "remount,size=64m", str(folder)], check=True)  # the instructor frees space
    again = rerun(root)
    assert "1 already graded" in again.log()
    assert_recovered(root, baseline, [full, again], before)


def test_an_unreadable_submission_is_not_graded_the_others_are_and_the_rerun_grades_it(template, baseline, tmp_path):
    root = fresh_course(template, tmp_path, baseline)
    records.record_path(records_dir(root, A), "ada").unlink()  # a readable student still to grade
    folder = root / "submitted" / "dee" / A
    folder.chmod(0)
    # as root, permissions do not stop reading: run without the capabilities that let root read anything
    as_user = ("setpriv", "--bounding-set", "-dac_override,-dac_read_search", "--") if os.geteuid() == 0 else ()
    if as_user and shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv (util-linux): cannot make a folder unreadable")
    before = venv_processes()
    try:
        partial = Run(root, "-j", "2", wrapper=as_user)
        partial.wait(timeout=600)
    finally:
        folder.chmod(0o755)
    assert partial.returncode == 1, partial.log()[-3000:]
    assert "Traceback" not in partial.log()
    assert any(f"dee: cannot read {folder} (Permission denied)" in line for line in partial.lines())
    assert "1 of the submissions are not in the gradebook: dee" in partial.log()
    assert sorted(done_in_gradebook(root)) == ["ada", "ben"]
    assert records.load(records_dir(root, A), "dee") is not None  # the baseline's record, kept
    again = rerun(root)
    assert "3 already graded" in again.log()
    assert_recovered(root, baseline, [partial, again], before)


@pytest.mark.parametrize("jobs", ["0", "-3", "two", "1.5"])
def test_bad_worker_counts_are_refused_at_once_changing_nothing(template, tmp_path, jobs):
    root = fresh_course(template, tmp_path)
    refused = subprocess.run(
        [str(Path(sys.executable).parent / "forcelab"), "autograde", "--course", str(root), "-j", jobs],
        capture_output=True,
        text=True,
    )
    assert refused.returncode == 2
    assert "argument -j/--jobs: must be" in refused.stderr and "Traceback" not in refused.stderr
    assert not (root / ".forcelab").exists()


def test_the_library_refuses_bad_option_values(template):
    with pytest.raises(course.CourseError, match="at least 1, not 0"):
        course.autograde(template, A, jobs=0)
    with pytest.raises(course.CourseError, match="0 s or more"):
        course.autograde(template, A, gradebook_wait=-1)


def test_nbgrader_failing_for_one_student_is_reported_by_name_and_the_fixed_submission_is_graded_once(
    template, tmp_path
):
    root = fresh_course(template, tmp_path)
    folder = root / "submitted" / "eve" / A
    shutil.copytree(root / "submitted" / "ada" / A, folder)
    for name in set(p.name for p in folder.glob("*.ipynb")) - {"02_jacobian.ipynb"}:
        (folder / name).unlink()  # she handed in the Jacobian notebook only
    notebook = nbformat.read(folder / "02_jacobian.ipynb", as_version=4)
    broken = nbformat.v4.new_code_cell("x = 1", metadata={"nbgrader": {"schema_version": 3, "solution": True}})
    notebook.cells.append(broken)  # nbgrader metadata without a grade_id: nbgrader refuses the notebook
    nbformat.write(notebook, folder / "02_jacobian.ipynb")
    before = venv_processes()
    failing = Run(root, "-j", "1", "--student", "eve")
    failing.wait(timeout=600)
    assert failing.returncode == 1, failing.log()[-3000:]
    assert "Traceback" not in failing.log()
    assert any(line.startswith("eve: nbgrader autograde failed on 02_jacobian.ipynb") for line in failing.lines())
    assert "1 of the submissions are not in the gradebook: eve" in failing.log()
    assert done_in_gradebook(root) == []
    assert_no_process_left(failing, before)
    notebook.cells.remove(broken)  # the instructor repairs the notebook
    nbformat.write(notebook, folder / "02_jacobian.ipynb")
    fixed = rerun(root, "--student", "eve")
    eve = records.load(records_dir(root, A), "eve")["grade"]["total"]
    assert eve > 0 and gradebook_totals(root) == {"eve": pytest.approx(eve)}
    assert done_in_gradebook(root) == ["eve"]
    assert_no_process_left(fixed, before)
    assert_records_whole(root)


def test_a_dask_worker_killed_mid_submission_loses_nothing_and_leaves_no_grading_behind(template, baseline, tmp_path):
    from grader import cluster as cluster_module

    root = fresh_course(template, tmp_path)
    with cluster_module.LocalCluster(tmp_path / "dask", workers=2) as cluster:
        cluster.wait_for_workers(2)
        before = venv_processes()  # the cluster's own processes are not the run's
        run = Run(root, "--scheduler", cluster.address)
        victim = cluster.workers[0]

        def grading_on_victim():  # the grading subprocess a Dask task runs (python -m grader.cluster)
            return [pid for pid in descendants(victim.pid) if "grader.cluster" in venv_processes().get(pid, "")]

        orphans = run.wait_for("the first worker grading a submission", grading_on_victim)
        orphans = [*orphans, *(child for pid in orphans for child in descendants(pid))]  # its student processes
        cluster.kill(victim)  # the worker and its nanny, by their process group
        run.wait(timeout=900)
        assert run.returncode == 0, run.log()[-3000:]
        assert "Traceback" not in run.log()
        assert not [pid for pid in orphans if _proc_stat(pid) and _proc_stat(pid)[0] not in "ZX"], "grading went on"
        steps = re.findall(r"(\w+): [\d.]+/100", run.log())
        assert sorted(steps) == sorted(STUDENTS), "a submission graded twice or not at all"
        assert_recovered(root, baseline, [run], before)


def test_a_lost_dask_scheduler_stops_the_run_with_a_message_and_the_rerun_resumes(template, baseline, tmp_path):
    from grader import cluster as cluster_module

    root = fresh_course(template, tmp_path)
    with cluster_module.LocalCluster(tmp_path / "dask", workers=2) as cluster:
        cluster.wait_for_workers(2)
        before = venv_processes()
        lost = Run(root, "--scheduler", cluster.address)
        lost.wait_for("a first grade record", lambda: record_files(root))
        cluster.kill(cluster.scheduler)
        lost.wait(timeout=120)
        assert lost.returncode == 2, lost.log()[-3000:]
        assert "Traceback" not in lost.log()
        assert f"lost the Dask scheduler {cluster.address}" in lost.lines()[-1]
        assert_no_process_left(lost, before, others=tuple(worker.pid for worker in cluster.workers))
        kept = len(record_files(root))
        assert_records_whole(root)
    again = rerun(root)  # here, without the cluster
    assert f"{kept} already graded" in again.log()
    assert_recovered(root, baseline, [again], before)
