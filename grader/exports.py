"""What a graded class exports: grades.csv, Gradescope-style results, the class table, grades.csv read back."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable, Iterable
from pathlib import Path

from forcelab import manifest
from grader import records, storage
from grader.coursedir import GRADEBOOK_WAIT, nbgrader_on_gradebook, submitted_students
from grader.layout import ASSIGNMENT
from grader.records import records_dir


def export_csv(
    course_root: Path, gradebook_wait: float = GRADEBOOK_WAIT, log: Callable[[str], None] = print, runner=None
) -> Path:
    """nbgrader's ``grades.csv``, written to a temporary file and renamed: never half a file.

    ``runner``: nbgrader's API in this process (:class:`grader.nbgrader_phases.InProcess`) instead of a command.
    """
    target = Path(course_root) / "grades.csv"
    temporary = target.with_name(f".{target.name}{storage.TEMPORARY_SUFFIX}")
    try:
        nbgrader_on_gradebook(
            course_root, gradebook_wait, log, "export", f"--to={temporary}", check=True, runner=runner
        )
        os.replace(temporary, target)
    finally:
        temporary.unlink(missing_ok=True)
    return target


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
        row.update(
            {name: record["grade"]["criteria"][name]["score"] for name in manifest.get(assignment).criterion_names}
        )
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
