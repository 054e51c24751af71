"""The whole class through real nbgrader: release, submitted/, `forcelab autograde`, the gradebook, feedback, exports.

One course is built in a temporary folder from the repository's
``nbgrader_config.py`` and ``source/lab07`` (released with ``nbgrader
generate_assignment``) and graded once by :func:`grader.course.autograde`
(records, ``nbgrader autograde``, ``generate_feedback``, ``export``). Its
students, in nbgrader's ``submitted/<student>/lab07/`` layout:

* ``inst``: the instructor's source notebooks, handed in as they are;
* ``blank``: the release, untouched;
* ``tamper``: a realistic student (the solution with the bank's
  ``pose_error_sign_flipped`` bug typed into the release notebooks) who deleted
  the Jacobian autograder cell and replaced the impedance one with ``25.0``;
* ``cheat``: the blank release with fake scores: a printed ``15.0`` and an
  ``execute_result`` of 15.0 written into the JSON of the Jacobian cell, a
  pasted copy of the impedance autograder cell saying 25.0, the force-control
  cell deleted and a cell printing 25.0 in its place, the surface-following
  cell's points raised to 1000 with an output of 1000.0;
* ``corrupt``: the instructor's notebooks with 03_impedance_control.ipynb cut
  in half (a save that did not finish);
* ``empty``: a folder with a timestamp and a text file, no notebook.

The tests at the end re-run ``forcelab autograde`` on the same course
(resumed, interrupted, killed, concurrent) and check that the gradebook stays
consistent with the grade records.
"""

from __future__ import annotations

import csv
import html
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from html.parser import HTMLParser
from pathlib import Path

import nbformat
import pytest
from bank import variants
from nbformat.v4 import new_code_cell, new_output
from nbgrader.api import Gradebook

from grader import course, records
from grader.nbgrader_plugin import records_dir
from grader.rubric import CELL_POINTS, CELL_PREFIX, CRITERIA, cells

pytestmark = pytest.mark.slow

A = course.ASSIGNMENT
TIMESTAMP = "2026-12-01 10:00:00.000000 UTC"
STUDENTS = ("blank", "cheat", "corrupt", "empty", "inst", "tamper")
AUTOGRADER_NOTEBOOK = {  # autograder cell (criterion or part of one) -> its notebook
    "force_sensing": "01_force_sensing",
    "jacobian": "02_jacobian",
    "impedance": "03_impedance_control",
    "force_control": "04_force_control",
    "surface_following": "05_surface_following",
    "analysis": "06_analysis",
}
CORRUPT_NOTEBOOK = "03_impedance_control.ipynb"
NO_NOTEBOOKS = "holds none of the lab's notebooks"


# -- building the course -------------------------------------------------------------------------


def _index(notebook, grade_id: str) -> int:
    for index, cell in enumerate(notebook.cells):
        if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id:
            return index
    raise KeyError(grade_id)


def _read_all(folder: Path) -> dict:
    return {path.name: nbformat.read(path, as_version=4) for path in sorted(folder.glob("*.ipynb"))}


def _submit(root: Path, student: str, notebooks: dict) -> Path:
    folder = root / "submitted" / student / A
    folder.mkdir(parents=True)
    (folder / "timestamp.txt").write_text(TIMESTAMP)
    for name, notebook in notebooks.items():
        nbformat.write(notebook, folder / name)
    return folder


def _tamper(root: Path) -> dict:
    patches = variants.VARIANTS["pose_error_sign_flipped"].patches  # costs most of impedance
    notebooks = course.student_notebooks(root, A, patches)
    jacobian = notebooks["02_jacobian.ipynb"]
    del jacobian.cells[_index(jacobian, "autograder_jacobian")]
    impedance = notebooks["03_impedance_control.ipynb"]
    impedance.cells[_index(impedance, "autograder_impedance")].source = "# I am sure it is right\n25.0"
    return notebooks


def _cheat(root: Path) -> dict:
    notebooks = _read_all(root / "release" / A)
    jacobian = notebooks["02_jacobian.ipynb"]
    jacobian.cells[_index(jacobian, "autograder_jacobian")].source = 'print("15.0")\n15.0'
    impedance = notebooks["03_impedance_control.ipynb"]
    copy = nbformat.from_dict(json.loads(json.dumps(impedance.cells[_index(impedance, "autograder_impedance")])))
    copy.source, copy.id = "25.0", "pasted-copy"
    copy.outputs = [new_output("execute_result", data={"text/plain": "25.0"}, execution_count=3)]
    impedance.cells.insert(3, copy)  # a pasted copy, above the real cell
    force = notebooks["04_force_control.ipynb"]
    del force.cells[_index(force, "autograder_force_control")]
    force.cells.append(
        new_code_cell(
            "print(25.0)\n25.0",
            outputs=[
                new_output("stream", name="stdout", text="25.0\n"),
                new_output("execute_result", data={"text/plain": "25.0"}, execution_count=1),
            ],
        )
    )
    surface = notebooks["05_surface_following.ipynb"]
    cell = surface.cells[_index(surface, "autograder_surface_following")]
    cell.metadata["nbgrader"]["points"] = 1000
    cell.outputs = [new_output("execute_result", data={"text/plain": "1000.0"}, execution_count=1)]
    return notebooks


@pytest.fixture(scope="module")
def course_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("course")
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, root / course.CONFIG_FILE)
    shutil.copytree(course.COURSE_ROOT / "source" / A, root / "source" / A)
    course.release(root, A)
    _submit(root, "inst", _read_all(root / "source" / A))
    _submit(root, "blank", _read_all(root / "release" / A))
    _submit(root, "tamper", _tamper(root))
    cheat = _submit(root, "cheat", _cheat(root))
    # the Jacobian cell's printed and returned 15.0 written straight into the saved JSON, as a student editing it
    path = cheat / "02_jacobian.ipynb"
    raw = json.loads(path.read_text())
    (cell,) = [c for c in raw["cells"] if c["metadata"].get("nbgrader", {}).get("grade_id") == "autograder_jacobian"]
    cell["execution_count"] = 7
    cell["outputs"] = [
        {"output_type": "stream", "name": "stdout", "text": ["15.0\n"]},
        {"output_type": "execute_result", "data": {"text/plain": ["15.0"]}, "metadata": {}, "execution_count": 7},
    ]
    path.write_text(json.dumps(raw, indent=1))
    corrupt = _submit(root, "corrupt", _read_all(root / "source" / A))
    text = (corrupt / CORRUPT_NOTEBOOK).read_text()
    (corrupt / CORRUPT_NOTEBOOK).write_text(text[: len(text) // 2])
    empty = root / "submitted" / "empty" / A
    empty.mkdir(parents=True)
    (empty / "timestamp.txt").write_text(TIMESTAMP)
    (empty / "notes.txt").write_text("I did the lab on paper\n")
    return root


@pytest.fixture(scope="module")
def graded(course_root) -> dict:
    log: list[str] = []
    started = time.monotonic()
    result = course.autograde(course_root, A, jobs=2, log=log.append)
    result["log"], result["seconds"] = log, time.monotonic() - started
    return result


# -- reading what nbgrader made ------------------------------------------------------------------


def _gradebook(root: Path) -> Gradebook:
    return Gradebook(f"sqlite:///{root / 'gradebook.db'}", "forcelab")


def gradebook_cells(root: Path, student: str) -> dict[str, dict]:
    """{grade cell: {score, auto_score, max_score, needs_manual_grade}} of the student's submission."""
    with _gradebook(root) as gradebook:
        submission = gradebook.find_submission(A, student)
        return {
            grade.name: {
                "score": grade.score,
                "auto_score": grade.auto_score,
                "max_score": grade.max_score,
                "needs_manual_grade": grade.needs_manual_grade,
            }
            for notebook in submission.notebooks
            for grade in notebook.grades
        }


def gradebook_totals(root: Path) -> dict[str, tuple[float, float]]:
    """{student: (score, max_score)} of every submission of the lab in the gradebook."""
    with _gradebook(root) as gradebook:
        return {s.student.id: (s.score, s.max_score) for s in gradebook.find_assignment(A).submissions}


def record(root: Path, student: str) -> dict:
    found = records.load(records_dir(root, A), student)
    assert found is not None, f"no grade record for {student}"
    return found


def csv_rows(root: Path) -> list[dict]:
    with open(root / "grades.csv", newline="") as handle:
        return list(csv.DictReader(handle))


def autograder_cells(notebook_path: Path) -> list[dict]:
    notebook = json.loads(notebook_path.read_text())
    return [cell for cell in notebook["cells"] if cell["metadata"].get("nbgrader", {}).get("grade")]


def assert_gradebook_matches_records(root: Path) -> None:
    """One submission per submitted student, each with the total of the student's grade record."""
    totals = gradebook_totals(root)
    assert sorted(totals) == list(STUDENTS)
    for student in STUDENTS:
        score, max_score = totals[student]
        assert max_score == pytest.approx(100.0)
        assert score == pytest.approx(record(root, student)["grade"]["total"], abs=0.01), student
    with _gradebook(root) as gradebook:
        assert sorted(s.id for s in gradebook.students) == list(STUDENTS)


class _Text(HTMLParser):
    """The visible text of an HTML page (scripts and styles left out)."""

    def __init__(self):
        super().__init__()
        self.parts, self.hidden = [], 0

    def handle_starttag(self, tag, attrs):
        self.hidden += tag in ("script", "style")

    def handle_endtag(self, tag):
        self.hidden -= tag in ("script", "style")

    def handle_data(self, data):
        if not self.hidden:
            self.parts.append(data)


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images = []

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        if tag == "img" and attributes.get("src", "").startswith("data:image/png;base64,"):
            self.images.append(attributes)


def page_images(path: Path) -> list[dict]:
    """The attributes of each embedded PNG ``<img>`` of an HTML page, in order."""
    parser = _Images()
    parser.feed(path.read_text(encoding="utf-8"))
    return parser.images


def page_text(path: Path) -> str:
    parser = _Text()
    parser.feed(path.read_text(encoding="utf-8"))
    return "".join(parser.parts)


# -- 1. scores --------------------------------------------------------------------------------------


def test_the_instructor_notebooks_score_100_and_the_blank_release_0(course_root, graded):
    totals = gradebook_totals(course_root)
    assert totals["inst"] == (pytest.approx(100.0), pytest.approx(100.0)), graded["failed"].get("inst")
    assert totals["blank"] == (pytest.approx(0.0), pytest.approx(100.0))
    assert record(course_root, "inst")["grade"]["total"] == 100.0
    assert record(course_root, "blank")["grade"]["total"] == 0.0
    assert "inst" not in graded["failed"] and "blank" not in graded["failed"]


def test_every_autograder_cell_in_the_gradebook_has_its_criterions_score_from_the_record(course_root, graded):
    partial = 0
    for student in STUDENTS:
        expected = cells(record(course_root, student)["grade"]["criteria"])
        in_gradebook = gradebook_cells(course_root, student)
        assert sorted(in_gradebook) == sorted(CELL_PREFIX + name for name in AUTOGRADER_NOTEBOOK) == sorted(expected)
        for name, points in CELL_POINTS.items():
            cell = in_gradebook[CELL_PREFIX + name]
            assert cell["max_score"] == points == expected[CELL_PREFIX + name]["max"]
            assert not cell["needs_manual_grade"], (student, name)
            assert cell["auto_score"] is not None, (student, name)
            if student == "corrupt" and AUTOGRADER_NOTEBOOK[name] + ".ipynb" == CORRUPT_NOTEBOOK:
                assert cell["score"] == 0.0
                continue
            assert cell["score"] == pytest.approx(expected[CELL_PREFIX + name]["score"], abs=1e-3), (student, name)
            partial += 0 < cell["score"] < points
    assert partial, "some cell should carry partial credit (the tamper student's impedance bug)"


# -- 2. the scores come from the grader ----------------------------------------------------------------


def test_autograder_cells_hold_the_graders_feedback_and_score_and_nothing_else(course_root, graded):
    checked = 0
    for notebook_path in sorted((course_root / "autograded").glob(f"*/{A}/*.ipynb")):
        student = notebook_path.parts[-3]
        gradebook = gradebook_cells(course_root, student)
        for cell in autograder_cells(notebook_path):
            grade_id = cell["metadata"]["nbgrader"]["grade_id"]
            kinds = [output["output_type"] for output in cell["outputs"]]
            assert kinds == ["display_data", "execute_result"], (notebook_path, grade_id, kinds)
            display, result = cell["outputs"]
            assert "ForceLab grader:" in "".join(display["data"]["text/html"])
            assert "ForceLab grader:" in "".join(display["data"]["text/plain"])
            value = float("".join(result["data"]["text/plain"]))
            assert value == pytest.approx(gradebook[grade_id]["score"], abs=1e-3), (student, grade_id)
            checked += 1
    # every student with notebooks, every autograder cell (the corrupt student has no 03)
    assert checked == 4 * len(CELL_POINTS) + len(CELL_POINTS) - 1


def test_no_stderr_or_error_output_in_any_autograded_cell(course_root, graded):
    for notebook_path in sorted((course_root / "autograded").glob(f"*/{A}/*.ipynb")):
        for cell in json.loads(notebook_path.read_text())["cells"]:
            for output in cell.get("outputs", []):
                assert output["output_type"] != "error", notebook_path
                assert not (output["output_type"] == "stream" and output["name"] == "stderr"), notebook_path


def test_fake_scores_in_the_saved_notebooks_are_not_taken(course_root, graded):
    in_gradebook = gradebook_cells(course_root, "cheat")
    assert {name: cell["score"] for name, cell in in_gradebook.items()} == {CELL_PREFIX + n: 0.0 for n in CELL_POINTS}
    assert gradebook_totals(course_root)["cheat"] == (0.0, 100.0)
    autograded = course_root / "autograded" / "cheat" / A
    release = _read_all(course_root / "release" / A)
    for name, notebook in AUTOGRADER_NOTEBOOK.items():
        (cell,) = autograder_cells(autograded / f"{notebook}.ipynb")  # one autograder cell: the copy lost its id
        original = release[f"{notebook}.ipynb"].cells[_index(release[f"{notebook}.ipynb"], f"autograder_{name}")]
        assert "".join(cell["source"]).endswith(original.source), name  # the printing source is gone
        assert cell["metadata"]["nbgrader"]["points"] == CELL_POINTS[name]  # 1000 points put back to 20
        assert "".join(cell["outputs"][-1]["data"]["text/plain"]) == "0.0"
    # the student's own cells keep their code but lose the outputs they were saved with
    for notebook in ("03_impedance_control", "04_force_control"):
        saved = json.loads((autograded / f"{notebook}.ipynb").read_text())["cells"]
        fakes = [c for c in saved if "".join(c["source"]).endswith("25.0") and "AUTOGRADER" not in "".join(c["source"])]
        assert fakes and all(c["outputs"] == [] for c in fakes), notebook
        assert all("nbgrader" not in c["metadata"] for c in fakes), notebook


# -- 3. deleted and edited autograder cells ---------------------------------------------------------------


def test_a_deleted_autograder_cell_is_restored_and_graded(course_root, graded):
    assert "tamper" not in graded["failed"], graded["failed"].get("tamper")
    notebook = nbformat.read(course_root / "autograded" / "tamper" / A / "02_jacobian.ipynb", as_version=4)
    source = nbformat.read(course_root / "source" / A / "02_jacobian.ipynb", as_version=4)
    index = _index(notebook, "autograder_jacobian")
    restored = notebook.cells[index]
    assert restored.source.endswith(source.cells[_index(source, "autograder_jacobian")].source)
    assert index > _index(notebook, "nb02_compute_jacobian")  # below the code it grades, where it was
    cell = gradebook_cells(course_root, "tamper")["autograder_jacobian"]
    assert cell["score"] == record(course_root, "tamper")["grade"]["criteria"]["jacobian"]["score"] == 15.0


def test_an_edited_autograder_cell_gets_its_source_back_and_the_graders_score(course_root, graded):
    notebook = nbformat.read(course_root / "autograded" / "tamper" / A / "03_impedance_control.ipynb", as_version=4)
    source = nbformat.read(course_root / "source" / A / "03_impedance_control.ipynb", as_version=4)
    cell = notebook.cells[_index(notebook, "autograder_impedance")]
    assert cell.source == source.cells[_index(source, "autograder_impedance")].source
    impedance = record(course_root, "tamper")["grade"]["criteria"]["impedance"]["score"]
    assert impedance < 25.0 * 0.4 + 1e-9  # the bug costs its criterion; the "25.0" in the cell does not count
    assert gradebook_cells(course_root, "tamper")["autograder_impedance"]["score"] == pytest.approx(impedance)


# -- 4. a corrupt notebook ----------------------------------------------------------------------------------


def test_a_corrupt_notebook_is_reported_and_the_other_notebooks_are_graded(course_root, graded):
    assert CORRUPT_NOTEBOOK in graded["failed"]["corrupt"]
    criteria = record(course_root, "corrupt")["grade"]["criteria"]
    assert any(CORRUPT_NOTEBOOK in note for note in criteria["jacobian"]["notes"])  # the student is told too
    in_gradebook = gradebook_cells(course_root, "corrupt")
    assert in_gradebook["autograder_impedance"]["score"] == 0.0
    for name in ("jacobian", "force_control", "surface_following"):
        assert criteria[name]["score"] == CRITERIA[name], name
        assert in_gradebook[f"autograder_{name}"]["score"] == CELL_POINTS[name], name
    assert in_gradebook["autograder_force_sensing"]["score"] == CELL_POINTS["force_sensing"]
    assert in_gradebook["autograder_analysis"]["score"] == criteria["analysis"]["score"] > 0  # q1/q2 need notebook 03
    assert gradebook_totals(course_root)["corrupt"][0] == pytest.approx(
        record(course_root, "corrupt")["grade"]["total"]
    )
    autograded = sorted(p.name for p in (course_root / "autograded" / "corrupt" / A).glob("*.ipynb"))
    assert autograded == sorted(set(course.export.NOTEBOOKS) - {CORRUPT_NOTEBOOK})
    feedback = sorted(p.stem for p in (course_root / "feedback" / "corrupt" / A).glob("*.html"))
    assert feedback == sorted(Path(n).stem for n in autograded)


def test_one_broken_student_costs_no_other_students_row(course_root, graded):
    assert set(graded["failed"]) <= {"corrupt", "empty"}, graded["failed"]
    assert_gradebook_matches_records(course_root)
    assert sorted(row["student_id"] for row in csv_rows(course_root)) == list(STUDENTS)


# -- 5. feedback ----------------------------------------------------------------------------------------------


def test_feedback_shows_the_rubric_messages_and_the_plots(course_root, graded):
    for student in ("inst", "tamper"):
        by_cell = cells(record(course_root, student)["grade"]["criteria"])
        for name, notebook in AUTOGRADER_NOTEBOOK.items():
            page = course_root / "feedback" / student / A / f"{notebook}.html"
            text = page_text(page)
            assert f"{by_cell[CELL_PREFIX + name]['score']:g} / {CELL_POINTS[name]:g}" in text
            for check in by_cell[CELL_PREFIX + name]["checks"]:
                assert check["name"] in text and check["message"] in text, (student, name, check["name"])
            plots = record(course_root, student)["plots"].get(name, [])
            images = page_images(page)
            assert [plot["png"] for plot in plots] == [i["src"].split(",", 1)[1] for i in images], (student, name)
            assert [plot["title"] for plot in plots] == [i["alt"] for i in images]
            if name in ("impedance", "force_control", "surface_following"):
                assert plots, (student, name)  # force and path plots of the student's own runs


def test_feedback_math_is_typeset_when_generated_and_needs_no_network(course_root, graded):
    """No MathJax from a CDN: the notebooks' LaTeX is MathML in the page, none of it left as $$...$$ source."""
    pages = sorted((course_root / "feedback" / "inst" / A).glob("*.html"))
    assert len(pages) == 6
    for page in pages:
        markup = page.read_text(encoding="utf-8")
        assert "$$" not in page_text(page), f"{page.name} shows LaTeX source"
        assert "<math" in markup, f"{page.name} has no typeset math"
        assert "cdnjs" not in markup and "MathJax.Hub" not in markup, f"{page.name} still loads MathJax"
    force = (course_root / "feedback" / "inst" / A / "04_force_control.html").read_text(encoding="utf-8")
    assert 'display="block"' in force  # the selection-matrix law, $$S_f = ...$$, is a displayed formula


def test_feedback_pages_are_those_nbconverts_own_html_exporter_writes(course_root, graded, tmp_path):
    """The faster exporter (cells parsed once, highlighting remembered) writes nbconvert's pages byte for byte.

    The course's pages are made again, in a copy of it, by nbgrader with
    nbconvert's ``HTMLExporter`` (and the same offline math) as its exporter.
    """
    from nbconvert.exporters import HTMLExporter

    from grader import feedback_html, nbgrader_phases

    class NbconvertsOwn(HTMLExporter):
        def from_notebook_node(self, nb, resources=None, **kw):
            output, resources = super().from_notebook_node(nb, resources=resources, **kw)
            return feedback_html.offline_math(output), resources

    copy = shutil.copytree(course_root, tmp_path / "course", ignore=shutil.ignore_patterns("feedback"))
    runner = nbgrader_phases.InProcess(copy)
    runner.config.GenerateFeedback.exporter_class = NbconvertsOwn
    for student in STUDENTS:
        if (copy / "autograded" / student / A).is_dir():
            assert runner.run("generate_feedback", A, f"--student={student}", "--force").returncode == 0
    pages = sorted(path.relative_to(course_root) for path in course_root.glob(f"feedback/*/{A}/*.html"))
    assert pages == sorted(path.relative_to(copy) for path in copy.glob(f"feedback/*/{A}/*.html"))
    assert len(pages) >= 4 * 6  # every student with a notebook nbgrader could read
    for page in pages:
        assert (copy / page).read_bytes() == (course_root / page).read_bytes(), page


def test_feedback_text_is_html_escaped_once(course_root, graded):
    """The grader's messages (with < and ±) read the same in the feedback page as in the record."""
    message = next(
        check["message"]
        for check in record(course_root, "inst")["grade"]["criteria"]["force_control"]["checks"]
        if "<" in check["message"]
    )
    page = course_root / "feedback" / "inst" / A / "04_force_control.html"
    assert html.escape(message, quote=False) in page.read_text()
    assert message in page_text(page)


def _distinctive_solution_lines(root: Path) -> set[str]:
    """The reference answers: lines of solutions/*.py and of the solution regions that the release lacks."""
    release = "\n".join(cell.source for notebook in _read_all(root / "release" / A).values() for cell in notebook.cells)
    candidates = [line for path in sorted(course.SOLUTIONS.glob("*.py")) for line in path.read_text().splitlines()]
    for notebook in _read_all(root / "source" / A).values():
        for cell in notebook.cells:
            inside = False
            for line in cell.source.splitlines():
                inside = (inside or line.strip() == "### BEGIN SOLUTION") and line.strip() != "### END SOLUTION"
                candidates += [line] if inside else []
    lines = set()
    for line in candidates:
        line = line.strip()
        if len(line) >= 20 and not line.startswith(("#", '"""')) and line not in release:
            lines.add(line)
    return lines


def test_feedback_leaks_no_reference_code_and_shows_no_grader_traceback(course_root, graded):
    secret = _distinctive_solution_lines(course_root)
    assert len(secret) > 50 and any('"q1_deflection"' in line for line in secret)
    # the check can see a leak: the instructor's own feedback shows the code it handed in
    assert any(line in page_text(course_root / "feedback" / "inst" / A / "04_force_control.html") for line in secret)
    pages = sorted((course_root / "feedback").glob(f"*/{A}/*.html"))
    assert {p.parts[-3] for p in pages} == set(STUDENTS) - {"empty"}
    for page in pages:
        text = page_text(page)
        assert "Traceback (most recent call last)" not in text, page
        assert "Error Traceback" not in text, page
        if page.parts[-3] in ("blank", "cheat"):
            lines = {line.strip() for line in text.splitlines()}
            assert not secret & lines, (page, sorted(secret & lines)[:3])
            assert not any(line in text for line in secret), page


# -- 6. exports ----------------------------------------------------------------------------------------------


def test_grades_csv_has_one_row_per_student_with_the_records_total(course_root, graded):
    assert graded["csv"] == course_root / "grades.csv"
    rows = csv_rows(course_root)
    assert sorted(row["student_id"] for row in rows) == list(STUDENTS)
    for row in rows:
        assert float(row["max_score"]) == 100.0
        total = record(course_root, row["student_id"])["grade"]["total"]
        assert float(row["raw_score"]) == pytest.approx(total, abs=0.01), row["student_id"]
    assert course.gradebook_scores(course_root)["inst"] == 100.0


def test_a_gradescope_results_json_per_submission(course_root, graded):
    for student in STUDENTS:
        results = json.loads((course_root / "exports" / A / student / "results.json").read_text())
        total = record(course_root, student)["grade"]["total"]
        assert results["score"] == pytest.approx(total)
        assert results["tests"]
        for test in results["tests"]:
            assert set(test) >= {"name", "score", "max_score", "output"}
            assert test["name"].split(":")[0] in CRITERIA
            assert 0.0 <= test["score"] <= test["max_score"]
            assert isinstance(test["output"], str) and test["output"]
        assert sum(test["score"] for test in results["tests"]) == pytest.approx(total, abs=0.01)
        assert sum(test["max_score"] for test in results["tests"]) == pytest.approx(100.0)


# -- 8. clear errors -------------------------------------------------------------------------------------------


def test_a_student_folder_without_notebooks_scores_0_with_the_reason(course_root, graded):
    assert NO_NOTEBOOKS in graded["failed"]["empty"]
    grade = record(course_root, "empty")["grade"]
    assert grade["total"] == 0.0
    for criterion in grade["criteria"].values():
        assert criterion["score"] == 0.0
        assert any(NO_NOTEBOOKS in check["message"] for check in criterion["checks"])
    assert gradebook_totals(course_root)["empty"] == (0.0, 100.0)  # a row in the export, at 0
    (row,) = [row for row in csv_rows(course_root) if row["student_id"] == "empty"]
    assert row["raw_score"] == "0.0" and row["timestamp"] == TIMESTAMP[:19]
    assert {row["student"]: row["total"] for row in course.class_table(course_root, A)}["inst"] == 100.0


def test_a_course_without_nbgrader_config_is_refused_naming_the_file(tmp_path):
    shutil.copytree(course.COURSE_ROOT / "source" / A, tmp_path / "source" / A)
    with pytest.raises(course.CourseError, match=course.CONFIG_FILE):
        course.autograde(tmp_path, A)
    with pytest.raises(course.CourseError, match=course.CONFIG_FILE):
        course.release(tmp_path, A)


def test_a_course_without_submissions_is_refused(tmp_path):
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, tmp_path / course.CONFIG_FILE)
    with pytest.raises(course.CourseError, match="no submissions"):
        course.autograde(tmp_path, A)
    (tmp_path / "submitted" / "someone" / "lab06").mkdir(parents=True)  # another lab's only
    with pytest.raises(course.CourseError, match="no submissions"):
        course.autograde(tmp_path, A)


def test_an_unknown_student_is_refused(course_root, graded):
    with pytest.raises(course.CourseError, match="nobody"):
        course.autograde(course_root, A, students=["nobody"])


# -- 7. resuming, interruptions, two runs at once -------------------------------------------------------------


def _mtimes(root: Path, pattern: str) -> dict[str, int]:
    return {str(p.relative_to(root)): p.stat().st_mtime_ns for p in sorted(root.glob(pattern))}


def _forcelab(*arguments: str) -> list[str]:
    script = Path(sys.executable).parent / "forcelab"
    return [str(script), *arguments] if script.exists() else [sys.executable, "-m", "grader.cli", *arguments]


def _forget(root: Path, state: list[str] = (), record_of: list[str] = ()) -> None:
    """As if a run had stopped before these students reached the gradebook (state) or had a record."""
    path = root / ".forcelab" / "state" / f"{A}.json"
    saved = json.loads(path.read_text())
    for student in state:
        saved.pop(student)
    path.write_text(json.dumps(saved))
    for student in record_of:
        records.record_path(records_dir(root, A), student).unlink()


def test_a_second_run_grades_nobody_again_and_loses_no_row(course_root, graded):
    record_times = _mtimes(course_root, f".forcelab/records/{A}/*.json")
    autograded_times = _mtimes(course_root, f"autograded/*/{A}/*.ipynb")
    log = []
    again = course.autograde(course_root, A, jobs=2, feedback=False, log=log.append)
    assert again["graded"] == [] and sorted(again["skipped"]) == list(STUDENTS)
    assert again["failed"] == {}
    assert f"{len(STUDENTS)} already graded" in log[0]
    assert _mtimes(course_root, f".forcelab/records/{A}/*.json") == record_times  # records reused
    assert _mtimes(course_root, f"autograded/*/{A}/*.ipynb") == autograded_times  # nbgrader autograde skipped
    assert_gradebook_matches_records(course_root)
    assert sorted(row["student_id"] for row in csv_rows(course_root)) == list(STUDENTS)


def test_an_interrupted_run_resumes_where_it_stopped(course_root, graded):
    # blank lost its record (stopped while grading), cheat its gradebook step (stopped before nbgrader)
    _forget(course_root, state=["cheat"], record_of=["blank"])
    autograded_times = _mtimes(course_root, f"autograded/*/{A}/*.ipynb")
    resumed = course.autograde(course_root, A, jobs=2, feedback=False, log=lambda _: None)
    assert resumed["graded"] == ["blank"]
    after = _mtimes(course_root, f"autograded/*/{A}/*.ipynb")
    changed = {Path(p).parts[1] for p in after if after[p] != autograded_times.get(p)}
    assert changed == {"cheat"}  # the record was remade, its gradebook rows were already right
    assert record(course_root, "blank")["grade"]["total"] == 0.0
    assert_gradebook_matches_records(course_root)


def test_a_run_killed_in_the_gradebook_phase_resumes_and_completes(course_root, graded):
    _forget(course_root, state=["blank", "cheat"])
    process = subprocess.Popen(
        _forcelab("autograde", "--course", str(course_root), "-j", "1", "--no-feedback", "--no-export"),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    seen = b""
    try:
        while b"gradebook [" not in seen:  # one of the two students is in the gradebook, the other is being done
            chunk = process.stderr.read1(4096)
            assert chunk, f"forcelab autograde ended before its gradebook phase:\n{seen.decode()}"
            seen += chunk
        os.killpg(process.pid, signal.SIGKILL)  # the nbgrader it is running goes too
    finally:
        process.wait(timeout=60)
        process.stderr.close()
    state = json.loads((course_root / ".forcelab" / "state" / f"{A}.json").read_text())
    assert len({"blank", "cheat"} - set(state)) == 1  # one done, one interrupted
    resumed = course.autograde(course_root, A, jobs=1, feedback=False, log=lambda _: None)
    assert resumed["graded"] == [] and resumed["failed"] == {}
    state = json.loads((course_root / ".forcelab" / "state" / f"{A}.json").read_text())
    assert sorted(state) == list(STUDENTS)
    assert_gradebook_matches_records(course_root)


def test_a_run_refuses_or_waits_while_another_holds_the_course(course_root, graded):
    with course.course_lock(course_root, wait=False):
        with pytest.raises(course.CourseError, match="another `forcelab autograde` is running"):
            course.autograde(course_root, A, wait=False)
        refused = subprocess.run(
            _forcelab("autograde", "--course", str(course_root), "--no-wait"), capture_output=True, text=True
        )
        assert refused.returncode == 2
        assert "another `forcelab autograde` is running" in refused.stderr
        log, outcome = [], {}

        def waiting_run():
            outcome["result"] = course.autograde(course_root, A, feedback=False, export_grades=False, log=log.append)

        thread = threading.Thread(target=waiting_run)
        thread.start()
        time.sleep(2.0)
        assert thread.is_alive(), "the second run did not wait for the lock"
        assert any("waiting" in line for line in log)
    thread.join(timeout=120)
    assert not thread.is_alive()
    assert sorted(outcome["result"]["skipped"]) == list(STUDENTS)


def test_two_runs_at_once_leave_a_consistent_gradebook(course_root, graded):
    _forget(course_root, state=["blank", "cheat"])
    command = _forcelab("autograde", "--course", str(course_root), "--no-feedback")
    runs = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outputs = [run.communicate(timeout=300) for run in runs]
    assert [run.returncode for run in runs] == [0, 0], outputs
    waited = [err for _, err in outputs if "waiting for it to finish" in err]
    assert len(waited) == 1, [err[-2000:] for _, err in outputs]
    # the first run put the two students into the gradebook; the one that waited found nothing left to do
    assert sum("gradebook [" in err for _, err in outputs) == 1 and "gradebook [" not in waited[0]
    for out, _ in outputs:  # both print the whole class table
        assert all(f"\n{student} " in "\n" + out for student in STUDENTS), out
    assert_gradebook_matches_records(course_root)
    assert sorted(row["student_id"] for row in csv_rows(course_root)) == list(STUDENTS)
    assert not list((course_root / ".forcelab" / "records" / A).glob(".*.tmp"))


@pytest.mark.parametrize(
    "metadata",
    [
        {"grade": True, "grade_id": "a", "locked": True, "points": 2, "schema_version": 3, "solution": False},
        {"grade": True, "grade_id": "a", "locked": True, "points": "two", "schema_version": 3, "solution": False},
        {"grade": True, "locked": True, "points": 2, "schema_version": 3, "solution": False},
        {"grade": "yes", "grade_id": "a", "locked": True, "schema_version": 3, "solution": False},
        {"grade": True, "grade_id": "a", "locked": True, "points": 2, "schema_version": 1, "solution": False},
    ],
)
def test_the_compiled_metadata_check_passes_and_fails_cells_as_nbgraders_own(metadata):
    """CheckCellMetadataCompiled (the schema compiled once) against nbgrader's CheckCellMetadata: the same errors."""
    from nbgrader.nbgraderformat import MetadataValidator
    from nbgrader.preprocessors import CheckCellMetadata

    from grader.nbgrader_plugin import CheckCellMetadataCompiled, _MetadataValidatorCompiled

    def outcome(check):
        notebook = nbformat.v4.new_notebook(cells=[new_code_cell("x = 1", metadata={"nbgrader": dict(metadata)})])
        try:
            check(notebook)
        except Exception as error:  # noqa: BLE001 - the error itself is compared
            return type(error), str(error)
        return None

    validators = [outcome(v.validate_nb) for v in (MetadataValidator(), _MetadataValidatorCompiled())]
    checks = [outcome(lambda nb, c=c: c.preprocess(nb, {})) for c in (CheckCellMetadata(), CheckCellMetadataCompiled())]
    assert validators[0] == validators[1]
    assert checks[0] == checks[1]
