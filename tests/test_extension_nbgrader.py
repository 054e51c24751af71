"""The extension assignment through nbgrader: released, submitted, ``forcelab autograde --assignment lab07_extensions``.

A course with both assignments. ``inst`` hands in the instructor notebooks of both (the extensions
import its core lab from ``submitted/inst/lab07``); ``blank`` hands in the untouched extension release
and no core lab (graded with the lab's stand-ins for the core parts, and 0 for its empty stubs).
nbgrader's gradebook, the autograder cells, the feedback with its plots, ``grades.csv``, the class
table and the Gradescope ``results.json`` must all say full marks (all four extensions) and 0.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import nbformat
import pytest

from forcelab import manifest
from grader import cli, course

pytestmark = pytest.mark.slow

CORE, EXT = "lab07", "lab07_extensions"
TIMESTAMP = "2026-12-17 09:00:00.000000 UTC"
EXTENSION_CRITERIA = manifest.LAB07_EXTENSIONS.points  # {criterion: points}
FULL = manifest.LAB07_EXTENSIONS.max_total


def _submit(root: Path, student: str, assignment: str, folder: Path) -> None:
    target = root / "submitted" / student / assignment
    target.mkdir(parents=True)
    (target / "timestamp.txt").write_text(TIMESTAMP)
    for path in sorted(folder.glob("*.ipynb")):
        shutil.copy(path, target / path.name)


@pytest.fixture(scope="module")
def course_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("extension_course")
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, root / course.CONFIG_FILE)
    for assignment in (CORE, EXT):
        shutil.copytree(course.COURSE_ROOT / "source" / assignment, root / "source" / assignment)
        course.release(root, assignment)
    _submit(root, "inst", CORE, root / "source" / CORE)
    _submit(root, "inst", EXT, root / "source" / EXT)
    _submit(root, "blank", EXT, root / "release" / EXT)
    return root


@pytest.fixture(scope="module")
def graded(course_root) -> dict:
    """``forcelab autograde --assignment lab07_extensions`` on the course: its exit code and what it printed."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(["autograde", "--course", str(course_root), "--assignment", EXT, "-j", "2"])
    return {"exit": code, "stdout": out.getvalue(), "stderr": err.getvalue()}


def _record(root: Path, student: str) -> dict:
    return json.loads((root / ".forcelab" / "records" / EXT / f"{student}.json").read_text())


def test_the_instructor_extensions_score_full_marks_and_the_blank_release_0(course_root, graded):
    assert graded["exit"] == 0, graded["stderr"][-3000:]
    assert _record(course_root, "inst")["grade"]["total"] == FULL
    assert _record(course_root, "blank")["grade"]["total"] == 0.0
    assert _record(course_root, "inst")["grade"]["max_total"] == FULL


def test_a_submission_without_a_core_lab_is_told_that_the_extensions_import_it(course_root, graded):
    inst, blank = (_record(course_root, s)["grade"]["criteria"] for s in ("inst", "blank"))
    assert all(not inst[name]["notes"] for name in EXTENSION_CRITERIA), {n: inst[n]["notes"] for n in inst}
    # 09 and 10 import the core ForceController: their stubs score 0 on it and on its stand-in alike, so the first
    # grade (whose note says the core lab was not found) is kept
    for name in ("sensorless_force", "multi_contact"):
        assert any("force_controller.py, which was not found" in note for note in blank[name]["notes"]), blank[name]
    for name in ("admittance", "variable_impedance"):  # the core parts they need are stood in; the stubs score 0
        assert all(check["message"].startswith("not written yet") for check in blank[name]["checks"]), blank[name]


def test_the_class_table_has_the_extension_rubric(graded):
    lines = graded["stdout"].splitlines()
    header = next(line for line in lines if line.startswith("student"))
    assert header.split()[1:] == [title.split()[0][:9] for title in manifest.LAB07_EXTENSIONS.titles.values()] + [
        "total"
    ]
    assert next(line for line in lines if line.startswith("(max)")).split()[-1] == f"{FULL:.0f}"
    rows = {line.split()[0]: line.split() for line in lines if line.split() and line.split()[0] in ("inst", "blank")}
    assert float(rows["inst"][-1]) == FULL and float(rows["blank"][-1]) == 0.0, graded["stdout"]


def test_the_gradebook_and_grades_csv_hold_the_records_totals(course_root, graded):
    scores = course.gradebook_scores(course_root)
    assert scores == {"inst": FULL, "blank": 0.0}


def test_each_autograder_cell_holds_its_criterions_score_and_the_feedback_has_plots(course_root, graded):
    for criterion in manifest.LAB07_EXTENSIONS.criteria:
        name, criterion = Path(criterion.notebook).stem, criterion.name
        notebook = nbformat.read(course_root / "autograded" / "inst" / EXT / f"{name}.ipynb", as_version=4)
        (cell,) = [
            c for c in notebook.cells if c.metadata.get("nbgrader", {}).get("grade_id") == f"autograder_{criterion}"
        ]
        assert cell.outputs[-1]["data"]["text/plain"] == repr(float(EXTENSION_CRITERIA[criterion]))
        feedback = (course_root / "feedback" / "inst" / EXT / f"{name}.html").read_text()
        assert "data:image/png;base64" in feedback, f"{name}: no plot in the feedback"
        assert "ForceLab grader" in feedback


def test_a_gradescope_results_json_per_extension_submission(course_root, graded):
    for student, total in (("inst", FULL), ("blank", 0.0)):
        results = json.loads((course_root / "exports" / EXT / student / "results.json").read_text())
        assert results["score"] == pytest.approx(total)
        assert {test["name"].split(":")[0] for test in results["tests"]} == set(EXTENSION_CRITERIA)
        assert sum(test["max_score"] for test in results["tests"]) == pytest.approx(FULL)
