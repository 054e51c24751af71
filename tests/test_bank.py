"""The grader is valid: correct submissions score 100, each realistic bug costs its own criterion, runs repeat.

The bank (tests/bank/variants.py) is graded twice, two submissions at a time,
through the real isolated grader; each submission's analysis answers are the
numbers its own code produces (as an honest student would copy them).
"""

from __future__ import annotations

import concurrent.futures

import pytest
from bank import variants

from grader import grade, submission
from grader.rubric import CRITERIA

# the bank's fixture grades every variant (and the code forms a second time): ~15-25 min on 2 busy cores
pytestmark = [pytest.mark.slow, pytest.mark.timeout(3600)]
REPEATED = [name for name, variant in variants.VARIANTS.items() if variant.form == "code"]


def _prepare(args) -> str:
    name, folder = args
    return str(variants.prepare(name, folder))


def _grade(folder: str) -> dict:
    return grade.grade(submission.load(folder)).as_dict()


@pytest.fixture(scope="module")
def bank(tmp_path_factory) -> dict[str, tuple[dict, dict]]:
    root = tmp_path_factory.mktemp("bank")
    names = list(variants.VARIANTS)
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        folders = list(pool.map(_prepare, [(name, root / name) for name in names]))
        first = list(pool.map(_grade, folders))
        # the notebook forms are graded once: the code they hold is graded twice in its code form
        second = dict(zip(REPEATED, pool.map(_grade, [folders[names.index(name)] for name in REPEATED])))
    return {name: (a, second.get(name)) for name, a in zip(names, first)}


def _summary(result: dict) -> str:
    lines = []
    for criterion, values in result["criteria"].items():
        for check in values["checks"]:
            if check["score"] < check["max"]:
                lines.append(f"{criterion} / {check['name']}: {check['score']}/{check['max']}: {check['message']}")
    return "\n".join(lines)


def test_the_bank_holds_independently_written_solutions_of_other_structures_as_code_and_as_notebooks():
    independent = {v.name for v in variants.INDEPENDENT_ALTERNATIVES}
    assert len(independent) >= 4
    notebooks = {v.name for v in variants.ALTERNATIVES if v.form == "notebooks"}
    assert notebooks == {f"{name}_notebooks" for name in independent}


@pytest.mark.parametrize("name", [v.name for v in variants.ALTERNATIVES])
def test_a_correct_submission_scores_full_marks(bank, name):
    result, _ = bank[name]
    assert result["total"] == 100.0, f"{name} scored {result['total']}:\n{_summary(result)}"


def _own_checks(result: dict, variant) -> list[dict]:
    """The checks a bug is scored by: its criterion's checks it names if it names some, else all its criterion's."""
    checks = result["criteria"][variant.criterion]["checks"]
    return [c for c in checks if c["name"] in variant.checks] if variant.checks else checks


def _lost(checks) -> float:
    return sum(check["max"] - check["score"] for check in checks)


@pytest.mark.parametrize("variant", variants.BUGS, ids=lambda v: v.name)
def test_a_bug_loses_at_least_60_percent_of_its_own_criterion_or_all_of_its_own_checks(bank, variant):
    result, _ = bank[variant.name]
    own = _own_checks(result, variant)
    lost, maximum = _lost(own), sum(check["max"] for check in own)
    required = maximum if variant.checks else 0.6 * maximum
    assert own and lost >= required - 1e-9, (
        f"{variant.name} ({variant.description}) lost only {lost:g} of {maximum:g} points of "
        f"{', '.join(variant.checks) or variant.criterion}:\n{_summary(result)}"
    )


@pytest.mark.parametrize("variant", variants.BUGS, ids=lambda v: v.name)
def test_a_bug_costs_at_most_2_points_elsewhere(bank, variant):
    result, _ = bank[variant.name]
    own = {id(check) for check in _own_checks(result, variant)}
    everything = [c for values in result["criteria"].values() for c in values["checks"]]
    if variant.checks:
        elsewhere = _lost(c for c in everything if id(c) not in own)
    else:
        elsewhere = sum(
            values["max"] - values["score"] for name, values in result["criteria"].items() if name != variant.criterion
        )
    assert elsewhere <= 2.0 + 1e-9, (
        f"{variant.name} lost {elsewhere:g} points outside {', '.join(variant.checks) or variant.criterion}:\n"
        f"{_summary(result)}"
    )


@pytest.mark.parametrize("name", REPEATED)
def test_the_same_submission_gets_the_same_score_on_a_second_run(bank, name):
    first, second = bank[name]
    assert first == second, f"{name}: {first['total']} then {second['total']}"


def test_the_bank_has_a_bug_for_every_criterion():
    covered = {variant.criterion for variant in variants.BUGS}
    assert covered == set(CRITERIA)
    assert len(variants.BUGS) >= 18


def test_grading_in_process_gives_the_isolated_grade_substitutes_included(bank, tmp_path):
    """``forcelab grade --no-isolation`` (and the benchmark's baseline) runs the student's code in the grader's
    process: the same checks, the same scores. raw_sensor_reading fails its force control, so its surface
    following is driven by the remote reference ForceController, answered in process."""
    folder = variants.materialize(variants.VARIANTS["raw_sensor_reading"], tmp_path / "raw_sensor_reading")
    criteria = ["force_control", "surface_following"]
    in_process = grade.grade(submission.load(folder), isolated=False, criteria=criteria).as_dict()
    isolated, _ = bank["raw_sensor_reading"]
    for name in criteria:
        assert in_process["criteria"][name] == isolated["criteria"][name], name
    assert any("reference ForceController" in note for note in in_process["criteria"]["surface_following"]["notes"])


def test_the_bank_gets_the_golden_grades(bank):
    """Every variant's total, criterion scores and maxima, check scores and messages, notes: as before the refactor
    (tests/golden/bank.json, tests/golden_outputs.py)."""
    from golden_outputs import assert_golden

    assert_golden("bank", {name: first for name, (first, _) in bank.items()})
