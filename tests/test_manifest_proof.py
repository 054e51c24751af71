"""Adding a notebook and a criterion is one manifest entry and its own files: the proof, on a copy of the repository.

The ``copy`` fixture copies the repository (no git, no venv), appends one entry
to the copy's ``forcelab/manifest.py`` (a seventh notebook of the core lab,
``07_tool_weight.ipynb``, exporting to a new student module ``tool_weight``,
graded by a new 5-point criterion ``tool_weight``) and writes that entry's own
files from ``tests/fixtures/extra_criterion/``: the instructor notebook, the
check module ``grader/checks/tool_weight.py`` and the self-check module
``forcelab/selfcheck/tool_weight.py``. No other file of the copy is edited.
Every command then runs the copy's code (``PYTHONPATH``; the student's process
runs the grader's own forcelab): the entry is released, self-checked, graded
through ``forcelab grade`` and ``nbgrader autograde``, shown in the feedback
and exported, and the manifest's contract test names the one piece the entry
still lacks (a bank bug aimed at it).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "fixtures" / "extra_criterion"
NOTEBOOK = "07_tool_weight.ipynb"
CRITERION = "tool_weight"
POINTS = 5.0  # the entry's criterion
LAB_TOTAL = 100.0  # the core lab's rubric before the entry
GENERATED = ("notebooks/release/", "notebooks/bundle", "notebooks/gradebook.db", "solutions/")  # `forcelab release`
NOT_COPIED = {".git", ".venv", "__pycache__", ".pytest_cache", ".ruff_cache", ".forcelab", "build", "wip"}

# releasing the copy, grading it twice and autograding one student through nbgrader: ~5 min on a busy machine
pytestmark = [pytest.mark.slow, pytest.mark.timeout(1800)]


def _ignore(folder, names) -> set[str]:
    return {n for n in names if n in NOT_COPIED or n.endswith(".egg-info")}


def run(copy: Path, *command: str, timeout: float = 900) -> subprocess.CompletedProcess:
    """A command in the copy, with the copy's packages first on the path."""
    environment = dict(os.environ)
    environment["PYTHONPATH"] = str(copy)
    environment["PATH"] = str(Path(sys.executable).parent) + os.pathsep + environment.get("PATH", "")
    return subprocess.run(
        list(command), cwd=copy, env=environment, capture_output=True, text=True, timeout=timeout, check=False
    )


def forcelab(copy: Path, *arguments: str) -> subprocess.CompletedProcess:
    return run(copy, sys.executable, "-m", "grader.cli", *arguments)


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Path:
    """The repository with the entry and its files added, released (``forcelab release``)."""
    copy = tmp_path_factory.mktemp("proof") / "forcelab"
    shutil.copytree(ROOT, copy, ignore=_ignore)
    for path in (copy / "notebooks").glob("*"):  # the course as committed (no grades or bundles of earlier runs)
        if path.name not in ("source", "release", "nbgrader_config.py", "README.md", ".gitignore"):
            shutil.rmtree(path) if path.is_dir() else path.unlink()
    # the entry, and its own files: nothing else is edited
    with open(copy / "forcelab" / "manifest.py", "a", encoding="utf-8") as manifest:
        manifest.write((FIXTURE / "manifest_entry.txt").read_text(encoding="utf-8"))
    shutil.copy(FIXTURE / NOTEBOOK, copy / "notebooks" / "source" / "lab07" / NOTEBOOK)
    shutil.copy(FIXTURE / "check_module.py", copy / "grader" / "checks" / f"{CRITERION}.py")
    shutil.copy(FIXTURE / "selfcheck_module.py", copy / "forcelab" / "selfcheck" / f"{CRITERION}.py")
    released = forcelab(copy, "release")
    assert released.returncode == 0, released.stdout + released.stderr[-3000:]
    return copy


def test_the_copys_manifest_has_the_entry_and_no_other_file_differs_but_its_own(copy):
    """The entry's own files are new; every other file of the copy but the manifest is the repository's."""
    own = {f"grader/checks/{CRITERION}.py", f"forcelab/selfcheck/{CRITERION}.py", f"notebooks/source/lab07/{NOTEBOOK}"}
    changed = []
    for path in sorted(copy.rglob("*")):
        relative = path.relative_to(copy).as_posix()
        top = ROOT / relative.split("/")[0]
        if not path.is_file() or relative.startswith(GENERATED) or not top.exists():
            continue  # made by forcelab release, or by the tests below (the class, a wrong submission)
        if {"__pycache__", ".forcelab"} & set(path.parts) or relative in own or relative == "forcelab/manifest.py":
            continue
        original = ROOT / relative
        if not original.exists() or original.read_bytes() != path.read_bytes():
            changed.append(relative)
    assert changed == [], f"files of the copy other than the entry's own differ from the repository: {changed}"
    text = (copy / "forcelab" / "manifest.py").read_text(encoding="utf-8")
    assert text.startswith((ROOT / "forcelab" / "manifest.py").read_text(encoding="utf-8")), "the entry is appended"


def test_the_entry_is_released_with_its_solution_and_its_autograder_cell(copy):
    release = copy / "notebooks" / "release" / "lab07" / NOTEBOOK
    assert release.exists(), "forcelab release did not release the new notebook"
    text = release.read_text(encoding="utf-8")
    assert "body_subtreemass" not in text, "the release holds the solution"
    assert "autograder_tool_weight" in text
    solution = (copy / "solutions" / "tool_weight.py").read_text(encoding="utf-8")
    assert "def probe_weight_world" in solution and "body_subtreemass" in solution


def _run_cells(copy: Path, notebook: Path) -> subprocess.CompletedProcess:
    """Every code cell of ``notebook`` run in one namespace, top to bottom, as a student's kernel runs them."""
    code = (
        "from forcelab import export\n"
        f"notebook = export.read_notebook({str(notebook)!r})\n"
        "namespace = {}\n"
        "for cell in notebook['cells']:\n"
        "    if cell['cell_type'] == 'code':\n"
        "        exec(export.cell_source(cell), namespace)\n"
    )
    return run(copy, sys.executable, "-c", code)


def test_the_entrys_self_check_passes_the_instructor_notebook_and_waits_for_the_releases_stub(copy):
    checked = _run_cells(copy, copy / "notebooks" / "source" / "lab07" / NOTEBOOK)
    assert checked.returncode == 0, checked.stdout + checked.stderr[-3000:]
    assert "Self-checks of probe_weight_world" in checked.stdout, checked.stdout
    assert "all 2 self-checks passed" in checked.stdout, checked.stdout
    blank = _run_cells(copy, copy / "notebooks" / "release" / "lab07" / NOTEBOOK)
    assert blank.returncode != 0 and "NotImplementedError" in blank.stderr, blank.stdout + blank.stderr[-3000:]


def test_forcelab_grade_scores_the_new_criterion_and_a_wrong_answer_gets_nothing(copy):
    graded = forcelab(copy, "grade", str(copy / "notebooks" / "source" / "lab07" / NOTEBOOK), "--json")
    assert graded.returncode == 0, graded.stderr[-3000:]
    result = json.loads(graded.stdout)
    assert result["max_total"] == LAB_TOTAL + POINTS
    criterion = result["criteria"][CRITERION]
    assert criterion["score"] == POINTS, criterion
    wrong = copy / "wrong"
    wrong.mkdir()
    (wrong / "tool_weight.py").write_text("def probe_weight_world(model, data):\n    return [0.0, 0.0, 9.81 * 0.45]\n")
    graded = forcelab(copy, "grade", str(wrong), "--json")
    assert graded.returncode == 0, graded.stderr[-3000:]
    criterion = json.loads(graded.stdout)["criteria"][CRITERION]
    assert criterion["score"] == 0.0 and "0 of 2 probes right" in criterion["checks"][0]["message"], criterion


@pytest.fixture(scope="module")
def autograded(copy) -> Path:
    """A course where one student submitted the blank release and the new notebook 07 filled in (the instructor's),
    autograded through nbgrader: 5 points of 105, all from the new criterion (the blank notebooks grade in seconds)."""
    course = copy / "class"
    course.mkdir()
    shutil.copy(copy / "notebooks" / "nbgrader_config.py", course / "nbgrader_config.py")
    shutil.copytree(copy / "notebooks" / "source", course / "source")
    shutil.copytree(copy / "notebooks" / "release" / "lab07", course / "submitted" / "ada" / "lab07")
    shutil.copy(copy / "notebooks" / "source" / "lab07" / NOTEBOOK, course / "submitted" / "ada" / "lab07" / NOTEBOOK)
    (course / "submitted" / "ada" / "lab07" / "timestamp.txt").write_text("2026-12-17 09:00:00.000000 UTC")
    released = forcelab(copy, "release", "--course", str(course))  # nbgrader's gradebook learns the assignment
    assert released.returncode == 0, released.stdout + released.stderr[-3000:]
    done = forcelab(copy, "autograde", "--course", str(course), "-j", "1")
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    return course


def test_nbgrader_autograde_records_the_new_criterions_points_in_the_gradebook(autograded):
    from nbgrader.api import Gradebook

    with Gradebook(f"sqlite:///{autograded / 'gradebook.db'}", "forcelab") as gradebook:
        cell = gradebook.find_grade(f"autograder_{CRITERION}", NOTEBOOK.removesuffix(".ipynb"), "lab07", "ada")
        assert (cell.score, cell.max_score) == (POINTS, POINTS)
    with open(autograded / "grades.csv", newline="") as handle:
        (row,) = list(csv.DictReader(handle))
    assert float(row["raw_score"]) == POINTS and float(row["max_score"]) == LAB_TOTAL + POINTS, row


def test_the_feedback_and_the_exports_show_the_new_criterion(autograded):
    feedback = autograded / "feedback" / "ada" / "lab07" / NOTEBOOK.replace(".ipynb", ".html")
    assert feedback.exists(), sorted(p.name for p in feedback.parent.glob("*"))
    assert "ForceLab grader: Tool weight: 5 / 5" in feedback.read_text(encoding="utf-8")
    results = json.loads((autograded / "exports" / "lab07" / "ada" / "results.json").read_text())
    names = [test["name"] for test in results["tests"]]
    assert any(name.startswith(f"{CRITERION}: ") for name in names), names
    assert results["score"] == POINTS


def test_the_contract_test_names_the_one_piece_the_entry_lacks(copy):
    checked = run(
        copy, sys.executable, "-m", "pytest", "tests/test_manifest.py", "-q", "-m", "not slow", "-p", "no:cacheprovider"
    )
    failed = [line for line in checked.stdout.splitlines() if line.startswith("FAILED")]
    assert len(failed) == 1 and "tool_weight" in failed[0] and "bank_bug" in failed[0], checked.stdout[-3000:]
    assert "no bug in tests/bank/ aims at tool_weight" in checked.stdout
