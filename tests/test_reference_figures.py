"""The reference solutions meet every figure the lab promises (the rows of ``benchmarks/reference.py``).

The figures are measured once for this module, through the same function the
benchmark prints, so the printed table and these tests cannot disagree.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

BENCHMARK = Path(__file__).resolve().parent.parent / "benchmarks" / "reference.py"


def _load_benchmark():
    spec = importlib.util.spec_from_file_location("forcelab_reference_benchmark", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


reference = _load_benchmark()


@pytest.fixture(scope="module")
def rows(reference_lab):
    return reference.reference_figures(reference_lab)


def assert_group_passes(rows, group: str) -> None:
    mine = [row for row in rows if row.group == group]
    assert mine, f"no figures measured for {group}"
    missed = [
        f"{row.name}: measured {row.measured:.4g} {row.unit}, target {row.target}" for row in mine if not row.passed
    ]
    assert not missed, f"{reference.GROUPS[group]}:\n  " + "\n  ".join(missed)


def test_the_arm_holds_home_from_rest_and_after_a_perturbation(rows):
    assert_group_passes(rows, "hold")


def test_a_5_n_push_moves_the_tip_by_f_over_k_along_every_axis_for_every_stiffness(rows):
    assert_group_passes(rows, "stiffness")
    assert len([row for row in rows if row.group == "stiffness"]) == 9  # 3 stiffnesses x 3 axes


def test_step4_the_compliant_arm_presses_softer_and_as_hard_as_k_times_penetration(rows):
    assert_group_passes(rows, "step4")


def test_step5_the_force_controller_pushes_10_n_with_and_without_an_unmodelled_bias(rows):
    assert_group_passes(rows, "step5")


def test_step6_surface_following_keeps_5_n_on_the_circle_for_every_friction(rows):
    assert_group_passes(rows, "step6")
    assert len([row for row in rows if row.group == "step6"]) == 15  # 3 frictions x 5 figures


def test_every_row_is_well_formed(rows):
    assert {row.group for row in rows} == set(reference.GROUPS)
    for row in rows:
        assert isinstance(row.passed, bool), row
        assert isinstance(row.measured, float), row
