"""What students receive: the bundle ``forcelab release`` writes, installed alone on a student's machine.

* the wheel holds the student-side library only (what the release notebooks import, the scene
  assets, the student JupyterLab launcher): no grader, no solutions, no instructor notebooks;
* nothing in the bundle contains solution code or the grader's hidden-check data;
* installed alone in a fresh venv it cannot see the repository, and nbgrader's Validate works
  there: a notebook filled with a correct answer passes, the untouched one fails;
* the instructor's install keeps the grader;
* the README's student quickstart starts from the bundle.

The release notebooks' runs up to their first stub happen in this same venv
(``tests/test_notebooks.py``, the ``release_runs`` fixture).
"""

from __future__ import annotations

import importlib.metadata
import re
import zipfile
from pathlib import Path

import nbformat
import pytest
from student_env import repository_visible
from test_notebooks import RELEASE, SOURCE, distinctive_solution_lines, read

from forcelab import manifest
from forcelab.export import NOTEBOOKS
from grader import bundle, course
from grader.layout import ASSIGNMENT, COURSE_ROOT, REPO_ROOT

MIN_DISTINCTIVE = 16  # [characters] a grader line at least this long, found nowhere in the student side, is its own


def wheel_names(environment) -> list[str]:
    with zipfile.ZipFile(next(environment.bundle_dir.glob("*.whl"))) as wheel:
        return wheel.namelist()


def test_the_wheel_holds_the_student_side_library_and_nothing_of_the_instructors(student_environment):
    names = wheel_names(student_environment)
    outside = [n for n in names if not n.startswith(("forcelab/", "forcelab_student-"))]
    assert outside == [], f"files outside the forcelab package in the student wheel: {outside}"
    modules = {n[: -len(".py")].replace("/", ".").removesuffix(".__init__") for n in names if n.endswith(".py")}
    needed = set(bundle.student_modules([RELEASE]))
    assert needed <= modules, f"modules the release notebooks need are missing: {sorted(needed - modules)}"
    for module in ("forcelab.scene", "forcelab.experiments", "forcelab.plots", "forcelab.video", "forcelab.export"):
        assert module in modules, f"{module} is not in the student wheel"
    assert {"forcelab.selfcheck.jacobian", "forcelab.selfcheck.impedance", "forcelab.studentlab"} <= modules
    grader_side = {"forcelab.harness", "forcelab.confine", "forcelab.wire"}  # the grader's sandbox, not the student's
    assert not modules & grader_side, f"grader-side modules in the student wheel: {sorted(modules & grader_side)}"
    assets = {n for n in names if n.startswith("forcelab/assets/")}
    assert "forcelab/assets/arm-contact-table.xml" in assets, assets
    notebooks = sorted(p.name for p in (student_environment.bundle_dir / ASSIGNMENT).glob("*.ipynb"))
    assert notebooks == sorted(NOTEBOOKS)
    selfchecks = {criterion.selfcheck for criterion in manifest.get(ASSIGNMENT).criteria}
    assert selfchecks <= modules, f"the manifest's self-checks missing from the wheel: {sorted(selfchecks - modules)}"


def grader_only_lines() -> set[str]:
    """Lines of the grader and the reference solutions that occur nowhere on the student side (hidden-check data)."""
    student_side = set()
    for path in (REPO_ROOT / "forcelab").rglob("*.py"):
        student_side |= {line.strip() for line in path.read_text(encoding="utf-8").splitlines()}
    for notebook in read(RELEASE).values():
        for cell in notebook.cells:
            student_side |= {line.strip() for line in cell.source.splitlines()}
    lines = set()
    grader_code = [p for p in (REPO_ROOT / "grader").rglob("*.py") if p.name != "bundle.py"]  # it writes the bundle
    for path in [*grader_code, *(REPO_ROOT / "solutions").glob("*.py")]:
        for line in path.read_text(encoding="utf-8").splitlines():
            stripped = line.strip()
            if len(stripped) >= MIN_DISTINCTIVE and stripped not in student_side and not stripped.startswith("#"):
                lines.add(stripped)
    return lines


def test_nothing_in_the_bundle_contains_solution_code_or_hidden_check_data(student_environment):
    texts = bundle.bundle_texts(student_environment.bundle_dir)
    assert any(name.endswith("forcelab/selfcheck/jacobian.py") for name in texts), "the wheel was not read"
    assert leaks(texts) == []


def leaks(texts: dict[str, str]) -> list[str]:
    """Solution code and hidden-check data in ``texts``: one line per finding.

    A file leaks a solution cell when it holds two of that cell's distinctive lines (or its only one):
    a single generic line (``jac_pos = np.zeros((3, model.nv))``) is also in the lab's given code.
    """
    solution_cells = distinctive_solution_lines(read(SOURCE))
    hidden = grader_only_lines()
    # the scan has something to find: the grader's hidden circles and scene variants, the solutions' bodies
    assert sum(map(len, solution_cells.values())) > 50 and len(hidden) > 500
    found = []
    for where, text in texts.items():
        lines = {line.strip() for line in text.splitlines()}
        for marker in ("### BEGIN SOLUTION", "### BEGIN HIDDEN TESTS", "from grader", "import grader"):
            if marker in lines or any(line.startswith(marker) for line in lines):
                found.append(f"{where}: {marker!r}")
        if where.endswith("!json"):  # the notebook's raw JSON: its cells are scanned as code below
            continue
        for (notebook, cell_id), solution_lines in solution_cells.items():
            common = lines & solution_lines
            if solution_lines and len(common) >= min(2, len(solution_lines)):
                found.append(f"{where}: the solution of {notebook} {cell_id}: {sorted(common)[:2]}")
        found += [f"{where}: grader line {line!r}" for line in sorted(lines & hidden)[:3]]
    return found


def test_the_scan_finds_solution_code_and_grader_data_when_they_are_there(tmp_path):
    leaky = tmp_path / "leaky"
    (leaky / ASSIGNMENT).mkdir(parents=True)
    source = nbformat.read(SOURCE / "02_jacobian.ipynb", as_version=4)
    nbformat.write(source, leaky / ASSIGNMENT / "02_jacobian.ipynb")
    with zipfile.ZipFile(leaky / "x.whl", "w") as wheel:
        wheel.writestr("forcelab/checks.py", (REPO_ROOT / "grader" / "checks" / "surface_following.py").read_text())
    texts = bundle.bundle_texts(leaky)
    found = leaks(texts)
    assert any(line.startswith(f"{ASSIGNMENT}/02_jacobian.ipynb: the solution of 02_jacobian.ipynb") for line in found)
    assert any(line.startswith(f"{ASSIGNMENT}/02_jacobian.ipynb: '### BEGIN SOLUTION'") for line in found)
    assert any(line.startswith("x.whl!forcelab/checks.py: grader line") for line in found), found


def test_the_student_venv_cannot_see_the_repository(student_environment):
    assert repository_visible(student_environment) == []
    no_grader = student_environment.run("-c", "import grader")
    assert "ModuleNotFoundError" in no_grader.stderr
    assert not (student_environment.venv / "bin" / "forcelab").exists(), "the instructor's command is installed"
    assert (student_environment.venv / "bin" / "forcelab-lab").exists(), "the student JupyterLab launcher is missing"
    scene = student_environment.run("-c", "from forcelab import scene; print(scene.ASSET_DIR); scene.make_scene()")
    assert scene.returncode == 0, scene.stderr
    assert scene.stdout.strip().startswith(str(student_environment.venv)), scene.stdout


def validate(environment, folder: Path, name: str):
    return environment.run("-m", "nbgrader", "validate", name, cwd=folder, timeout=300)


def test_validate_in_the_student_venv_passes_a_correct_notebook_and_fails_the_untouched_one(student_environment):
    filled = student_environment.home / "validate-filled"
    filled.mkdir()
    nbformat.write(course.student_notebooks(COURSE_ROOT, ASSIGNMENT)["02_jacobian.ipynb"], filled / "02_jacobian.ipynb")
    passed = validate(student_environment, filled, "02_jacobian.ipynb")
    assert passed.returncode == 0 and "Success! Your notebook passes all the tests." in passed.stdout, (
        passed.stdout[-2000:] + passed.stderr[-2000:]
    )
    untouched = validate(student_environment, student_environment.home / ASSIGNMENT, "02_jacobian.ipynb")
    assert "Success!" not in untouched.stdout
    assert re.search(r"VALIDATION FAILED|failed|NotImplementedError", untouched.stdout), untouched.stdout[-2000:]


def test_the_instructors_install_keeps_the_grader():
    scripts = {entry.name: entry.value for entry in importlib.metadata.entry_points(group="console_scripts")}
    assert scripts.get("forcelab") == "grader.cli:main"
    import grader.checks.surface_following  # noqa: F401 - importable where the instructor installed ForceLab

    assert (REPO_ROOT / "solutions" / "impedance_controller.py").is_file()


def readme_section(title: str) -> str:
    text = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    match = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", text, re.S | re.M)
    assert match, f"README has no section {title!r}"
    return match.group(1)


def test_the_readme_student_quickstart_starts_from_the_bundle():
    quickstart = readme_section("Student quickstart")
    assert "forcelab_student-" in quickstart and "pip install" in quickstart, quickstart
    assert "forcelab-lab" in quickstart, quickstart
    for hands_out_the_answers in ("./scripts/setup", "cp -r notebooks/release", "forcelab grade"):
        assert hands_out_the_answers not in quickstart, f"the student quickstart says {hands_out_the_answers!r}"


@pytest.mark.parametrize("name", ["README.md"])
def test_the_bundle_readme_says_how_to_install_and_start(student_environment, name):
    text = (student_environment.bundle_dir / name).read_text(encoding="utf-8")
    wheel = next(student_environment.bundle_dir.glob("*.whl")).name
    assert f"pip install {wheel}" in text and f"forcelab-lab {ASSIGNMENT}" in text, text
