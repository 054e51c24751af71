"""The lab's notebooks as they are committed: clean, in step with their sources, safe to hand out, and runnable.

* every committed notebook is a valid notebook without outputs;
* the committed student release and ``solutions/`` are what a fresh generation
  from the instructor notebooks gives (and an edited source is caught);
* the student release holds no solution code, and every autograder cell is
  there with the rubric's points;
* every instructor notebook runs top to bottom, headless, within its time budget;
* every release notebook runs cleanly up to its first student stub and stops there
  with that stub's ``NotImplementedError``;
* the notebook code passes ``ruff``.

The notebook runs are slow (``-m "not slow"`` skips them). Each notebook runs once,
in a module-scoped fixture, in a temporary copy of its folder, so the modules that
``forcelab.use_student_code()`` writes never land in the repository.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import nbformat
import pytest
from jupyter_client import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

from forcelab.export import NOTEBOOKS, SOLUTION_MARKERS
from grader import course
from grader.rubric import CELL_POINTS, CRITERIA

ROOT = Path(__file__).resolve().parent.parent
COURSE_ROOT = ROOT / "notebooks"
ASSIGNMENT = course.ASSIGNMENT
SOURCE = COURSE_ROOT / "source" / ASSIGNMENT
RELEASE = COURSE_ROOT / "release" / ASSIGNMENT
RUFF = Path(sys.executable).parent / "ruff"

SECONDS_PER_NOTEBOOK = 180.0  # [s] budget of one source notebook, run headless (the README promises well under 2 min)
SECONDS_PER_CELL = 600  # [s] nbclient's per-cell timeout: a hung cell fails instead of blocking the run
BEGIN, END = SOLUTION_MARKERS
STUB = "raise NotImplementedError()"
# Release notebooks that, handed out blank, cannot reach their own stub: the cell that checks the earlier
# notebooks' code stops them first (with NotImplementedYet, naming what is still a stub).
STOPPED_BY_EARLIER_CODE = {"06_analysis.ipynb": "nb06_student_code"}


# -- reading notebooks ----------------------------------------------------------


def nbgrader_metadata(cell) -> dict:
    return cell.metadata.get("nbgrader", {})


def grade_id(cell) -> str | None:
    return nbgrader_metadata(cell).get("grade_id")


def is_solution_cell(cell) -> bool:
    return bool(nbgrader_metadata(cell).get("solution"))


def read(folder: Path) -> dict[str, nbformat.NotebookNode]:
    return {name: nbformat.read(folder / name, as_version=4) for name in NOTEBOOKS}


def split_solution_regions(cell) -> tuple[list[str], list[str]]:
    """(lines inside ``### BEGIN/END SOLUTION`` regions, lines outside them), stripped, markers dropped.

    A solution cell without markers is all solution (nbgrader replaces it whole).
    """
    lines = cell.source.splitlines()
    if is_solution_cell(cell) and not any(line.strip() == BEGIN for line in lines):
        return [line.strip() for line in lines], []
    inside, outside, in_region = [], [], False
    for line in lines:
        stripped = line.strip()
        if stripped == BEGIN:
            in_region = True
        elif stripped == END:
            in_region = False
        else:
            (inside if in_region else outside).append(stripped)
    return inside, outside


def distinctive_solution_lines(sources: dict[str, nbformat.NotebookNode]) -> dict[tuple[str, str], set[str]]:
    """{(notebook, grade_id): the solution lines of that cell that occur nowhere outside a solution region}.

    Lines outside the regions (signatures, docstrings, given code) are in the release by design, and
    so are short generic lines (``else:``, ``return x``): neither tells a solution apart.
    """
    outside_everywhere = set()
    for notebook in sources.values():
        for cell in notebook.cells:
            outside_everywhere.update(split_solution_regions(cell)[1])
    distinctive = {}
    for name, notebook in sources.items():
        for cell in notebook.cells:
            if is_solution_cell(cell):
                inside, _ = split_solution_regions(cell)
                distinctive[(name, grade_id(cell))] = {
                    line for line in inside if len(line) >= 12 and line not in outside_everywhere
                }
    return distinctive


def solution_code_found(
    notebooks: dict[str, nbformat.NotebookNode], distinctive: dict[tuple[str, str], set[str]]
) -> list[str]:
    """Where ``notebooks`` contain solution markers or distinctive solution lines: one line per finding."""
    found = []
    for name, notebook in notebooks.items():
        for index, cell in enumerate(notebook.cells):
            lines = {line.strip() for line in cell.source.splitlines()}
            for marker in SOLUTION_MARKERS:
                if marker in cell.source:
                    found.append(f"{name} cell {index} ({grade_id(cell)}): the marker {marker!r}")
            for (origin, solution_id), solution_lines in distinctive.items():
                for line in sorted(lines & solution_lines):
                    found.append(f"{name} cell {index} ({grade_id(cell)}): {line!r} from {origin} {solution_id}")
    return found


# -- running notebooks ----------------------------------------------------------


@dataclass
class Run:
    """How one notebook run went: its time, and the first cell that raised (if any)."""

    name: str
    notebook: nbformat.NotebookNode
    seconds: float = 0.0
    failed_cell: int | None = None  # index into notebook.cells
    ename: str = ""
    evalue: str = ""
    is_not_implemented: bool = False  # the error is a NotImplementedError (or a subclass), asked of the kernel
    executed: list[int] = field(default_factory=list)  # code cells that ran, in order

    def where(self) -> str:
        if self.failed_cell is None:
            return f"{self.name}: no error"
        cell = self.notebook.cells[self.failed_cell]
        return f"{self.name} cell {self.failed_cell} ({grade_id(cell)}): {self.ename}: {self.evalue}"


IS_NOT_IMPLEMENTED = "import sys as _sys\nprint(isinstance(getattr(_sys, 'last_value', None), NotImplementedError))"


def run_notebook(path: Path, student=None) -> Run:
    """Execute the notebook at ``path`` (the kernel's cwd is its folder) until its first error.

    ``student``: a :class:`student_env.StudentEnvironment` whose Python runs the kernel (default: this one's).
    """
    notebook = nbformat.read(path, as_version=4)
    run = Run(path.name, notebook)
    on_student = {"km": student.kernel_manager()} if student is not None else {}
    client = NotebookClient(
        notebook,
        kernel_name=on_student["km"].kernel_name if student is not None else "python3",
        timeout=SECONDS_PER_CELL,
        resources={"metadata": {"path": str(path.parent)}},
        **on_student,
    )
    start = time.perf_counter()
    with client.setup_kernel(**({"env": student.environment()} if student is not None else {})):
        for index, cell in enumerate(notebook.cells):
            if cell.cell_type != "code":
                continue
            try:
                client.execute_cell(cell, index)
                run.executed.append(index)
            except CellExecutionError as error:
                run.seconds = time.perf_counter() - start
                run.failed_cell, run.ename, run.evalue = index, error.ename, error.evalue
                # IPython keeps the last exception in sys.last_value: ask the kernel what it really was.
                probe = nbformat.v4.new_code_cell(IS_NOT_IMPLEMENTED)
                notebook.cells.append(probe)  # nbclient writes an executed cell back into the notebook
                try:
                    client.execute_cell(probe, len(notebook.cells) - 1)
                finally:
                    notebook.cells.pop()
                text = "".join(output.get("text", "") for output in probe.outputs)
                run.is_not_implemented = text.strip() == "True"
                break
        else:
            run.seconds = time.perf_counter() - start
    return run


def run_in_order(folder: Path, student=None) -> dict[str, Run]:
    """Run the lab's notebooks found in ``folder`` in notebook order (later ones import the earlier ones' code)."""
    runs = {}
    for name in NOTEBOOKS:
        if (folder / name).exists():
            runs[name] = run_notebook(folder / name, student)
            print(f"{folder.name}/{name}: {runs[name].seconds:6.1f} s, {runs[name].where()}")
    return runs


def first_solution_cell(notebook: nbformat.NotebookNode) -> int:
    return next(index for index, cell in enumerate(notebook.cells) if is_solution_cell(cell))


# -- 1. committed notebooks are clean ---------------------------------------------


def committed_notebooks() -> list[str]:
    listed = subprocess.run(
        ["git", "ls-files", "*.ipynb"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.split()
    return sorted(listed)


def test_the_repository_commits_all_twelve_lab_notebooks():
    expected = [f"notebooks/{kind}/{ASSIGNMENT}/{name}" for kind in ("release", "source") for name in NOTEBOOKS]
    assert set(expected) <= set(committed_notebooks())


@pytest.mark.parametrize("path", committed_notebooks())
def test_committed_notebook_is_valid_and_has_no_outputs(path):
    notebook = nbformat.read(ROOT / path, as_version=4)
    nbformat.validate(notebook)
    dirty = [
        f"cell {index}: {len(cell.outputs)} outputs, execution_count {cell.execution_count}"
        for index, cell in enumerate(notebook.cells)
        if cell.cell_type == "code" and (cell.outputs or cell.execution_count is not None)
    ]
    assert not dirty, f"{path} was committed with outputs (jupyter nbconvert --clear-output --inplace): {dirty}"


# -- 2. release and solutions are in step with the sources -------------------------


def test_committed_release_and_solutions_match_a_fresh_generation():
    assert course.drift() == []


def test_an_edited_source_notebook_is_reported_as_drift(tmp_path):
    course_copy = tmp_path / "notebooks"
    shutil.copytree(COURSE_ROOT, course_copy, ignore=shutil.ignore_patterns("gradebook.db", ".ipynb_checkpoints"))
    solutions_copy = tmp_path / "solutions"
    shutil.copytree(course.SOLUTIONS, solutions_copy)
    path = course_copy / "source" / ASSIGNMENT / "02_jacobian.ipynb"
    notebook = nbformat.read(path, as_version=4)
    cell = next(cell for cell in notebook.cells if grade_id(cell) == "nb02_compute_jacobian")
    # the docstring is outside the solution region: it is in the release and in solutions/
    cell.source = cell.source.replace("world axes.", "world axes (edited).", 1)
    nbformat.write(notebook, path)

    problems = course.drift(course_copy, ASSIGNMENT, solutions_copy)

    assert any(line.startswith(f"release/{ASSIGNMENT}/02_jacobian.ipynb differs") for line in problems), problems
    assert any(line.startswith("solutions/impedance_controller.py differs") for line in problems), problems
    assert len(problems) == 2, problems


# -- 3. the student release holds no solution code; the autograder cells are there ------


def test_the_student_release_holds_no_solution_code():
    sources = read(SOURCE)
    distinctive = distinctive_solution_lines(sources)
    # the check has something to look for in every solution cell, and finds each one where it is
    in_sources = "\n".join(solution_code_found(sources, distinctive))
    assert [key for key in distinctive if f"from {key[0]} {key[1]}" not in in_sources] == []

    assert solution_code_found(read(RELEASE), distinctive) == []


def test_every_solution_region_is_a_stub_in_the_release():
    release = read(RELEASE)
    for name, notebook in read(SOURCE).items():
        released = {grade_id(cell): cell for cell in release[name].cells}
        for cell in notebook.cells:
            if not is_solution_cell(cell):
                continue
            regions = max(1, sum(line.strip() == BEGIN for line in cell.source.splitlines()))
            stub = released.get(grade_id(cell))
            assert stub is not None, f"{name}: the solution cell {grade_id(cell)} is missing from the release"
            assert is_solution_cell(stub), f"{name}: {grade_id(cell)} is no longer a solution cell in the release"
            stubs = sum(line.strip() == STUB for line in stub.source.splitlines())
            assert stubs == regions, f"{name} {grade_id(cell)}: {stubs} stubs for {regions} solution regions"


@pytest.mark.parametrize("folder", [SOURCE, RELEASE], ids=["source", "release"])
def test_every_autograder_cell_is_there_with_the_rubric_points(folder):
    found = {}
    for name, notebook in read(folder).items():
        for cell in notebook.cells:
            cell_id = grade_id(cell) or ""
            if not cell_id.startswith("autograder_"):
                continue
            assert cell_id not in found, f"{cell_id} is in both {found[cell_id][0]} and {name}"
            metadata = nbgrader_metadata(cell)
            assert cell.cell_type == "code", f"{name} {cell_id} is not a code cell"
            assert metadata.get("grade") is True and metadata.get("locked") is True, f"{name} {cell_id}: {metadata}"
            assert not metadata.get("solution"), f"{name} {cell_id} is a solution cell"
            header = re.match(r"# AUTOGRADER - .+ \((\d+) points\)\. Do not edit or delete this cell\.", cell.source)
            assert header, f"{name} {cell_id} does not start with the autograder header: {cell.source[:80]!r}"
            assert float(header.group(1)) == metadata.get("points"), f"{name} {cell_id}: header and points differ"
            found[cell_id] = (name, metadata.get("points"))
    points = {cell_id: points for cell_id, (_, points) in found.items()}
    assert points == {f"autograder_{name}": value for name, value in CELL_POINTS.items()}
    assert sum(points.values()) == sum(CRITERIA.values()) == 100.0


# -- 4. the instructor notebooks run --------------------------------------------


@pytest.fixture(scope="module")
def source_runs(tmp_path_factory) -> dict[str, Run]:
    """The six instructor notebooks, run in order in a temporary copy of the source folder."""
    folder = tmp_path_factory.mktemp("source") / ASSIGNMENT
    shutil.copytree(SOURCE, folder)
    return run_in_order(folder)


def test_the_notebooks_run_on_this_environments_python_kernel():
    assert KernelManager(kernel_name="python3").format_kernel_cmd()[0] == sys.executable


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_instructor_notebook_runs_headless_without_errors_within_its_time(source_runs, name, record_property):
    run = source_runs[name]
    record_property("seconds", round(run.seconds, 1))
    assert run.failed_cell is None, run.where()
    assert run.seconds < SECONDS_PER_NOTEBOOK, f"{name} took {run.seconds:.0f} s (budget {SECONDS_PER_NOTEBOOK:.0f} s)"


# -- 5. the release notebooks stop at their first stub ------------------------------


@pytest.fixture(scope="module")
def release_runs(student_environment) -> dict[str, Run]:
    """The six release notebooks as handed out (every stub still in), run in order where students run them.

    That is a copy of the student bundle's notebooks, on a kernel of the student's venv: the bundle
    installed alone, which cannot see the repository (tests/test_student_bundle.py).
    """
    folder = student_environment.home / "release-run" / ASSIGNMENT
    shutil.copytree(student_environment.bundle_dir / ASSIGNMENT, folder)
    return run_in_order(folder, student_environment)


def test_the_release_runs_on_the_student_venvs_kernel_with_the_bundles_forcelab(student_environment, tmp_path):
    probe = nbformat.v4.new_notebook(
        cells=[nbformat.v4.new_code_cell("import sys, forcelab\nprint(sys.executable)\nprint(forcelab.__file__)")]
    )
    nbformat.write(probe, tmp_path / "probe.ipynb")
    run = run_notebook(tmp_path / "probe.ipynb", student_environment)
    assert run.failed_cell is None, run.where()
    executable, forcelab_file = run.notebook.cells[0].outputs[0]["text"].split()
    assert executable == str(student_environment.python)
    assert forcelab_file.startswith(str(student_environment.venv)), forcelab_file


@pytest.fixture(scope="module")
def analysis_run_after_earlier_notebooks(tmp_path_factory) -> Run:
    """Release 06 next to notebooks 01-05 completed with the instructor's solution cells."""
    folder = tmp_path_factory.mktemp("completed") / ASSIGNMENT
    folder.mkdir()
    for name, notebook in course.student_notebooks(COURSE_ROOT, ASSIGNMENT).items():
        if name != "06_analysis.ipynb":
            nbformat.write(notebook, folder / name)
    shutil.copy(RELEASE / "06_analysis.ipynb", folder / "06_analysis.ipynb")
    run = run_notebook(folder / "06_analysis.ipynb")
    print(f"06_analysis.ipynb after completed 01-05: {run.seconds:6.1f} s, {run.where()}")
    return run


def assert_stops_at_a_stub(run: Run, first_allowed: int) -> None:
    assert run.failed_cell is not None, f"{run.name} ran to the end: it has no stub that stops it"
    assert run.is_not_implemented, f"{run.where()} (expected the stub's NotImplementedError)"
    assert run.failed_cell >= first_allowed, (
        f"{run.where()}: it fails before cell {first_allowed}, the first cell it may stop at"
    )
    code_before = [i for i, cell in enumerate(run.notebook.cells[: run.failed_cell]) if cell.cell_type == "code"]
    assert run.executed == code_before, f"{run.name}: cells {sorted(set(code_before) - set(run.executed))} did not run"
    errors = [i for i in code_before if any(o.output_type == "error" for o in run.notebook.cells[i].outputs)]
    assert not errors, f"{run.name}: cells {errors} raised before the stub"


@pytest.mark.slow
@pytest.mark.parametrize("name", [name for name in NOTEBOOKS if name not in STOPPED_BY_EARLIER_CODE])
def test_release_notebook_runs_up_to_its_first_stub_and_stops_there(release_runs, name):
    run = release_runs[name]
    assert_stops_at_a_stub(run, first_solution_cell(run.notebook))


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(STOPPED_BY_EARLIER_CODE))
def test_blank_release_notebook_stops_at_the_check_of_the_earlier_notebooks_code(release_runs, name):
    run = release_runs[name]
    check_cell = next(i for i, cell in enumerate(run.notebook.cells) if grade_id(cell) == STOPPED_BY_EARLIER_CODE[name])
    assert_stops_at_a_stub(run, check_cell)
    assert run.failed_cell == check_cell, run.where()


@pytest.mark.slow
def test_analysis_release_runs_up_to_its_answers_stub_once_the_earlier_notebooks_are_done(
    analysis_run_after_earlier_notebooks,
):
    run = analysis_run_after_earlier_notebooks
    assert_stops_at_a_stub(run, first_solution_cell(run.notebook))


def stop_message(run: Run) -> list[str]:
    """The traceback lines of the error that stopped ``run`` (what the student sees under the cell)."""
    cell = run.notebook.cells[run.failed_cell]
    return [line for output in cell.outputs if output.output_type == "error" for line in output.traceback]


@pytest.mark.slow
@pytest.mark.parametrize("name", NOTEBOOKS)
def test_a_blank_release_notebook_stops_with_one_short_line_that_says_what_to_write(release_runs, name):
    assert_stops_with_one_line_and_names_no_unwritten_file(release_runs[name])


def assert_stops_with_one_line_and_names_no_unwritten_file(run: Run, written: tuple[str, ...] = ()) -> None:
    """The stub stops the run with one short line ("not implemented yet"); nothing before it names unwritten files.

    ``written``: the student modules the student did write (beside the notebook, or in ``../lab07``).
    """
    lines = stop_message(run)
    assert len(lines) == 1 and "not implemented yet" in lines[0], f"{run.where()}: {lines}"
    assert len(lines[0]) < 400, lines[0]
    outputs = [output for cell in run.notebook.cells[: run.failed_cell] for output in cell.get("outputs", [])]
    printed = "".join(output.get("text", "") for output in outputs)
    named = set(re.findall(r"using your (\w+)\.py", printed))
    unwritten = sorted(named - set(written)) or (["using your ..."] if not written and "using your" in printed else [])
    assert not unwritten, f"{run.name} names files the student has not written: {unwritten}"


@pytest.mark.slow
def test_the_analysis_answers_stub_stops_with_one_line_that_says_what_to_write(analysis_run_after_earlier_notebooks):
    lines = stop_message(analysis_run_after_earlier_notebooks)
    assert len(lines) == 1 and "this cell is not implemented yet" in lines[0], lines


# -- 6. lint ----------------------------------------------------------------------


def test_the_notebook_code_passes_ruff():
    completed = subprocess.run(
        [str(RUFF), "check", "--no-cache", "notebooks/source"], cwd=ROOT, capture_output=True, text=True
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr


def test_ruff_checks_the_source_notebooks_themselves():
    """ruff only lints notebooks it is told to include (pyproject's extend-include): make sure it sees them."""
    completed = subprocess.run(
        [str(RUFF), "check", "--no-cache", "--show-files", "notebooks/source"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    )
    listed = {Path(line.strip()).name for line in completed.stdout.splitlines() if line.strip()}
    assert set(NOTEBOOKS) <= listed, completed.stdout
