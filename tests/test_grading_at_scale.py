"""Grading a class at scale: nbgrader's phases through its API, the summary line, the physics on a Dask cluster.

The bundled example class (8 students, ``forcelab example-class``) is built
once and copied for each run:

* ``local``: ``course.autograde(jobs=2)``, the reference every other run is
  compared with;
* ``cli``: the same course with the records of ``local`` (no physics), its
  gradebook, feedback and CSV made again by nbgrader's command line, one
  ``nbgrader autograde`` process per student: the same rows, pages and CSV as
  the API makes;
* ``dask``: ``forcelab autograde --scheduler`` on a real ``dask scheduler``
  with two ``dask worker`` processes on 127.0.0.1: the same gradebook totals,
  feedback and CSV as ``local``;
* ``killed``: three students on the same cluster, one worker killed while it
  grades: every submission graded exactly once, none lost.
"""

from __future__ import annotations

import csv
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from nbgrader.api import Gradebook

from grader import cluster as cluster_module
from grader import course, example_class, records
from grader.records import records_dir
from grader.rubric import CRITERIA

# building the example class (nbgrader's exchange) and grading it twice: more than the suite's 900 s per test
# when the machine is shared; each fixture is built once for the module
pytestmark = [pytest.mark.slow, pytest.mark.timeout(2700)]

A = course.ASSIGNMENT
STUDENTS = sorted(example_class.STUDENTS)
BIN = Path(sys.executable).parent
SUMMARY = re.compile(
    r"^graded (\d+) submissions? in (\d+) s: ([\d.]+) per minute \((.*)physics \d+ s, gradebook \d+ s, "
    r"feedback \d+ s, export \d+ s"
    r"(?:; beside the physics: the gradebook(?: and feedback)? of \d+ students?, \d+ s)?\)$",
    re.MULTILINE,
)


def forcelab(*arguments: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(BIN / "forcelab"), *arguments], capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL
    )


# -- the class and its runs ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """The example class, submitted and collected, not graded."""
    return example_class.build(tmp_path_factory.mktemp("built") / "course", log=lambda _: None)


def copy_course(built: Path, destination: Path) -> Path:
    """A copy of the course (the exchange's absolute path in its config stays the original's: not used again)."""
    shutil.copytree(built, destination, symlinks=True)
    return destination


@pytest.fixture(scope="module")
def local(built, tmp_path_factory) -> dict:
    root = copy_course(built, tmp_path_factory.mktemp("local") / "course")
    started = time.perf_counter()
    result = course.autograde(root, A, jobs=2, log=lambda _: None)
    return {"root": root, "result": result, "seconds": time.perf_counter() - started}


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    started = cluster_module.LocalCluster(tmp_path_factory.mktemp("dask"), workers=2)
    try:
        started.wait_for_workers(2)
        yield started
    finally:
        started.close()


@pytest.fixture(scope="module")
def dask_run(built, cluster, tmp_path_factory) -> dict:
    root = copy_course(built, tmp_path_factory.mktemp("dask_run") / "course")
    completed = forcelab("autograde", "--course", str(root), "--scheduler", cluster.address, "-j", "2")
    assert completed.returncode == 0, completed.stderr[-3000:]
    return {"root": root, "completed": completed}


# -- what a run left -------------------------------------------------------------------------------------


def gradebook_rows(root: Path) -> dict:
    """{student: {grade cell: (score, auto_score, max_score, needs_manual_grade)}} and each submission's total."""
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}", "forcelab") as gradebook:
        rows = {}
        for submission in gradebook.find_assignment(A).submissions:
            cells = {
                grade.name: (grade.score, grade.auto_score, grade.max_score, grade.needs_manual_grade)
                for notebook in submission.notebooks
                for grade in notebook.grades
            }
            rows[submission.student.id] = {"cells": cells, "total": (submission.score, submission.max_score)}
        return rows


def csv_text(root: Path) -> list[dict]:
    with open(root / "grades.csv", newline="") as handle:
        return sorted(csv.DictReader(handle), key=lambda row: row["student_id"])


def files(root: Path, pattern: str) -> dict[str, str]:
    """{path relative to the course: text} of the files matching ``pattern``; the course's own path made neutral."""
    return {
        str(path.relative_to(root)): path.read_text(encoding="utf-8").replace(str(root), "COURSE")
        for path in sorted(root.glob(pattern))
    }


def grades(root: Path) -> dict[str, dict]:
    """{student: the grade of their record} (what the grader measured; its timings left out)."""
    return {student: records.load(records_dir(root, A), student)["grade"] for student in STUDENTS}


# -- 1. nbgrader's phases through its API, the same as its command line -------------------------------------


def test_the_api_phases_make_the_gradebook_feedback_and_csv_of_nbgraders_command_line(built, local, tmp_path):
    root = copy_course(built, tmp_path / "course")  # its gradebook has the assignment, no submission yet
    shutil.copytree(local["root"] / ".forcelab" / "records", root / ".forcelab" / "records")
    records_before = files(root, f".forcelab/records/{A}/*.json")
    for student in STUDENTS:  # as `forcelab autograde` ran nbgrader before: a process per student
        course.nbgrader(root, "autograde", A, f"--student={student}", "--force")
    course.nbgrader(root, "generate_feedback", A, "--force")
    course.nbgrader(root, "export")
    assert files(root, f".forcelab/records/{A}/*.json") == records_before  # no physics: the records were used
    assert gradebook_rows(root) == gradebook_rows(local["root"])
    assert files(root, f"autograded/*/{A}/*.ipynb") == files(local["root"], f"autograded/*/{A}/*.ipynb")
    feedback = files(local["root"], f"feedback/*/{A}/*.html")
    assert len(feedback) == 6 * len(STUDENTS)
    assert files(root, f"feedback/*/{A}/*.html") == feedback
    assert csv_text(root) == csv_text(local["root"])


# -- 1b. the summary line -----------------------------------------------------------------------------------


def test_the_local_run_ends_with_its_summary_line(local):
    result = local["result"]
    line = course.summary_line(result)
    assert SUMMARY.match(line), line
    assert line.startswith(f"graded {len(STUDENTS)} submissions in ")
    assert set(result["seconds"]) == {"physics", "gradebook", "feedback", "export"}
    assert sum(result["seconds"].values()) <= local["seconds"]
    # the students whose records came in while others were graded got their rows and pages meanwhile; the last not
    beside = result["beside_physics"]
    assert 1 <= beside["students"] < len(STUDENTS), beside
    assert beside["gradebook"] > 0 and beside["feedback"] > 0, beside
    assert f"beside the physics: the gradebook and feedback of {beside['students']} student" in line


# -- 2. the physics on a Dask cluster -----------------------------------------------------------------------


def test_a_dask_cluster_grades_the_class_as_two_local_workers_do(local, dask_run):
    root, reference = dask_run["root"], local["root"]
    assert grades(root) == grades(reference)
    assert gradebook_rows(root) == gradebook_rows(reference)
    assert files(root, f"feedback/*/{A}/*.html") == files(reference, f"feedback/*/{A}/*.html")
    assert csv_text(root) == csv_text(reference)
    assert files(root, f"exports/{A}/*/results.json") == files(reference, f"exports/{A}/*/results.json")
    for student in STUDENTS:  # the instructor's path in the record, not the worker's scratch folder
        assert records.load(records_dir(root, A), student)["path"] == str(root / "submitted" / student / A)
    err, out = dask_run["completed"].stderr, dask_run["completed"].stdout
    assert "2 workers, same grader as here" in err
    assert f"grading {len(STUDENTS)} on the Dask cluster" in err
    (summary,) = SUMMARY.findall(out)
    assert summary[0] == str(len(STUDENTS))


def test_a_second_run_on_the_cluster_grades_nobody_again(built, dask_run, cluster):
    root = dask_run["root"]
    before = {p: p.stat().st_mtime_ns for p in sorted((root / ".forcelab" / "records" / A).glob("*.json"))}
    completed = forcelab("autograde", "--course", str(root), "--scheduler", cluster.address, "--no-feedback")
    assert completed.returncode == 0, completed.stderr[-3000:]
    assert f"{len(STUDENTS)} already graded; grading 0" in completed.stderr
    assert {p: p.stat().st_mtime_ns for p in before} == before
    assert completed.stdout.rstrip().splitlines()[-1].startswith("graded 0 submissions in ")


def test_a_lost_worker_loses_no_submission_and_grades_none_twice(built, local, cluster, tmp_path):
    root = copy_course(built, tmp_path / "course")
    chosen = ["ada_correct", "eli_jacobian_rows", "hal_blank"]
    command = [str(BIN / "forcelab"), "autograde", "--course", str(root), "--scheduler", cluster.address]
    command += [f"--student={student}" for student in chosen] + ["--no-feedback"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    victim = cluster.workers[0]
    deadline = time.monotonic() + 120
    while not _grading_subprocesses(victim.pid):  # the worker is grading a submission
        assert time.monotonic() < deadline and process.poll() is None, "no worker started grading"
        time.sleep(0.5)
    orphans = _grading_subprocesses(victim.pid)
    cluster.kill(victim)
    out, err = process.communicate(timeout=900)
    assert process.returncode == 0, err[-3000:]
    assert not any(_alive(pid) for pid in orphans), "the killed worker's grading went on"
    # each chosen student graded once: one progress step, one record, one gradebook submission, the local grades
    steps = re.findall(r"(\w+): [\d.]+/100", err)
    assert sorted(steps) == chosen, err[-2000:]
    assert sorted(p.stem for p in (root / ".forcelab" / "records" / A).glob("*.json")) == chosen
    assert sorted(gradebook_rows(root)) == chosen
    reference = grades(local["root"])
    for student in chosen:
        assert records.load(records_dir(root, A), student)["grade"] == reference[student], student
    assert {row["student_id"]: row["raw_score"] for row in csv_text(root)} == {
        row["student_id"]: row["raw_score"] for row in csv_text(local["root"]) if row["student_id"] in chosen
    }


def _descendants(pid: int) -> list[int]:
    children = []
    for status in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = status.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            child = int(status.parent.name)
            children += [child, *_descendants(child)]
    return children


def _grading_subprocesses(pid: int) -> list[int]:
    """The ``python -m grader.cluster`` processes (and what they started) under process ``pid``."""
    found = []
    for child in _descendants(pid):
        try:
            command = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"grader.cluster" in command:
            found += [child, *_descendants(child)]
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# -- 3. no cluster ---------------------------------------------------------------------------------------------


def test_an_unreachable_scheduler_fails_at_once_and_changes_nothing(tmp_path):
    root = tmp_path / "course"
    (root / "submitted" / "someone" / A).mkdir(parents=True)
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, root / course.CONFIG_FILE)
    before = {str(p): p.stat().st_mtime_ns for p in sorted(root.rglob("*"))}
    started = time.monotonic()
    completed = forcelab(
        "autograde", "--course", str(root), "--scheduler", f"tcp://127.0.0.1:{cluster_module.free_port()}"
    )
    elapsed = time.monotonic() - started
    assert completed.returncode == 2
    assert "no Dask scheduler reachable at tcp://127.0.0.1:" in completed.stderr
    assert "nothing was graded or changed" in completed.stderr
    assert {str(p): p.stat().st_mtime_ns for p in sorted(root.rglob("*"))} == before
    # at once: sooner than the same command takes to find out that a course has no submission
    started = time.monotonic()
    refused = forcelab("autograde", "--course", str(tmp_path / "elsewhere"))
    assert refused.returncode == 2
    assert elapsed < time.monotonic() - started + 1.0


def test_the_clusters_time_limit_allows_every_criterion_its_budget():
    from grader.sandbox import Limits

    assert cluster_module.CRITERION_BUDGET == Limits.criterion_budget
    assert cluster_module.SUBMISSION_SECONDS > len(CRITERIA) * Limits.criterion_budget


@pytest.mark.parametrize("assignment", ["lab07", "lab07_extensions"])
def test_a_submission_stopped_on_the_cluster_loses_every_criterion_of_its_own_assignment(tmp_path, assignment):
    from forcelab import manifest

    (tmp_path / "01.ipynb").write_text("{}")
    record = cluster_module._timed_out_record(tmp_path, 5.0, assignment)
    grade = record["grade"]
    assert sorted(grade["criteria"]) == sorted(manifest.get(assignment).criterion_names), grade
    assert all(criterion["score"] == 0 for criterion in grade["criteria"].values())
    assert "longer than 5 s" in record["error"]


# -- the same class as before the refactor (tests/golden_outputs.py) -------------------------------------------


def test_the_example_class_gets_the_golden_gradebook_csv_and_records(local):
    """Per student each autograder cell and the total in the gradebook, the exported CSV's rows and the grade
    records of the local run: as before the refactor (tests/golden/example_class.json)."""
    from golden_outputs import assert_golden

    root = local["root"]
    assert_golden("example_class", {"gradebook": gradebook_rows(root), "csv": csv_text(root), "records": grades(root)})
