"""What students receive: the bundle ``forcelab release`` writes, installed alone on a student's machine.

Every assignment of the lab manifest (:data:`forcelab.manifest.ASSIGNMENTS`: the core lab and its
extensions) has its own bundle, and each is checked here, in a fresh venv of its own:

* the wheel holds the student-side library only (what the release notebooks import, the scene
  assets, the student JupyterLab launcher): no grader, no solutions, no instructor notebooks;
* nothing in the bundle contains solution code or the grader's hidden-check data;
* installed alone in a fresh venv it cannot see the repository, and nbgrader's Validate works
  there: a notebook filled with a correct answer passes, the untouched one fails;
* the instructor's install keeps the grader;
* the README's student quickstart starts from the bundle.

The release notebooks' runs up to their first stub happen in these same venvs
(``tests/test_notebooks.py`` and ``tests/test_extension_notebooks.py``, their ``release_runs`` fixtures).
An assignment after the core lab imports the student's core lab from ``../lab07``: its venv's home
gets the core lab completed, as a student who did it has it (:func:`student_env.complete_core_lab`).
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import nbformat
import pytest
from student_env import complete_core_lab, repository_visible
from test_notebooks import distinctive_solution_lines

from forcelab import manifest
from grader import bundle, course
from grader.layout import ASSIGNMENT, COURSE_ROOT, REPO_ROOT

RUNTIME = "forcelab.runtime"  # the sandbox runtime's package: the grader's, never in a student wheel
MIN_DISTINCTIVE = 16  # [characters] a grader line at least this long, found nowhere in the student side, is its own
MIN_COPIED = 3  # [lines] of a solution cell's distinctive lines, with half of them, make a copied solution
ASSIGNMENTS = tuple(manifest.ASSIGNMENTS)  # every assignment the lab manifest declares has a bundle of its own
# modules every bundle needs, whatever its notebooks import: the scene, the videos, the export of the student's
# cells into modules (use_student_code) and the student JupyterLab's launcher
EVERY_BUNDLE = ("forcelab.scene", "forcelab.video", "forcelab.export", "forcelab.studentlab")


def notebooks_of(kind: str, assignment: str) -> dict[str, nbformat.NotebookNode]:
    """{"<assignment>/<notebook>": notebook} of one assignment's ``source`` or ``release``, the manifest's notebooks."""
    folder = COURSE_ROOT / kind / assignment
    return {
        f"{assignment}/{name}": nbformat.read(folder / name, as_version=4)
        for name in manifest.get(assignment).notebook_files
    }


def every_assignments(kind: str) -> dict[str, nbformat.NotebookNode]:
    return {key: notebook for assignment in ASSIGNMENTS for key, notebook in notebooks_of(kind, assignment).items()}


def wheel_names(environment) -> list[str]:
    with zipfile.ZipFile(next(environment.bundle_dir.glob("*.whl"))) as wheel:
        return wheel.namelist()


def wheel_modules(names: list[str]) -> set[str]:
    """The dotted module names of the ``.py`` files among a wheel's ``names``."""
    return {n[: -len(".py")].replace("/", ".").removesuffix(".__init__") for n in names if n.endswith(".py")}


def test_the_manifest_gives_the_bundles_something_to_check():
    assert ASSIGNMENTS[0] == ASSIGNMENT and len(ASSIGNMENTS) >= 2, ASSIGNMENTS
    assert all(manifest.get(assignment).notebook_files for assignment in ASSIGNMENTS)


def test_the_sandbox_runtime_is_a_package_of_its_own_that_the_lab_library_does_not_import():
    """harness, confine and wire run the student's code on the grader's side (``grader.sandbox`` starts
    ``python -m forcelab.runtime.harness`` with the grader's forcelab): no student-side module imports them,
    so following the release notebooks' imports can never pull them into a wheel."""
    runtime = {f"{RUNTIME}.{path.stem}" for path in (bundle.PACKAGE_DIR / "runtime").glob("*.py")} - {
        f"{RUNTIME}.__init__"
    }
    assert {f"{RUNTIME}.harness", f"{RUNTIME}.confine", f"{RUNTIME}.wire"} <= runtime, runtime
    for assignment in ASSIGNMENTS:
        library = bundle.bundle_modules(COURSE_ROOT, assignment)
        assert "forcelab.manifest" in library and not [m for m in library if m.startswith(RUNTIME)], library
    for name in ("harness", "confine", "wire"):
        assert not (bundle.PACKAGE_DIR / f"{name}.py").exists(), f"forcelab/{name}.py is back beside the library"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_wheel_holds_the_student_side_library_and_nothing_of_the_instructors(student_environments, assignment):
    environment = student_environments(assignment)
    names = wheel_names(environment)
    outside = [n for n in names if not n.startswith(("forcelab/", "forcelab_student-"))]
    assert outside == [], f"files outside the forcelab package in the student wheel: {outside}"
    modules = wheel_modules(names)
    needed = set(bundle.student_modules([COURSE_ROOT / "release" / assignment]))
    imported_selfchecks = {module for module in needed if module.startswith("forcelab.selfcheck.")}
    assert imported_selfchecks, f"the {assignment} notebooks import no self-check module"
    assert needed <= modules, f"modules the release notebooks need are missing: {sorted(needed - modules)}"
    for module in EVERY_BUNDLE:
        assert module in modules, f"{module} is not in the {assignment} student wheel"
    runtime = [m for m in modules if m == RUNTIME or m.startswith(RUNTIME + ".")]  # the grader's sandbox runtime
    assert runtime == [], f"the sandbox runtime (grader side) is in the student wheel: {sorted(runtime)}"
    assets = {n for n in names if n.startswith("forcelab/assets/")}
    assert "forcelab/assets/arm-contact-table.xml" in assets, assets
    notebooks = sorted(p.name for p in (environment.bundle_dir / assignment).glob("*.ipynb"))
    assert notebooks == sorted(manifest.get(assignment).notebook_files)
    assert sorted(p.name for p in environment.bundle_dir.iterdir()) == sorted(
        ["README.md", assignment, next(environment.bundle_dir.glob("*.whl")).name]
    ), "the bundle holds more than its notebooks, its wheel and its README"
    selfchecks = {criterion.selfcheck for criterion in manifest.get(assignment).criteria}
    assert selfchecks <= modules, f"the manifest's self-checks missing from the wheel: {sorted(selfchecks - modules)}"


def test_a_later_assignments_wheel_installs_over_an_earlier_one_and_serves_both(student_environments):
    """One venv for the whole course: the extensions' wheel replaces the core lab's, and holds its library too.

    Every bundle installs the same ``forcelab-student`` distribution; pip keeps an installed
    wheel of the same version, so the later assignment's wheel has a later version and
    every module of the earlier one's.
    """
    core, later = student_environments(ASSIGNMENTS[0]), student_environments(ASSIGNMENTS[-1])
    core_wheel, later_wheel = (next(env.bundle_dir.glob("*.whl")) for env in (core, later))
    core_modules, later_modules = wheel_modules(wheel_names(core)), wheel_modules(wheel_names(later))
    assert core_modules <= later_modules, f"missing from the later wheel: {sorted(core_modules - later_modules)}"
    report = subprocess.run(  # pip's own decision, without changing the core lab's venv
        [sys.executable, "-m", "pip", "--python", str(core.python), "install", "--no-index", "--no-deps"]
        + ["--dry-run", "--report", "-", "-q", str(later_wheel)],
        env=core.environment(),
        capture_output=True,
        text=True,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    installs = [item["metadata"]["version"] for item in json.loads(report.stdout)["install"]]
    assert installs == [bundle.wheel_version(ASSIGNMENTS[-1])], (
        f"pip would not install {later_wheel.name} over {core_wheel.name} (it would install {installs})"
    )


def test_the_core_labs_wheel_holds_its_experiments_plots_and_self_checks(student_environment):
    modules = wheel_modules(wheel_names(student_environment))
    for module in ("experiments", "plots", "selfcheck.jacobian", "selfcheck.impedance"):
        assert f"forcelab.{module}" in modules, f"forcelab.{module} is not in the student wheel"


def grader_only_lines() -> set[str]:
    """Lines of the grader and the reference solutions that occur nowhere on the student side (hidden-check data).

    The student side is the ``forcelab`` package and every assignment's release notebooks.
    """
    student_side = set()
    for path in (REPO_ROOT / "forcelab").rglob("*.py"):
        student_side |= {line.strip() for line in path.read_text(encoding="utf-8").splitlines()}
    for notebook in every_assignments("release").values():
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


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_nothing_in_the_bundle_contains_solution_code_or_hidden_check_data(student_environments, assignment):
    texts = bundle.bundle_texts(student_environments(assignment).bundle_dir)
    assert any(name.endswith("forcelab/scene.py") for name in texts), "the wheel was not read"
    notebooks = {name for name in texts if name.startswith(f"{assignment}/") and name.endswith(".ipynb")}
    assert notebooks == {f"{assignment}/{name}" for name in manifest.get(assignment).notebook_files}, notebooks
    assert leaks(texts) == []


def library_lines() -> set[str]:
    """Every line of the student-side library (the ``forcelab`` package the wheel carries), stripped."""
    lines = set()
    for path in (REPO_ROOT / "forcelab").rglob("*.py"):
        lines |= {line.strip() for line in path.read_text(encoding="utf-8").splitlines()}
    return lines


def leaks(texts: dict[str, str]) -> list[str]:
    """Solution code and hidden-check data of every assignment in ``texts``: one line per finding.

    A file leaks a solution cell when it holds two of that cell's distinctive lines that the lab's
    library does not also have (or the only one), or half of all its distinctive lines (at least
    ``MIN_COPIED``: a solution copied whole). A single generic line (``jac_pos = np.zeros((3, model.nv))``)
    is also in the lab's given code, and a few idioms are in the library by design: the ground truth
    the public self-checks compare with iterates ``data.contact`` (``for i in range(data.ncon):``),
    and the impedance self-check forms the task-space inertia (``Lambda = np.linalg.inv(J_Minv @ J.T)``).
    """
    solution_cells = distinctive_solution_lines(every_assignments("source"))
    hidden = grader_only_lines()
    in_library = library_lines()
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
        for (notebook, cell_id), solution_lines in solution_cells.items():  # notebook: "<assignment>/<file>"
            common = lines & solution_lines
            own = solution_lines - in_library
            copied_whole = len(common) >= max(MIN_COPIED, len(solution_lines) / 2)
            if (own and len(common & own) >= min(2, len(own))) or copied_whole:
                found.append(f"{where}: the solution of {notebook} {cell_id}: {sorted(common)[:2]}")
        found += [f"{where}: grader line {line!r}" for line in sorted(lines & hidden)[:3]]
    return found


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_scan_finds_solution_code_and_grader_data_when_they_are_there(tmp_path, assignment):
    """Each assignment's instructor notebooks, its reference modules and the grader's checks are found."""
    leaky = tmp_path / "leaky"
    (leaky / assignment).mkdir(parents=True)
    spec = manifest.get(assignment)
    first = spec.notebook_files[0]
    nbformat.write(nbformat.read(COURSE_ROOT / "source" / assignment / first, as_version=4), leaky / assignment / first)
    with zipfile.ZipFile(leaky / "x.whl", "w") as wheel:
        wheel.writestr("forcelab/checks.py", (REPO_ROOT / "grader" / "checks" / "surface_following.py").read_text())
        for module in spec.module_names:
            wheel.writestr(f"forcelab/{module}.py", (REPO_ROOT / "solutions" / f"{module}.py").read_text())
    found = leaks(bundle.bundle_texts(leaky))
    where = f"{assignment}/{first}"
    assert any(line.startswith(f"{where}: the solution of {where}") for line in found), found
    assert any(line.startswith(f"{where}: '### BEGIN SOLUTION'") for line in found), found
    assert any(line.startswith("x.whl!forcelab/checks.py: grader line") for line in found), found
    for module in spec.module_names:  # the reference solution of every student module is recognised
        assert any(line.startswith(f"x.whl!forcelab/{module}.py: ") for line in found), f"{module}: {found}"


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_student_venv_cannot_see_the_repository(student_environments, assignment):
    student_environment = student_environments(assignment)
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


# the notebook of each assignment that Validate is tried on: one whose self-checks and graded cell need
# only its own answers (and, after the core lab, the core lab's)
VALIDATED = {ASSIGNMENT: "02_jacobian.ipynb"}


def validated_notebook(assignment: str) -> str:
    return VALIDATED.get(assignment) or manifest.get(assignment).notebook_files[0]


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_validate_in_the_student_venv_passes_a_correct_notebook_and_fails_the_untouched_one(
    student_environments, assignment
):
    """nbgrader's Validate runs the notebook's self-checks and its graded cell: a filled one passes, a blank fails."""
    student_environment = student_environments(assignment)
    name = validated_notebook(assignment)
    filled = student_environment.home / "validate-filled" / assignment
    filled.mkdir(parents=True)
    nbformat.write(course.student_notebooks(COURSE_ROOT, assignment)[name], filled / name)
    if assignment != ASSIGNMENT:  # the later assignments import the student's core lab from ../lab07
        (filled.parent / ASSIGNMENT).symlink_to(complete_core_lab(student_environment))
    passed = validate(student_environment, filled, name)
    assert passed.returncode == 0 and "Success! Your notebook passes all the tests." in passed.stdout, (
        passed.stdout[-2000:] + passed.stderr[-2000:]
    )
    untouched = validate(student_environment, student_environment.home / assignment, name)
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


@pytest.mark.parametrize("assignment", ASSIGNMENTS)
def test_the_bundle_readme_says_how_to_install_and_start(student_environments, assignment):
    student_environment = student_environments(assignment)
    text = (student_environment.bundle_dir / "README.md").read_text(encoding="utf-8")
    wheel = next(student_environment.bundle_dir.glob("*.whl")).name
    assert f"pip install {wheel}" in text and f"forcelab-lab {assignment}" in text, text
    earlier = bundle.earlier_labs(student_environment.bundle_dir / assignment)
    assert earlier == ([] if assignment == ASSIGNMENT else [ASSIGNMENT]), earlier  # the extensions use ../lab07
    for name in earlier:
        assert f"`../{name}`" in text and f"put your `{name}` folder" in text, text
