"""The extensions' reference (notebooks 07 and 08) meets every figure of issue 9 against MuJoCo's ground truth.

The rows are the pass/fail rows ``benchmarks/extensions_admittance_impedance.py`` prints, measured
once for this module through the same function (about 40 s; the teaching figures without a target,
the stability map and the impact table, are left to the benchmark).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

BENCHMARK = Path(__file__).resolve().parent.parent / "benchmarks" / "extensions_admittance_impedance.py"
EXTENSION_MODULES = ("admittance_controller", "variable_impedance")  # the reference modules of notebooks 07 and 08


def _load_benchmark():
    spec = importlib.util.spec_from_file_location("forcelab_extensions_admittance_benchmark", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


benchmark = _load_benchmark()


@pytest.fixture(scope="module")
def rows(solutions_on_path):
    try:
        yield benchmark.extension_figures(teaching=False)
    finally:
        for name in EXTENSION_MODULES:
            sys.modules.pop(name, None)


def _missed(rows, group: str, words: str) -> list[str]:
    mine = [row for row in rows if row.group == group and words in row.name]
    assert mine, f"no figure of {group} matches {words!r}"
    return [f"{row.name}: {row.measured:.4g} {row.unit}, target {row.target}" for row in mine if not row.passed]


def test_admittance_renders_k_a_within_3_percent_along_and_about_every_axis(rows):
    assert not _missed(rows, "admittance", "rendered static stiffness")
    assert len([row for row in rows if "rendered static stiffness" in row.name]) == 6


def test_a_5_n_step_rings_like_the_virtual_mass_spring_damper(rows):
    assert not _missed(rows, "admittance", "natural frequency")
    assert not _missed(rows, "admittance", "overshoot")


def test_unmodelled_joint_friction_moves_the_admittance_tip_by_less_than_1_mm(rows):
    assert not _missed(rows, "admittance", "joint friction")


def test_the_reference_virtual_mass_presses_the_stiff_table_without_ripple(rows):
    assert not _missed(rows, "admittance", "force ripple")


def test_variable_impedance_tracks_free_space_and_reaches_contact_on_every_table_height(rows):
    assert not _missed(rows, "variable_impedance", "free-space tracking error")
    assert not _missed(rows, "variable_impedance", "to contact")


def test_the_first_contact_peak_stays_below_twice_the_steady_force_which_is_k_times_penetration(rows):
    assert not _missed(rows, "variable_impedance", "first-contact peak")
    assert not _missed(rows, "variable_impedance", "K_contact x penetration")


def test_the_tank_stays_above_its_minimum_and_its_ledger_closes(rows):
    assert not _missed(rows, "variable_impedance", "tank lowest value")
    assert not _missed(rows, "variable_impedance", "ledger residual")


def test_the_adversary_is_throttled_by_the_tank_and_the_rate_limit(rows):
    assert not _missed(rows, "variable_impedance", "force jump")
    assert not _missed(rows, "variable_impedance", "energy paid")
    assert not _missed(rows, "variable_impedance", "tank drop")
