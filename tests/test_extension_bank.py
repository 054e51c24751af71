"""The extension grader is fair: a differently structured correct solution scores full marks, a bug costs its own
extension, and a bug in the student's core lab costs none of the extensions' points.

The bank (tests/bank/extension_variants.py: 07 admittance, 08 variable impedance) is graded once, two
submissions at a time, through the real isolated grader (``grade.grade``: the core lab found beside the
submission, the core parts decided by the core lab's own checks). The reference itself is graded, all
four extensions, by tests/test_manifest.py and tests/test_extension_nbgrader.py. A bug is graded on its
own extension: that the others cannot see it is the manifest's (their criteria never load its module),
asserted below for both extension banks.
"""

from __future__ import annotations

import concurrent.futures
import shutil

import pytest
from bank import extension_variants as variants
from bank import extensions_ii
from bank import variants as core_bank

from forcelab import manifest
from grader import grade, submission

pytestmark = pytest.mark.slow
EXTENSIONS = manifest.LAB07_EXTENSIONS
CRITERIA = ("admittance", "variable_impedance")  # this bank's extensions (notebooks 07 and 08)
FULL = sum(EXTENSIONS.points[name] for name in CRITERIA)
LOSS_MIN = 0.6  # [-] of its own extension's points a bank bug loses (the figure)
CORE_BUGS = ("jacobian_rows_swapped", "raw_sensor_reading")  # core-lab bugs in compute_jacobian, sensor_wrench_world


def _grade(job: tuple[str, tuple[str, ...]]) -> dict:
    folder, criteria = job
    return grade.grade(submission.load(folder), criteria=criteria).as_dict()


def _with_core_bugs(root) -> str:
    """The reference extensions beside a core lab whose compute_jacobian and sensor_wrench_world are both wrong."""
    extension_dir = variants.materialize(variants.VARIANTS["extension_reference"], root)
    core = extension_dir.parent / "lab07" / "impedance_controller.py"
    text = core.read_text(encoding="utf-8")
    for name in CORE_BUGS:
        for module, old, new in core_bank.VARIANTS[name].patches:
            assert module == "impedance_controller" and text.count(old) == 1, (name, module, old)
            text = text.replace(old, new)
    core.write_text(text, encoding="utf-8")
    return str(extension_dir)


def _without_core(root) -> str:
    extension_dir = variants.materialize(variants.VARIANTS["extension_reference"], root)
    shutil.rmtree(extension_dir.parent / "lab07")
    return str(extension_dir)


@pytest.fixture(scope="module")
def bank(tmp_path_factory) -> dict[str, dict]:
    root = tmp_path_factory.mktemp("extension_bank")
    jobs = {
        variant.name: (str(variants.materialize(variant, root / variant.name)), CRITERIA)
        for variant in variants.ALTERNATIVES
        if variant.name != "extension_reference"
    }
    jobs |= {v.name: (str(variants.materialize(v, root / v.name)), (v.criterion,)) for v in variants.BUGS}
    jobs["core bugs"] = (_with_core_bugs(root / "core_bugs"), ("admittance",))
    jobs["no core lab"] = (_without_core(root / "no_core"), ("variable_impedance",))
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        return dict(zip(jobs, pool.map(_grade, jobs.values())))


def _summary(result: dict) -> str:
    return "\n".join(
        f"{criterion} / {check['name']}: {check['score']}/{check['max']}: {check['message']}"
        for criterion, values in result["criteria"].items()
        for check in values["checks"]
        if check["score"] < check["max"]
    )


@pytest.mark.parametrize("name", [v.name for v in variants.ALTERNATIVES if v.name != "extension_reference"])
def test_a_differently_structured_correct_extension_scores_full_marks(bank, name):
    result = bank[name]
    assert result["total"] == FULL, f"{name} scored {result['total']}:\n{_summary(result)}"


@pytest.mark.parametrize("variant", variants.BUGS, ids=lambda v: v.name)
def test_an_extension_bug_loses_at_least_60_percent_of_its_own_extension(bank, variant):
    own = bank[variant.name]["criteria"][variant.criterion]
    lost = own["max"] - own["score"]
    assert lost >= LOSS_MIN * own["max"] - 1e-9, (
        f"{variant.name} ({variant.description}) lost only {lost:g} of {own['max']:g} {variant.criterion} points:\n"
        f"{_summary(bank[variant.name])}"
    )


@pytest.mark.parametrize(
    "variant",
    [*variants.BUGS, *(v for v in extensions_ii.VARIANTS if not v.correct)],
    ids=lambda v: v.name,
)
def test_an_extension_bug_is_in_a_module_no_other_criterion_loads(variant):
    """Every patch of the bug is in its own extension's module, which no other criterion of any assignment loads."""
    own = EXTENSIONS.criterion(variant.criterion)
    for module, _, _ in variant.patches:
        assert module in own.loads and module in EXTENSIONS.module_names, (variant.name, module)
        loaded_by = [c.name for a in manifest.ASSIGNMENTS.values() for c in a.criteria if module in c.loads]
        assert loaded_by == [variant.criterion], f"{variant.name}: {module}.py is loaded by {loaded_by}"


def test_a_core_lab_bug_costs_the_extensions_nothing_and_the_feedback_says_why(bank):
    result = bank["core bugs"]["criteria"]["admittance"]
    assert result["score"] == EXTENSIONS.points["admittance"], _summary(bank["core bugs"])
    notes = " ".join(result["notes"])
    assert "compute_jacobian" in notes and "sensor_wrench_world" in notes and "stand-in" in notes, notes


def test_an_extension_handed_in_without_its_core_lab_is_graded_with_the_stand_ins(bank):
    result = bank["no core lab"]["criteria"]["variable_impedance"]
    assert result["score"] == EXTENSIONS.points["variable_impedance"], _summary(bank["no core lab"])
    assert any("stand-in" in note for note in result["notes"]), result["notes"]
