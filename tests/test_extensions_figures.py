"""The extensions' reference (notebooks 09 and 10) meets every figure of issue 10 against MuJoCo's ground truth.

The rows are those ``benchmarks/extensions_estimation_contact.py`` prints,
measured once for this module through the same function.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARK = Path(__file__).resolve().parent.parent / "benchmarks" / "extensions_estimation_contact.py"


def _load_benchmark():
    spec = importlib.util.spec_from_file_location("forcelab_extensions_benchmark", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


benchmark = _load_benchmark()


EXTENSION_MODULES = ("force_estimation", "multi_contact")  # the reference modules of notebooks 09 and 10


@pytest.fixture(scope="module")
def rows(solutions_on_path):
    try:
        yield benchmark.figures()
    finally:
        for name in EXTENSION_MODULES:
            sys.modules.pop(name, None)


def _missed(rows, group: str, words: str = "") -> list[str]:
    mine = [row for row in rows if row.group == group and words in row.name]
    assert mine, f"no figure of {group} matches {words!r}"
    return [f"{row.name}: {row.measured:.4g} {row.unit}, target {row.target}" for row in mine if not row.passed]


def test_the_momentum_observer_reads_the_contact_force_within_0_1_n_with_under_0_1_n_of_noise(rows):
    assert not _missed(rows, "estimation", "static estimate")
    assert not _missed(rows, "estimation", "estimate noise")


def test_the_estimate_follows_a_force_step_with_the_time_constant_1_over_k_o(rows):
    assert not _missed(rows, "estimation", "force step")


def test_the_estimate_stays_near_zero_while_the_free_arm_swings(rows):
    assert not _missed(rows, "estimation", "free-space")


def test_sensorless_force_control_regulates_10_n_within_0_2_n(rows):
    assert not _missed(rows, "estimation", "sensorless regulation")


def test_unmodelled_joint_friction_shows_as_a_bias_no_larger_than_friction_through_pinv_jt(rows):
    assert not _missed(rows, "estimation", "joint friction")


def test_the_flat_tool_keeps_four_contacts_20_n_and_its_cop_target_on_a_level_table(rows):
    assert not _missed(rows, "contact", "level")
    assert len([row for row in rows if row.group == "contact" and "level" in row.name]) == 9


def test_on_a_tilted_table_the_tool_settles_flat_and_shares_the_push_within_1_2x(rows):
    assert not _missed(rows, "contact", "tilted")
    assert len([row for row in rows if "largest / smallest" in row.name]) == 2


def test_contact_forces_agree_with_mj_contact_force_within_1_percent(rows):
    assert not _missed(rows, "contact", "contact_forces")
