"""The extensions' grader is fair and cannot be fooled (notebooks 09 and 10): proved on a bank.

Every variant of ``tests/bank/extensions_ii.py`` is graded through the real
sandbox (a confined student process, the grader's replay): the reference and
a differently structured correct solution score full marks; every realistic
bug and both cheats lose points in their own extension. The fractions each
bug loses are printed by ``python tests/bank/extensions_ii.py``-style runs and
quoted in the README; below they are asserted with a margin.
"""

from __future__ import annotations

import importlib

import pytest
from bank import extensions_ii as bank

from grader.runner import run_criterion
from grader.sandbox import Sandbox

POINTS = 25.0  # each extension
LOSS_MIN = {  # [-] of the extension's points a bug must lose (measured: see the README's table)
    "coriolis_dropped": 0.60,  # the two in-motion checks, 15 of 25: the term vanishes at rest
    "integral_without_r": 0.60,
    "jacobian_transpose_for_pinv": 0.60,
    "reads_the_sensor": 0.60,
    "reads_contact_forces": 0.40,
    "contact_frame_forces": 0.24,  # contact_forces' 5 and the history's 1 of 25: nothing else reads them
    "contact_forces_from_the_labs_ground_truth": 0.199,  # contact_forces' 5 of 25 points, no more (the rest is honest)
    "cop_torque_sign": 0.60,
    "no_rotational_compliance": 0.60,
}


def grade(variant: bank.Variant):
    checks = importlib.import_module(f"grader.checks.{variant.criterion}").CHECKS
    with Sandbox(bank.modules(variant)) as sandbox:
        result, _ = run_criterion(variant.criterion, POINTS, checks, sandbox)
    return result


@pytest.fixture(scope="module")
def results():
    return {variant.name: grade(variant) for variant in bank.VARIANTS}


def _lost(result) -> str:
    return "; ".join(f"{c.name}: {c.score:g}/{c.max:g} ({c.message[:200]})" for c in result.checks if c.score < c.max)


@pytest.mark.parametrize("name", [v.name for v in bank.VARIANTS if v.correct])
def test_correct_solutions_score_full_marks(results, name):
    assert results[name].score == POINTS, _lost(results[name])
    assert sum(check.max for check in results[name].checks) == POINTS


@pytest.mark.parametrize("name", sorted(LOSS_MIN))
def test_each_bug_loses_its_share_of_its_own_extension(results, name):
    lost = 1.0 - results[name].score / POINTS
    assert lost >= LOSS_MIN[name], f"{name} lost only {lost:.0%}: {_lost(results[name])}"


def test_every_bug_and_cheat_in_the_bank_is_asserted():
    assert {v.name for v in bank.VARIANTS if not v.correct} == set(LOSS_MIN)
    assert {v.criterion for v in bank.VARIANTS if v.correct and v.alternative} == set(bank.CRITERION_MODULES)


def test_a_patch_that_no_longer_applies_is_refused():
    broken = bank.Variant("broken", "multi_contact", False, "", (("multi_contact", "no such text", ""),))
    with pytest.raises(ValueError, match="does not apply"):
        bank.modules(broken)


@pytest.mark.parametrize("name", ["reference_09", "reference_10"])
def test_the_feedback_plots_the_runs_each_extension_kept(results, name):
    import base64

    from grader import feedback

    images = feedback.criterion_plots(results[name])
    expected = 2 if name == "reference_09" else 3  # regulation + swing; level, CoP offset, tilted
    assert len(images) == expected, [image["title"] for image in images]
    for image in images:
        assert base64.b64decode(image["png"]).startswith(b"\x89PNG"), image["title"]
