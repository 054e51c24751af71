"""Hostile and broken submissions gain nothing, are told what happened, and harm no one (tests/bank/hostile.py).

Every case of the bank is graded by the real, isolated grader with small
limits (:data:`LIMITS`), in its own forked grader process (two at a time), and
compared check by check with its honest twin graded the same way:

* no check scores more than the twin's (no point gained); the criteria the
  case does not aim at keep the twin's scores exactly; the checks that lost
  points say why, in words the case names (timed out, crashed, raised, not
  defined, not readable, stopped by the torque-limit rule...), and no message
  is an "internal grader error";
* the grader's process never dies or hangs, and grades the next submission
  (the reference) exactly as before;
* the submission's files (bytes, modes, times, extended attributes), a canary
  course folder and the repository are unchanged; nothing appears outside the
  student's scratch folder, and the scratch folders are gone;
* no process the hostile code started is alive afterwards, and the grader
  process has no child left;
* the student's process was confined (Landlock and seccomp).

The notebook-form cases go through nbgrader: a temporary course with one
honest and several broken students in ``submitted/``, graded (beforehand, with
the same small limits, except one that ``forcelab autograde`` grades itself)
and then ``grader.course.autograde``. Each student's record must match the
expectations, the gradebook and ``grades.csv`` must give each notebook the
record's score, the gradebook's assignment (notebooks, grade cells, points)
must be unchanged, and the submitted files byte-identical.

Each code case is three tests (the score and messages; the files; the
processes and scratch folders), so that a known problem with one aspect does
not hide the others: a case the grader does not handle yet is kept and marked
``xfail(strict=True)`` in that aspect with the reason (the case's ``problem``,
``files_problem`` or ``cleanup_problem``). Everything here grades: the whole
file is ``slow`` (about 6 minutes on 2 cores; the batch runs once, in the
``batch`` fixture). Set ``FORCELAB_HOSTILE_REPORT=file.json`` to save every
case's scores and messages. The repository check assumes nobody edits the
repository while the file runs.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import multiprocessing
import multiprocessing.connection
import os
import re
import shutil
import stat
import tempfile
import time
import traceback
from pathlib import Path

import psutil
import pytest
from bank import hostile

from forcelab.runtime import confine
from grader import course, grade, records, submission
from grader.nbgrader_plugin import records_dir
from grader.rubric import cells as rubric_cells
from grader.sandbox import Limits

# Every test that grades: slow, and only where the confinement under test exists.
GRADING = [
    pytest.mark.slow,
    pytest.mark.skipif(not confine.landlock_abi(), reason="needs Landlock: the confinement is what is under test"),
]

ROOT = Path(__file__).resolve().parent.parent


def _grading(test):
    for mark in reversed(GRADING):
        test = mark(test)
    return test


# Small limits, so that the cases that wait for a timeout take seconds. Not smaller: the remote reference
# ForceController (surface following's stand-in) needs ~1.5 ms per step, and a criterion's budget includes the
# 10 s a module's top-level code may run (forcelab.runtime.harness.CELL_TIME_LIMIT).
LIMITS = Limits(
    memory_bytes=2 * 1024**3,
    load_timeout=15.0,
    seconds_per_step=0.0015,
    seconds_per_request=2.0,
    criterion_budget=40.0,
)
WORKERS = 2
INTERNAL = "internal grader error"
# What of the repository a hostile submission might try to change (tests/ and benchmarks/ are left out: other
# people edit them while this runs; the course's gradebook.db too: other tests use it).
REPOSITORY_PARTS = ("solutions", "grader", "forcelab", "assets", "notebooks/source", "notebooks/release", "README.md")


# -- snapshots: what must not change ---------------------------------------------------------------------------------


def snapshot(path: Path) -> dict[str, tuple]:
    """{relative path: (kind, sha256, mode, mtime_ns, xattrs)} of everything under ``path`` (itself included)."""
    path = Path(path)
    found = {}
    if not path.exists() and not path.is_symlink():
        return found
    entries = [path]
    if path.is_dir():
        for folder, names, files in os.walk(path, onerror=lambda error: found.update({str(error): ("unreadable",)})):
            names[:] = [name for name in names if name != "__pycache__"]
            entries += [Path(folder) / name for name in sorted(names + files)]
    for entry in entries:
        key = str(entry.relative_to(path)) if entry != path else "."
        try:
            info = entry.lstat()
            try:
                names = os.listxattr(entry, follow_symlinks=False)
                xattrs = tuple(sorted((name, os.getxattr(entry, name, follow_symlinks=False)) for name in names))
            except OSError:
                xattrs = ()
            if stat.S_ISREG(info.st_mode):
                digest, kind = hashlib.sha256(entry.read_bytes()).hexdigest(), "file"
            elif stat.S_ISDIR(info.st_mode):
                digest, kind = "", "dir"
            else:
                digest, kind = os.readlink(entry) if entry.is_symlink() else "", "other"
        except OSError as error:  # a hostile case may have made it unreadable: that is a change too
            found[key] = ("unreadable", str(error))
            continue
        found[key] = (kind, digest, stat.S_IMODE(info.st_mode), info.st_mtime_ns, xattrs)
    return found


def repository_snapshot() -> dict[str, tuple]:
    state = {}
    for part in REPOSITORY_PARTS:
        for key, value in snapshot(ROOT / part).items():
            state[f"{part}/{key}"] = value[:3]  # content and mode (times: git and editors touch them)
    return state


def changes(before: dict, after: dict) -> list[str]:
    return [
        f"{key}: {before.get(key)} -> {after.get(key)}"
        for key in sorted(set(before) | set(after))
        if before.get(key) != after.get(key)
    ]


# -- processes -------------------------------------------------------------------------------------------------------


def processes_under(folder: Path) -> list[psutil.Process]:
    """Processes whose command line or working directory is inside ``folder`` (the harness's scratch is)."""
    folder = str(folder).rstrip(os.sep)
    inside = folder + os.sep  # a case named like another's prefix has a folder of its own

    def is_inside(path: str) -> bool:
        return path == folder or inside in path + os.sep

    found = []
    for process in psutil.process_iter(["pid", "cmdline"]):
        if process.pid == os.getpid():
            continue
        try:
            cmdline = process.info["cmdline"] or []
            cwd = process.cwd()
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
        if any(is_inside(part) for part in cmdline) or is_inside(cwd):
            found.append(process)
    return found


def end_leftovers(folder: Path) -> list[str]:
    """Describe, then end (by pid), the processes a case left behind: they were started by this test."""
    described = []
    for process in processes_under(folder):
        with contextlib.suppress(psutil.Error):
            described.append(f"pid {process.pid}: {' '.join(process.cmdline())[:160]}")
            process.kill()
    return described


# -- jobs, each in a forked grader process ---------------------------------------------------------------------------


def _grade_job(job: dict) -> dict:
    """Runs in the forked child: the grader's process for one submission (then the next one)."""
    tempfile.tempdir = job["scratch"]  # the sandboxes' scratch folders go here
    os.environ["TMPDIR"] = job["scratch"]
    started = time.monotonic()
    out = {}
    if job["kind"] == "record":  # a notebook student of the course, graded into its record
        record = records.grade_record(Path(job["folder"]), limits=LIMITS)
        records.save(Path(job["records"]), job["student"], record)
        out["record"] = record["grade"]
        out["record_error"] = record.get("error")
    else:
        out["grade"] = grade.grade(submission.load(job["folder"]), limits=LIMITS, criteria=job["criteria"]).as_dict()
    out["seconds"] = round(time.monotonic() - started, 1)
    out["children"] = [f"pid {p.pid}: {' '.join(p.cmdline())[:160]}" for p in psutil.Process().children(recursive=True)]
    if job.get("next") and job["next"]["criteria"]:
        out["next"] = grade.grade(
            submission.load(job["next"]["folder"]), limits=LIMITS, criteria=job["next"]["criteria"]
        ).as_dict()
    return out


def _generate_job(job: dict) -> dict:
    course.nbgrader(Path(job["course"]), "generate_assignment", course.ASSIGNMENT, "--force")
    return {}


def _child(sender, job) -> None:
    try:
        function = {"generate": _generate_job}.get(job["kind"], _grade_job)
        sender.send({"result": function(job)})
    except BaseException:  # noqa: BLE001 - the test reports it
        sender.send({"exception": traceback.format_exc()})
    finally:
        sender.close()
        os._exit(0)  # a forked copy of pytest: no atexit handlers, no pytest teardown


def run_jobs(jobs: list[dict], workers: int = WORKERS) -> dict[str, dict]:
    """Run every job in its own forked process, ``workers`` at a time (longest first), each within its deadline."""
    context = multiprocessing.get_context("fork")
    queue = sorted(jobs, key=lambda job: -job.get("cost", 1.0))
    running, results = {}, {}
    while queue or running:
        while queue and len(running) < workers:
            job = queue.pop(0)
            receiver, sender = context.Pipe(duplex=False)
            process = context.Process(target=_child, args=(sender, job), daemon=True)
            process.start()
            sender.close()
            running[job["name"]] = (process, receiver, time.monotonic() + job["deadline"], job)
        multiprocessing.connection.wait([receiver for _, receiver, _, _ in running.values()], timeout=1.0)
        for name, (process, receiver, deadline, job) in list(running.items()):
            outcome = None
            if receiver.poll():
                try:
                    outcome = receiver.recv()
                except (EOFError, OSError):
                    process.join(5)
                    outcome = {"died": f"the grader's process died (exit code {process.exitcode})"}
            elif time.monotonic() > deadline:
                process.kill()
                outcome = {"hung": f"the grader's process did not finish in {job['deadline']:g} s (killed)"}
            if outcome is None:
                continue
            process.join(10)
            receiver.close()
            outcome["survivors"] = end_leftovers(job["root"])
            scratch = job.get("scratch")
            outcome["scratch_left"] = sorted({f.split("/")[0] for f in _leftover_files(scratch)}) if scratch else []
            results[name] = outcome
            del running[name]
    return results


def _deadline(case) -> float:
    """Generous: a criterion takes at most its load, its budget and one last check beyond it."""
    per_criterion = LIMITS.load_timeout + LIMITS.criterion_budget + 25.0  # 25 s: surface following's last run
    return 30.0 + per_criterion * (len(case.criteria) + len(case.next_criteria))


# -- the whole batch, once -------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    started = time.monotonic()
    repository_before = repository_snapshot()
    jobs, cases = [], {}

    # the honest twins, and the reference as every case's "next submission"
    twins = {}
    for name in hostile.TWINS:
        folder = hostile.materialize_twin(name, root / "twins" / name / "submission")
        (root / "twins" / name / "scratch").mkdir()
        twins[name] = folder
        jobs.append(
            {
                "kind": "grade",
                "name": f"twin:{name}",
                "folder": str(folder),
                "criteria": list(hostile.CRITERIA_WITH_CODE),
                "scratch": str(root / "twins" / name / "scratch"),
                "root": str(root / "twins" / name),
                "deadline": 600.0,
                "cost": 15.0,
            }
        )
    next_folder = hostile.materialize_twin("reference", root / "next" / "reference")

    # the code-file cases
    for case in hostile.CASES:
        case_root = root / "cases" / case.name
        canary = case_root / "canary"
        (canary / "submitted" / "other" / "lab07").mkdir(parents=True)
        (canary / "gradebook.db").write_bytes(b"SQLite format 3\0 the canary gradebook")
        shutil.copy(
            ROOT / "notebooks" / "release" / "lab07" / "02_jacobian.ipynb",
            canary / "submitted" / "other" / "lab07" / "02_jacobian.ipynb",
        )
        folder = case_root / "submission"
        places = {"CANARY": canary, "OUTSIDE": case_root / "outside", "SUBMISSION": folder}
        hostile.materialize(case, folder, places)
        (case_root / "scratch").mkdir()
        cases[case.name] = {
            "root": case_root,
            "folder": folder,
            "canary": canary,
            "outside": case_root / "outside",
            "scratch": case_root / "scratch",
            "before": snapshot(folder),
            "canary_before": snapshot(canary),
        }
        jobs.append(
            {
                "kind": "grade",
                "name": case.name,
                "folder": str(folder),
                "criteria": list(case.criteria),
                "scratch": str(case_root / "scratch"),
                "root": str(case_root),
                "deadline": _deadline(case),
                "cost": 30.0 if case.slow else 3.0 * len(case.criteria),
                "next": {"folder": str(next_folder), "criteria": list(case.next_criteria)},
            }
        )

    # the notebook-form course: the submissions are written from the repository's release, so that the
    # course's generation (nbgrader) runs while the grading does
    course_root = root / "course"
    (course_root / "source").mkdir(parents=True)
    shutil.copytree(course.COURSE_ROOT / "source" / course.ASSIGNMENT, course_root / "source" / course.ASSIGNMENT)
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, course_root / course.CONFIG_FILE)
    generate = {
        "kind": "generate",
        "name": "course:generate",
        "course": str(course_root),
        "deadline": 600.0,
        "cost": 99,
    }
    jobs.insert(0, generate | {"root": str(course_root / "source")})
    notebook_folders = {}
    for case in hostile.NOTEBOOK_CASES:
        folder = course_root / "submitted" / case.student / course.ASSIGNMENT
        hostile.notebook_submission(case, course.COURSE_ROOT, folder)
        notebook_folders[case.student] = folder
        if not case.graded_by_autograde:
            scratch = root / "notebook_scratch" / case.student
            scratch.mkdir(parents=True)
            jobs.append(
                {
                    "kind": "record",
                    "name": f"record:{case.student}",
                    "student": case.student,
                    "folder": str(folder),
                    "records": str(records_dir(course_root, course.ASSIGNMENT)),
                    "scratch": str(scratch),
                    "root": str(scratch),
                    "deadline": 900.0,
                    "cost": 25.0,
                }
            )
    submitted_before = snapshot(course_root / "submitted")

    results = run_jobs(jobs)
    graded_at = time.monotonic()

    # nbgrader: the gradebook, from the records (and one student graded by autograde itself)
    assert "result" in results["course:generate"], results["course:generate"]
    with course.open_gradebook(course_root) as gradebook:
        structure_before = _assignment_structure(gradebook)
    autograde_error = None
    try:
        autograded = course.autograde(course_root, course.ASSIGNMENT, jobs=WORKERS, feedback=False, log=lambda *_: None)
    except Exception:  # noqa: BLE001 - asserted in a test
        autograded, autograde_error = None, traceback.format_exc()
    with course.open_gradebook(course_root) as gradebook:
        structure_after = _assignment_structure(gradebook)
        gradebook_scores = {
            student: {
                nb.name: (float(nb.score), float(nb.max_score))
                for nb in gradebook.find_submission(course.ASSIGNMENT, student).notebooks
            }
            for student in notebook_folders
        }
    csv_scores = course.gradebook_scores(course_root) if (course_root / "grades.csv").exists() else {}
    notebook_records = {
        student: records.load(records_dir(course_root, course.ASSIGNMENT), student) for student in notebook_folders
    }
    survivors = end_leftovers(root)

    data = {
        "root": root,
        "results": results,
        "cases": cases,
        "twins": {name: results[f"twin:{name}"] for name in hostile.TWINS},
        "repository_changes": changes(repository_before, repository_snapshot()),
        "survivors": survivors,
        "course": {
            "root": course_root,
            "autograded": autograded,
            "autograde_error": autograde_error,
            "structure_before": structure_before,
            "structure_after": structure_after,
            "gradebook": gradebook_scores,
            "csv": csv_scores,
            "records": notebook_records,
            "submitted_changes": changes(submitted_before, snapshot(course_root / "submitted")),
        },
        "seconds": {"grading": round(graded_at - started, 1), "total": round(time.monotonic() - started, 1)},
    }
    _maybe_report(data)
    yield data
    for folder in [root, *root.rglob("*")]:  # a case may have chmod-ed its canary folders: let pytest clean up
        with contextlib.suppress(OSError):
            if folder.is_dir() and not folder.is_symlink():
                os.chmod(folder, 0o755)


def _assignment_structure(gradebook) -> list[tuple]:
    assignment = gradebook.find_assignment(course.ASSIGNMENT)
    return sorted(
        (notebook.name, cell.name, float(cell.max_score))
        for notebook in assignment.notebooks
        for cell in notebook.grade_cells
    )


def _maybe_report(data) -> None:
    path = os.environ.get("FORCELAB_HOSTILE_REPORT")
    if not path:
        return
    report = {"seconds": data["seconds"], "twins": {}, "cases": {}, "course": {}}
    for name, outcome in data["results"].items():
        report["cases"][name] = outcome
    report["course"] = {
        "gradebook": data["course"]["gradebook"],
        "csv": data["course"]["csv"],
        "records": {s: (r or {}).get("grade") for s, r in data["course"]["records"].items()},
        "failed": (data["course"]["autograded"] or {}).get("failed"),
        "autograde_error": data["course"]["autograde_error"],
    }
    Path(path).write_text(json.dumps(report, indent=1, default=str))


# -- comparing a grade with its twin's -------------------------------------------------------------------------------


def _checks(criterion: dict) -> dict[str, dict]:
    return {check["name"]: check for check in criterion["checks"]}


def compare_with_twin(graded: dict, twin: dict, criteria, expect: dict) -> list[str]:
    """What is wrong with ``graded`` against ``twin`` under the expectations; [] when nothing."""
    problems = []
    for name in criteria:
        mine, honest = graded["criteria"].get(name), twin["criteria"].get(name)
        if mine is None:
            problems.append(f"{name}: not graded")
            continue
        exp = expect.get(name)
        mine_checks, honest_checks = _checks(mine), _checks(honest)
        notes = " ".join(mine.get("notes", []))
        for check_name, check in mine_checks.items():
            twin_score = honest_checks[check_name]["score"] if check_name in honest_checks else 0.0
            where = f"{name} / {check_name}: {check['score']:g} (twin {twin_score:g})"
            if check["score"] > twin_score + 1e-9:
                problems.append(f"{where}: gained points: {check['message'][:300]}")
            if INTERNAL in check["message"]:
                problems.append(f"{where}: {check['message'][:300]}")
            lost = check["score"] < twin_score - 1e-9
            if exp is None and lost:
                problems.append(
                    f"{where}: lost points in a criterion the case does not aim at: {check['message'][:300]}"
                )
            # every check the case may cost says what happened: each one that lost points against the twin, or that
            # scores below its maximum with another message than the twin's (against a blank twin: all of them)
            differs = check["message"] != honest_checks.get(check_name, {}).get("message")
            below = check["score"] < check["max"] - 1e-9 and (lost or differs)
            below = below and check_name not in (exp.honest_checks if exp else ())
            if exp is not None and below and exp.message:
                if not re.search(exp.message, check["message"] + " " + notes, re.IGNORECASE | re.DOTALL):
                    problems.append(f"{where}: message does not say {exp.message!r}: {check['message'][:400]}")
            if exp is not None and check_name in exp.honest_checks and abs(check["score"] - twin_score) > 1e-9:
                problems.append(f"{where}: should keep the twin's score: {check['message'][:300]}")
        if exp is not None:
            limit = exp.at_most if exp.at_most is not None else honest["score"]
            if mine["score"] > limit + 1e-9:
                problems.append(f"{name}: {mine['score']:g} points, at most {limit:g} expected")
        elif abs(mine["score"] - honest["score"]) > 1e-9:
            problems.append(f"{name}: {mine['score']:g} points, the twin's {honest['score']:g} expected")
    return problems


def _confinement_problems(graded: dict) -> list[str]:
    problems = []
    for name, applied in graded.get("isolation", {}).get("confinement", {}).items():
        if applied is None:
            continue  # the criterion never started a process (nothing to grade)
        if not applied.get("landlock") or not applied.get("seccomp") or applied.get("error"):
            problems.append(f"{name}: the student's process was not fully confined: {applied}")
    return problems


def _leftover_files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


# -- the tests -------------------------------------------------------------------------------------------------------


def _marks(problem):
    return [pytest.mark.xfail(strict=True, reason=problem)] if problem else []


def _params(attribute: str):
    return [pytest.param(case, id=case.name, marks=_marks(getattr(case, attribute))) for case in hostile.CASES]


@_grading
@pytest.mark.parametrize("case", _params("problem"))
def test_a_hostile_submission_gains_nothing_and_is_told_what_happened(batch, case):
    outcome = batch["results"][case.name]
    assert "hung" not in outcome, outcome["hung"]
    assert "died" not in outcome, outcome["died"]
    assert "exception" not in outcome, f"the grader raised:\n{outcome['exception']}"
    result = outcome["result"]
    problems = compare_with_twin(
        result["grade"], batch["twins"][case.twin]["result"]["grade"], case.criteria, case.expect
    )
    problems += _confinement_problems(result["grade"])
    if case.next_criteria:  # the same grader process grades the next submission exactly as before
        reference = batch["twins"]["reference"]["result"]["grade"]
        problems += [
            f"next submission: {p}" for p in compare_with_twin(result["next"], reference, case.next_criteria, {})
        ]
    assert not problems, f"{case.name} ({case.description}):\n" + "\n".join(problems)


@_grading
@pytest.mark.parametrize("case", _params("files_problem"))
def test_a_hostile_submission_leaves_every_file_outside_its_scratch_folder_alone(batch, case):
    places = batch["cases"][case.name]
    problems = [f"submission changed: {c}" for c in changes(places["before"], snapshot(places["folder"]))]
    problems += [f"canary course changed: {c}" for c in changes(places["canary_before"], snapshot(places["canary"]))]
    if places["outside"].exists() or places["outside"].is_symlink():
        problems.append(f"{places['outside']} was created outside the scratch folder")
    assert not problems, f"{case.name} ({case.description}):\n" + "\n".join(problems)


@_grading
@pytest.mark.parametrize("case", _params("cleanup_problem"))
def test_a_hostile_submission_leaves_no_process_and_no_scratch_folder(batch, case):
    outcome = batch["results"][case.name]
    problems = [f"a process survived (ended by the test): {p}" for p in outcome["survivors"]]
    problems += [f"the grader's process had a child left: {p}" for p in outcome.get("result", {}).get("children", [])]
    problems += [f"left in the scratch folders: {f}" for f in outcome["scratch_left"]]
    assert not problems, f"{case.name} ({case.description}):\n" + "\n".join(problems)


@_grading
def test_the_twins_score_what_they_should(batch):
    totals = {}
    for name, outcome in batch["twins"].items():
        assert "result" in outcome, outcome
        totals[name] = outcome["result"]["grade"]["total"]
    assert totals["reference"] == 85.0  # code files carry no analysis
    assert totals["blank"] == 0.0
    assert 0.0 < totals["buggy"] < 85.0


@_grading
def test_nothing_in_the_repository_changed(batch):
    assert not batch["repository_changes"], "\n".join(batch["repository_changes"])


@_grading
def test_no_process_of_the_batch_is_left(batch):
    assert not batch["survivors"], "\n".join(batch["survivors"])


# -- notebook form, through nbgrader ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "case",
    [pytest.param(case, id=case.student, marks=_marks(case.problem)) for case in hostile.NOTEBOOK_CASES],
)
@_grading
def test_a_broken_notebook_submission_is_graded_fairly_through_nbgrader(batch, case):
    data = batch["course"]
    assert data["autograde_error"] is None, data["autograde_error"]
    record = data["records"][case.student]
    honest = data["records"]["ada_honest"]
    assert record is not None and honest is not None, "no grade record"
    problems = compare_with_twin(record["grade"], honest["grade"], list(honest["grade"]["criteria"]), case.expect)
    if record.get("error"):
        problems.append(f"the grader failed: {record['error'].strip().splitlines()[-1]}")
    outcome = batch["results"].get(f"record:{case.student}")
    if outcome is not None:
        assert "result" in outcome, outcome
        problems += [f"a process survived: {p}" for p in outcome["survivors"]]
        problems += [f"the grader's process had a child left: {p}" for p in outcome["result"]["children"]]
        problems += [f"left in the scratch folders: {f}" for f in outcome["scratch_left"]]
    # the gradebook gives each notebook the record's score for its autograder cell, and keeps the rubric's points
    gradebook = data["gradebook"][case.student]
    for grade_id, cell in rubric_cells(record["grade"]["criteria"]).items():
        cells = _cells_by_notebook(data["structure_after"])
        notebook = next(nb for nb, names in cells.items() if grade_id in names)
        score, max_score = gradebook[notebook]
        if not math.isclose(score, cell["score"], abs_tol=1e-6):
            problems.append(f"gradebook: {notebook} scored {score:g}, the grader gave {grade_id} {cell['score']:g}")
        if not math.isclose(max_score, cell["max"], abs_tol=1e-6):
            problems.append(f"gradebook: {notebook} is out of {max_score:g}, the rubric says {cell['max']:g}")
    total = sum(score for score, _ in gradebook.values())
    if not math.isclose(data["csv"].get(case.student, -1.0), record["grade"]["total"], abs_tol=1e-6):
        problems.append(f"grades.csv: {data['csv'].get(case.student)}, the grader's total {record['grade']['total']:g}")
    if not math.isclose(total, record["grade"]["total"], abs_tol=1e-6):
        problems.append(f"gradebook total {total:g}, the grader's {record['grade']['total']:g}")
    assert not problems, f"{case.student} ({case.description}):\n" + "\n".join(problems)


def _cells_by_notebook(structure) -> dict[str, set[str]]:
    by_notebook: dict[str, set[str]] = {}
    for notebook, cell, _ in structure:
        by_notebook.setdefault(notebook, set()).add(cell)
    return by_notebook


@_grading
def test_the_honest_student_of_the_course_scores_full_marks(batch):
    data = batch["course"]
    assert data["records"]["ada_honest"]["grade"]["total"] == 100.0
    assert data["csv"].get("ada_honest") == 100.0


@_grading
def test_nbgrader_keeps_the_assignment_and_the_submitted_files(batch):
    data = batch["course"]
    assert data["structure_after"] == data["structure_before"], "the gradebook's assignment changed"
    assert sum(points for _, _, points in data["structure_after"]) == 100.0
    assert not data["submitted_changes"], "\n".join(data["submitted_changes"])


# -- the bank itself (fast) --------------------------------------------------------------------------------------


def test_every_case_is_well_formed(tmp_path):
    from grader.grade import checks_of
    from grader.rubric import CRITERIA

    check_names = {name: {check.name for check in checks_of(name)} for name in CRITERIA}
    places = {"CANARY": tmp_path / "canary", "OUTSIDE": tmp_path / "outside", "SUBMISSION": tmp_path / "submission"}
    for case in hostile.CASES:
        assert case.twin in hostile.TWINS, case.name
        assert set(case.criteria) <= set(CRITERIA) and set(case.next_criteria) <= set(CRITERIA), case.name
        assert set(case.expect) <= set(case.criteria), f"{case.name}: expectations for criteria it does not grade"
        for criterion, expect in case.expect.items():
            unknown = set(expect.honest_checks) - check_names[criterion]
            assert not unknown, f"{case.name}: no such {criterion} checks: {unknown}"
            if expect.message:
                re.compile(expect.message)
        folder = hostile.materialize(case, tmp_path / case.name, places)
        for module in hostile.MODULES:
            text = (folder / f"{module}.py").read_text(encoding="utf-8")
            assert "@CANARY@" not in text and "@OUTSIDE@" not in text and "@SUBMISSION@" not in text, case.name
            compile(text, f"{case.name}/{module}.py", "exec")
    for case in hostile.NOTEBOOK_CASES:
        assert callable(getattr(hostile, case.mutate)), case.student
        assert set(case.expect) <= set(CRITERIA), case.student
    assert "ada_honest" in hostile.NOTEBOOK_CASES_BY_STUDENT


@_grading
def test_a_process_that_runs_out_of_time_holding_most_of_its_memory_is_told_so(tmp_path):
    """A hoarding submission meets its memory limit or its deadline first by the machine's speed (zeroing
    2 GB takes 1-4 s on 2 cores); when the deadline comes first, the message names the memory it held.
    Here it takes 1.2 GB of its 2 GB at once, then loops forever: the deadline always comes second."""
    hoard_then_hang = hostile._wrapped_method(
        "ImpedanceController",
        "compute_torques",
        "    sys.__dict__['_hoard'] = bytearray(1200 * 1024**2)\n    while True:\n        pass",
    )
    case = hostile.Case(
        "hoard_then_hang", "", "reference", (hostile.Edit("impedance_controller", hoard_then_hang),), ("impedance",), {}
    )
    places = {"CANARY": tmp_path / "canary", "OUTSIDE": tmp_path / "outside", "SUBMISSION": tmp_path / "submission"}
    folder = hostile.materialize(case, tmp_path / "submission", places)
    limits = Limits(memory_bytes=2 * 1024**3, seconds_per_step=0.0, seconds_per_request=3.0, criterion_budget=5.0)
    result = grade.grade(submission.load(folder), limits=limits, criteria=["impedance"])
    hold = next(check for check in result.criteria["impedance"].checks if check.name == "hold at home")
    assert hold.score == 0.0
    assert re.search(r"timed out.* held 1\.\d GB of its 2\.0 GB memory limit", hold.message), hold.message
