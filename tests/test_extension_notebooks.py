"""The extension assignment's notebooks (lab07_extensions): generated, clean, runnable.

* the source and release notebooks are committed without outputs;
* the committed release and ``solutions/`` match a fresh ``forcelab release --assignment lab07_extensions``;
* the release holds no solution code;
* every instructor notebook runs top to bottom headless (next to the core lab's sources, as ``../lab07``);
* every release notebook runs up to its first stub and stops there, on a kernel of the student
  bundle's venv (the bundle installed alone), beside the student's completed core lab.
"""

from __future__ import annotations

import shutil

import nbformat
import pytest
from student_env import complete_core_lab
from test_notebooks import (
    assert_stops_at_a_stub,
    assert_stops_with_one_line_and_names_no_unwritten_file,
    first_solution_cell,
    run_notebook,
)

from forcelab import manifest
from forcelab.export import EXTENSION_NOTEBOOKS, SOLUTION_MARKERS
from grader import course
from grader.layout import COURSE_ROOT, SOLUTIONS

ASSIGNMENT = "lab07_extensions"
SOURCE = COURSE_ROOT / "source" / ASSIGNMENT
RELEASE = COURSE_ROOT / "release" / ASSIGNMENT
SECONDS_PER_NOTEBOOK = 120.0  # [s] budget of one extension notebook, run headless


def _notebooks(folder):
    return {
        name: nbformat.read(folder / name, as_version=4) for name in EXTENSION_NOTEBOOKS if (folder / name).exists()
    }


def test_the_extension_assignment_has_its_notebooks_in_source_and_release():
    for name in EXTENSION_NOTEBOOKS:
        assert (SOURCE / name).exists(), f"source/{ASSIGNMENT}/{name} is missing"
        assert (RELEASE / name).exists(), f"release/{ASSIGNMENT}/{name} is missing (run `forcelab release`)"


@pytest.mark.parametrize("folder", [SOURCE, RELEASE], ids=["source", "release"])
def test_extension_notebooks_are_committed_without_outputs(folder):
    for name, notebook in _notebooks(folder).items():
        with_outputs = [i for i, cell in enumerate(notebook.cells) if cell.cell_type == "code" and cell.outputs]
        assert not with_outputs, f"{folder.name}/{name}: cells {with_outputs} have outputs"


def test_the_committed_extension_release_and_solutions_match_a_fresh_generation():
    assert course.drift(COURSE_ROOT, ASSIGNMENT, SOLUTIONS) == []


def test_the_extension_release_holds_no_solution_code():
    for name, notebook in _notebooks(RELEASE).items():
        for cell in notebook.cells:
            assert not any(marker in cell.source for marker in SOLUTION_MARKERS), f"{name}: a solution marker is left"
        solution_cells = [c for c in notebook.cells if c.metadata.get("nbgrader", {}).get("solution")]
        assert solution_cells, f"{name}: no stub cells"
        assert all("raise NotImplementedError()" in c.source for c in solution_cells), f"{name}: a stub has code"


@pytest.fixture(scope="module")
def extension_folder(tmp_path_factory):
    """A course-like folder: the core lab's instructor sources as ../lab07, beside a given extension folder."""

    def make(kind: str):
        root = tmp_path_factory.mktemp(kind)
        shutil.copytree(COURSE_ROOT / "source" / "lab07", root / "lab07")
        shutil.copytree(SOURCE if kind == "source" else RELEASE, root / ASSIGNMENT)
        return root / ASSIGNMENT

    return make


@pytest.fixture(scope="module")
def source_runs(extension_folder):
    folder = extension_folder("source")
    return {name: run_notebook(folder / name) for name in EXTENSION_NOTEBOOKS if (folder / name).exists()}


@pytest.fixture(scope="module")
def release_runs(student_environments):
    """The release notebooks as handed out, run where students run them: the extensions' student bundle
    installed alone in a fresh venv (tests/test_student_bundle.py), its notebooks beside the student's
    completed core lab (``../lab07``)."""
    student = student_environments(ASSIGNMENT)
    root = student.home / "release-run"
    root.mkdir()
    (root / "lab07").symlink_to(complete_core_lab(student))
    shutil.copytree(student.bundle_dir / ASSIGNMENT, root / ASSIGNMENT)
    folder = root / ASSIGNMENT
    return {name: run_notebook(folder / name, student) for name in EXTENSION_NOTEBOOKS if (folder / name).exists()}


@pytest.mark.slow
@pytest.mark.parametrize("name", EXTENSION_NOTEBOOKS)
def test_extension_instructor_notebook_runs_headless_without_errors_within_its_time(source_runs, name):
    run = source_runs[name]
    assert run.failed_cell is None, run.where()
    assert run.seconds < SECONDS_PER_NOTEBOOK, f"{name} took {run.seconds:.0f} s (budget {SECONDS_PER_NOTEBOOK:.0f} s)"


@pytest.mark.slow
@pytest.mark.parametrize("name", EXTENSION_NOTEBOOKS)
def test_extension_release_notebook_runs_up_to_its_first_stub_and_stops_there(release_runs, name):
    run = release_runs[name]
    assert_stops_at_a_stub(run, first_solution_cell(run.notebook))


@pytest.mark.slow
@pytest.mark.parametrize("name", EXTENSION_NOTEBOOKS)
def test_a_blank_extension_notebook_stops_with_one_short_line_that_says_what_to_write(release_runs, name):
    """Only the core lab's modules, which the student wrote in ../lab07, are named as "yours"."""
    assert_stops_with_one_line_and_names_no_unwritten_file(release_runs[name], written=manifest.LAB07.module_names)
