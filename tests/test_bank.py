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

pytestmark = pytest.mark.slow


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
        second = list(pool.map(_grade, folders))
    return {name: (a, b) for name, a, b in zip(names, first, second)}


def _summary(result: dict) -> str:
    lines = []
    for criterion, values in result["criteria"].items():
        for check in values["checks"]:
            if check["score"] < check["max"]:
                lines.append(f"{criterion} / {check['name']}: {check['score']}/{check['max']}: {check['message']}")
    return "\n".join(lines)


@pytest.mark.parametrize("name", [v.name for v in variants.ALTERNATIVES])
def test_a_correct_submission_scores_full_marks(bank, name):
    result, _ = bank[name]
    assert result["total"] == 100.0, f"{name} scored {result['total']}:\n{_summary(result)}"


@pytest.mark.parametrize("variant", variants.BUGS, ids=lambda v: v.name)
def test_a_bug_loses_at_least_60_percent_of_its_own_criterion(bank, variant):
    result, _ = bank[variant.name]
    own = result["criteria"][variant.criterion]
    lost = own["max"] - own["score"]
    assert lost >= 0.6 * own["max"] - 1e-9, (
        f"{variant.name} ({variant.description}) lost only {lost:g} of {own['max']:g} {variant.criterion} points:\n"
        f"{_summary(result)}"
    )


@pytest.mark.parametrize("variant", variants.BUGS, ids=lambda v: v.name)
def test_a_bug_costs_at_most_2_points_elsewhere(bank, variant):
    result, _ = bank[variant.name]
    elsewhere = sum(
        values["max"] - values["score"] for name, values in result["criteria"].items() if name != variant.criterion
    )
    assert elsewhere <= 2.0 + 1e-9, (
        f"{variant.name} lost {elsewhere:g} points outside {variant.criterion}:\n{_summary(result)}"
    )


@pytest.mark.parametrize("name", list(variants.VARIANTS))
def test_the_same_submission_gets_the_same_score_on_a_second_run(bank, name):
    first, second = bank[name]
    assert first == second, f"{name}: {first['total']} then {second['total']}"


def test_the_bank_has_a_bug_for_every_criterion():
    covered = {variant.criterion for variant in variants.BUGS}
    assert covered == set(CRITERIA)
    assert len(variants.BUGS) >= 12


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
