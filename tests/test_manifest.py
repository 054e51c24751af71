"""The lab manifest's contract: every notebook, module, part and criterion it declares has all of its pieces.

Driven by ``forcelab.manifest``: a criterion, notebook or module added there
gets these tests for free, and a missing piece fails with a message that
names it (and the file to write). The layering rules are here too: one file
names the student modules together and lists the notebooks, the lab
library never imports the grader, and nothing outside ``tests/`` reaches
into it.
"""

from __future__ import annotations

import ast
import importlib
import json
from pathlib import Path

import pytest
from bank import extension_variants, extensions_ii, variants

from forcelab import export, manifest
from grader import grade, submission, substitutes
from grader.runner import Check

ROOT = Path(__file__).resolve().parent.parent
COURSE = ROOT / "notebooks"
CRITERIA = [(a.name, c.name) for a in manifest.ASSIGNMENTS.values() for c in a.criteria]
NOTEBOOKS = [(a.name, n.file) for a in manifest.ASSIGNMENTS.values() for n in a.notebooks]


def _criterion(ids) -> tuple[manifest.Assignment, manifest.Criterion]:
    assignment = manifest.get(ids[0])
    return assignment, assignment.criterion(ids[1])


def _notebook(path: Path) -> dict:
    assert path.exists(), f"{path.relative_to(ROOT)} is missing"
    return json.loads(path.read_text(encoding="utf-8"))


def _autograder_cells(notebook: dict) -> dict[str, dict]:
    cells = {}
    for cell in notebook["cells"]:
        grade_id = cell["metadata"].get("nbgrader", {}).get("grade_id", "")
        if grade_id.startswith(manifest.AUTOGRADER_CELL_PREFIX):
            cells[grade_id] = cell["metadata"]["nbgrader"]
    return cells


# -- the table itself ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(manifest.ASSIGNMENTS))
def test_an_assignment_is_consistent_with_itself(name):
    assignment = manifest.get(name)
    modules, parts, criteria = set(assignment.module_names), {p.name for p in assignment.parts}, []
    orders = [n.order for n in assignment.notebooks]
    assert len(set(orders)) == len(orders), f"{name}: two notebooks share an order: {sorted(orders)}"
    assert len(assignment.notebooks_with_role(manifest.ANALYSIS)) <= 1, f"{name}: more than one analysis notebook"
    for notebook in assignment.notebooks:
        assert notebook.role in manifest.ROLES, f"{name}: {notebook.file} has the unknown role {notebook.role!r}"
        unknown = set(notebook.exports_to) - modules
        assert not unknown, f"{name}: {notebook.file} exports to {unknown}, which are not student modules"
    for criterion in assignment.criteria:
        assert criterion.name not in criteria, f"{name}: two criteria are called {criterion.name}"
        criteria.append(criterion.name)
        assert criterion.notebook in assignment.notebook_files, (
            f"{name}/{criterion.name}: its notebook {criterion.notebook} is not one of the assignment's notebooks"
        )
        everywhere = set(manifest.all_module_names())
        assert set(criterion.loads) <= everywhere, f"{name}/{criterion.name} loads {set(criterion.loads) - everywhere}"
        assert set(criterion.substitutable) <= parts, (
            f"{name}/{criterion.name} may substitute {set(criterion.substitutable) - parts}, which no Part declares"
        )
    for module in assignment.modules:
        assert module.graded_by in criteria, (
            f"{name}: {module.name} is graded by the unknown criterion {module.graded_by!r}"
        )
        for function, tester in module.tested_by:
            assert function in module.api, f"{name}: {module.name}'s tested_by names {function}, not in its api"
            assert tester in criteria, f"{name}: {module.name}.{function} is tested by the unknown criterion {tester}"
    base = manifest.get(assignment.builds_on) if assignment.builds_on else None
    if base is not None:
        assert base.builds_on is None, f"{name} builds on {base.name}, which builds on another: one level only"
        modules |= set(base.module_names)  # the student's core modules it imports (and stands in for)
    for part in assignment.parts:
        provider = assignment.provider_assignment(part)
        assert part.provider in provider.criterion_names, (
            f"{name}: the part {part.name} names the unknown provider {part.provider}"
        )
        assert set(part.install_in) <= modules, f"{name}: {part.name} is installed in {set(part.install_in) - modules}"
        assert assignment.module_defining(part.name) in part.install_in, (
            f"{name}: {part.name} must be installed at least in the module that defines it"
        )
        if provider is not assignment:  # decided by the core lab's checks before any of this assignment's
            continue
        users = [c.name for c in assignment.criteria if part.name in c.substitutable]
        before = criteria.index(part.provider)
        late = [user for user in users if criteria.index(user) <= before]
        assert not late, f"{name}: {late} may substitute {part.name}, but its provider {part.provider} is graded later"
        if part.stand_in == "code":
            assert part.name in substitutes.CODE, f"{name}: no code stand-in for {part.name} in grader/substitutes.py"
        else:
            from forcelab.runtime import harness

            assert part.stand_in == "remote", f"{name}: {part.name}: stand_in is 'code' or 'remote'"
            assert part.name in harness.REMOTE_STAND_INS, f"{name}: no remote stand-in for {part.name} in the harness"


def test_criterion_names_are_unique_across_assignments():
    names = [name for _, name in CRITERIA]
    assert len(set(names)) == len(names), f"two assignments share a criterion name: {names}"


# -- each criterion has its pieces ----------------------------------------------------------------------


@pytest.mark.parametrize("ids", CRITERIA, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_a_criterion_has_a_check_module_whose_points_add_up(ids):
    assignment, criterion = _criterion(ids)
    try:
        module = importlib.import_module(criterion.checks)
    except ImportError as error:
        pytest.fail(f"{ids[1]}: its check module {criterion.checks} cannot be imported ({error}): write it")
    checks = getattr(module, "CHECKS", None)
    assert isinstance(checks, list) and checks, f"{criterion.checks} defines no CHECKS (register checks with @check)"
    assert all(isinstance(check, Check) for check in checks), f"{criterion.checks}: CHECKS holds non-checks"
    total = sum(check.points for check in checks)
    assert total == pytest.approx(criterion.points), (
        f"{criterion.checks}: its checks' points add up to {total:g}, the manifest gives {ids[1]} {criterion.points:g}"
    )
    names = [check.name for check in checks]
    assert len(set(names)) == len(names), f"{criterion.checks}: two checks share a name"
    declared = {  # the parts it decides, for its own assignment or one that builds on it
        p.name
        for a in manifest.ASSIGNMENTS.values()
        for p in a.parts
        if p.provider == criterion.name and a.provider_assignment(p) is assignment
    }
    decided = {part for check in checks for part in check.decides}
    assert decided <= declared, f"{criterion.checks}: checks decide {decided - declared}, not parts it provides"
    assert declared <= decided, f"{criterion.checks}: no check decides {declared - decided} (check(..., decides=))"


@pytest.mark.parametrize("ids", CRITERIA, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_a_criterion_has_a_self_check_for_students(ids):
    _, criterion = _criterion(ids)
    try:
        module = importlib.import_module(criterion.selfcheck)
    except ImportError as error:
        pytest.fail(f"{ids[1]}: its self-check module {criterion.selfcheck} cannot be imported ({error}): write it")
    assert callable(getattr(module, "run_all", None)), f"{criterion.selfcheck} has no run_all(...) for the notebook"
    assert criterion.selfcheck.startswith("forcelab."), f"{criterion.selfcheck}: students only have forcelab"


@pytest.mark.parametrize("folder", ["source", "release"])
@pytest.mark.parametrize("ids", CRITERIA, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_a_criterions_autograder_cell_carries_its_points(ids, folder):
    assignment, criterion = _criterion(ids)
    path = COURSE / folder / assignment.name / criterion.notebook
    cells = _autograder_cells(_notebook(path))
    assert criterion.autograder_cell in cells, (
        f"{path.relative_to(ROOT)} has no autograder cell {criterion.autograder_cell} "
        f"(a locked grade cell with grade_id {criterion.autograder_cell}; then `forcelab release`)"
    )
    points = float(cells[criterion.autograder_cell]["points"])
    where = path.relative_to(ROOT)
    assert points == criterion.cell_points, f"{where}: {criterion.autograder_cell} carries {points:g} points"
    for share in criterion.shares:  # a share of its points graded in another notebook's cell
        share_path = COURSE / folder / assignment.name / share.notebook
        share_cells = _autograder_cells(_notebook(share_path))
        assert share.autograder_cell in share_cells, f"{share_path.relative_to(ROOT)} has no {share.autograder_cell}"
        assert float(share_cells[share.autograder_cell]["points"]) == share.points, share.autograder_cell
        parts = {check.part for check in grade.checks_of(criterion.name, assignment)} - {None}
        assert share.name in parts, f"{criterion.checks} has no check with part={share.name!r}"


@pytest.mark.parametrize("ids", CRITERIA, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_a_criterion_has_a_bank_bug_aimed_at_it(ids):
    bugs = [
        *variants.VARIANTS.values(),
        *extension_variants.BUGS,
        *(v for v in extensions_ii.VARIANTS if not v.correct),
    ]
    aimed = [v.name for v in bugs if v.criterion == ids[1]]
    assert aimed, f"no bug in tests/bank/ aims at {ids[1]} (add a Variant with criterion={ids[1]!r})"


@pytest.fixture(scope="module")
def reference_grades() -> dict:
    """Each assignment's instructor notebooks graded once (what ``forcelab validate`` grades)."""
    return {name: grade.grade(submission.load(COURSE / "source" / name)).as_dict() for name in manifest.ASSIGNMENTS}


@pytest.mark.slow
@pytest.mark.parametrize("ids", CRITERIA, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_the_reference_gets_full_marks_on_a_criterion(ids, reference_grades):
    _, criterion = _criterion(ids)
    result = reference_grades[ids[0]]["criteria"].get(ids[1])
    assert result is not None, f"grading the instructor notebooks gave no {ids[1]} result"
    lost = [f"{c['name']}: {c['message']}" for c in result["checks"] if c["score"] < c["max"]]
    assert result["score"] == criterion.points, f"the reference scores {result['score']:g} on {ids[1]}:\n" + "\n".join(
        lost
    )


# -- each notebook and module -------------------------------------------------------------------------


@pytest.mark.parametrize("ids", NOTEBOOKS, ids=lambda ids: f"{ids[0]}/{ids[1]}")
def test_a_notebook_exists_and_exports_to_the_modules_the_manifest_says(ids):
    assignment = manifest.get(ids[0])
    (notebook,) = [n for n in assignment.notebooks if n.file == ids[1]]
    source = _notebook(COURSE / "source" / assignment.name / notebook.file)
    _notebook(COURSE / "release" / assignment.name / notebook.file)
    targets = set(export.exported_code(source))
    assert targets == set(notebook.exports_to), (
        f"{notebook.file} exports to {sorted(targets)}; the manifest says {sorted(notebook.exports_to)}"
    )
    if notebook.role == manifest.ANALYSIS:
        assert export.answers_cell(source) is not None, f"{notebook.file} is the analysis notebook but has no answers"
    if not assignment.criteria:
        pytest.skip(f"{assignment.name} declares no criteria yet: its autograder cells are not graded")
    cells = set(_autograder_cells(source))
    graded_here = {c.autograder_cell for c in assignment.criteria if c.notebook == notebook.file}
    graded_here |= {s.autograder_cell for c in assignment.criteria for s in c.shares if s.notebook == notebook.file}
    assert cells == graded_here, f"{notebook.file} has autograder cells {sorted(cells)}; the manifest {graded_here}"


@pytest.mark.parametrize("name", list(manifest.ASSIGNMENTS))
def test_the_reference_defines_every_api_name_of_every_module(name):
    """``solutions/<module>.py`` (made from the instructor notebooks by ``forcelab release``) defines its API."""
    for module in manifest.get(name).modules:
        path = ROOT / "solutions" / f"{module.name}.py"
        assert path.exists(), f"solutions/{module.name}.py is missing (write its notebook, then `forcelab release`)"
        tree = ast.parse(path.read_text(encoding="utf-8"))
        defined = {node.name for node in tree.body if isinstance(node, (ast.FunctionDef, ast.ClassDef))}
        missing = set(module.api) - defined
        assert not missing, f"solutions/{module.name}.py does not define {missing}"


# -- layering -------------------------------------------------------------------------------------------


def _python_files(*folders: str) -> list[Path]:
    return [p for folder in folders for p in sorted((ROOT / folder).rglob("*.py")) if "__pycache__" not in p.parts]


def _literal_groups(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            yield [e.value for e in node.elts if isinstance(e, ast.Constant) and isinstance(e.value, str)]
        elif isinstance(node, ast.Dict):  # {module: criterion} tables count as lists of modules too
            elements = [*node.keys, *node.values]
            yield [e.value for e in elements if isinstance(e, ast.Constant) and isinstance(e.value, str)]


def test_only_the_manifest_lists_the_student_modules_and_the_notebooks():
    modules = set(manifest.all_module_names())
    notebooks = {file for a in manifest.ASSIGNMENTS.values() for file in a.notebook_files}
    offenders = []
    for path in _python_files("forcelab", "grader", "benchmarks"):
        if path == ROOT / "forcelab" / "manifest.py":
            continue
        for group in _literal_groups(ast.parse(path.read_text(encoding="utf-8"))):
            if len(modules & set(group)) >= 2 or len(notebooks & set(group)) >= 2:
                offenders.append(f"{path.relative_to(ROOT)}: {group}")
    assert not offenders, "lists of student modules or notebooks outside forcelab/manifest.py:\n" + "\n".join(offenders)


def test_the_lab_library_does_not_import_the_grader_and_nothing_shipped_reaches_into_tests():
    offenders = []
    for path in _python_files("forcelab", "grader"):
        text = path.read_text(encoding="utf-8")
        tree = ast.parse(text)
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                if path.is_relative_to(ROOT / "forcelab") and name.split(".")[0] == "grader":
                    offenders.append(f"{path.relative_to(ROOT)} imports {name}")
                if name.split(".")[0] in ("tests", "bank", "conftest"):
                    offenders.append(f"{path.relative_to(ROOT)} imports {name}")
            path_to_tests = (  # ROOT / "tests" / ...  or  "tests/bank/..."
                isinstance(node, ast.BinOp)
                and isinstance(node.op, ast.Div)
                and isinstance(node.right, ast.Constant)
                and node.right.value == "tests"
            ) or (isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value.startswith("tests/"))
            if path_to_tests:
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} reaches into the tests folder")
    assert not offenders, "\n".join(offenders)


def test_a_bug_carried_in_a_borrowed_function_is_noted_against_the_criterion_the_manifest_says_tests_it():
    """Surface following's module takes pose_error (impedance's) and compute_jacobian (jacobian's) from the
    student's impedance_controller.py: the note names the criterion that failed, found through the manifest."""
    from grader import grade
    from grader.rubric import CheckResult, CriterionResult

    class LoadedSandbox:
        substitutes: dict = {}
        load_report = {"surface_following": {"uses": {"pose_error": "impedance_controller",
                                                      "compute_jacobian": "impedance_controller"}}}  # fmt: skip

    failed = CriterionResult("surface_following", 20.0, [CheckResult("tracks the circle", 0.0, 20.0, "off")])
    impedance = CriterionResult("impedance", 25.0, [CheckResult("holds its pose", 0.0, 25.0, "drifts")])
    jacobian = CriterionResult("jacobian", 15.0, [CheckResult("matches mj_jac", 15.0, 15.0, "ok")])
    notes = grade._borrowed_bug_notes(
        manifest.LAB07, "surface_following", failed, LoadedSandbox(), {"impedance": impedance, "jacobian": jacobian}
    )
    assert len(notes) == 1, notes
    assert "`pose_error`" in notes[0] and "03_impedance_control.ipynb" in notes[0] and "holds its pose" in notes[0]
    assert "compute_jacobian" not in notes[0], "the Jacobian passed its own checks: nothing to note for it"
    assert manifest.LAB07.criterion_testing("compute_jacobian", "impedance_controller") == "jacobian"
    assert manifest.LAB07.criterion_testing("pose_error", "impedance_controller") == "impedance"
    assert manifest.LAB07_EXTENSIONS.criterion_testing("ForceController", "force_controller") is None
