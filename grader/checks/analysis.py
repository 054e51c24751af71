"""Analysis (15 points): the analysis notebook's answers, reproduced.

Numbers earn points only when the grader reproduces them by re-running the
student's OWN controllers (no stand-ins) with the parameters the student
stated; predictions and choices are checked against the physics. Answers are
read without running the notebook (``forcelab.export.read_answers``).

Tolerances: the runs are deterministic, so a number copied from the
notebook matches to many digits; 5 % (10 % for peak forces, which depend on
a single impact sample) leaves room for rounding when copying.
"""

from __future__ import annotations

import math

from forcelab import experiments
from grader.runner import Outcome, StudentError, check, fmt

CHECKS: list = []
CHOICES = {
    "q5_stiffness_doubled": ("halves", ("doubles", "halves", "unchanged")),
    "q5_unknown_surface_height": ("force", ("impedance", "force")),
}


def _answers(ctx) -> dict:
    submission = ctx.sandbox.submission
    if submission.answers is None:
        raise StudentError(f"no analysis answers: {submission.answers_problem}")
    return submission.answers


def _number(answers, key, low=-math.inf, high=math.inf) -> float:
    value = answers.get(key)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudentError(f"{key} must be a number, got {value!r}")
    if not low <= value <= high:
        raise StudentError(f"{key} = {value:g} is outside the allowed range [{low:g}, {high:g}]")
    return float(value)


def _gains(answers, key) -> tuple:
    value = answers.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        raise StudentError(f"{key} must be a list of 4 numbers [K_pos, K_ori, D_pos, D_ori], got {value!r}")
    gains = tuple(_number({key: v}, key, 0.0, 1e5) for v in value)
    if not 100.0 <= gains[0] <= 3000.0:
        raise StudentError(f"{key}: K_pos = {gains[0]:g} N/m is outside [100, 3000]")
    return gains


def _reproduced(reported: float, measured: float, relative: float, absolute: float) -> bool:
    return math.isfinite(measured) and abs(reported - measured) <= max(relative * abs(measured), absolute)


def _run(ctx, experiment, needs):
    ctx.require(*needs)
    run = ctx.run(experiment)
    if run.error:
        raise StudentError(f"re-running your code failed: {run.problem()}")
    return run.figures


def _compare(label, reported, measured, unit, ok) -> str:
    return f"{label}: you reported {fmt(reported, unit)}, re-running gives {fmt(measured, unit)}" + (
        "" if ok else " (not reproduced)"
    )


@check("Q1 static stiffness experiment", 3.0, CHECKS)
def q1(ctx) -> Outcome:
    answers = _answers(ctx)
    gains = _gains(answers, "q1_gains")
    reported = _number(answers, "q1_deflection")
    figures = _run(ctx, experiments.StaticPush(axis=0, load=5.0, gains=gains), ("ImpedanceController",))
    ok = _reproduced(reported, figures["deflection"], 0.05, 1e-4)
    return Outcome(
        float(ok), _compare("deflection under 5 N along x", reported * 1e3, figures["deflection"] * 1e3, "mm", ok)
    )


@check("Q2 compliant vs stiff contact", 4.0, CHECKS)
def q2(ctx) -> Outcome:
    answers = _answers(ctx)
    soft, stiff = _gains(answers, "q2_gains_soft"), _gains(answers, "q2_gains_stiff")
    if not soft[0] < stiff[0]:
        raise StudentError("q2_gains_soft must have a lower K_pos than q2_gains_stiff")
    needs = ("ImpedanceController", "run_impedance_control")
    score, lines = 0.0, []
    for label, gains in (("soft", soft), ("stiff", stiff)):
        figures = _run(ctx, experiments.Step4Contact(gains=gains), needs)
        for figure, relative, absolute in (("steady_force", 0.05, 0.2), ("peak_force", 0.10, 1.0)):
            key = f"q2_{figure}_{label}"
            reported = _number(answers, key)
            ok = _reproduced(reported, figures[figure], relative, absolute)
            score += 0.25 * ok
            lines.append(_compare(key, reported, figures[figure], "N", ok))
    return Outcome(score, "; ".join(lines))


@check("Q3 force tracking", 3.0, CHECKS)
def q3(ctx) -> Outcome:
    answers = _answers(ctx)
    force = _number(answers, "q3_force", 5.0, 20.0)
    figures = _run(ctx, experiments.ForceRegulation(force=force), ("ForceController",))
    if not figures.get("contact"):
        raise StudentError("re-running your ForceController, the tip never touched the table")
    score, lines = 0.0, []
    for key, figure, unit, relative, absolute in (
        ("q3_steady_state_error", "steady_state_error", "N", 0.2, 0.02),
        ("q3_settling_time", "settling_time", "s", 0.1, 0.02),
    ):
        reported = _number(answers, key)
        ok = _reproduced(reported, figures[figure], relative, absolute)
        score += 0.5 * ok
        lines.append(_compare(key, reported, figures[figure], unit, ok))
    return Outcome(score, "; ".join(lines))


@check("Q4 integral action under a 3 N load", 3.0, CHECKS)
def q4(ctx) -> Outcome:
    answers = _answers(ctx)
    score, lines = 0.0, []
    for key, overrides in (("q4_error_with_integral", None), ("q4_error_without_integral", {"K_i": 0.0})):
        reported = _number(answers, key)
        figures = _run(ctx, experiments.ForceRegulation(bias=3.0, overrides=overrides), ("ForceController",))
        measured = figures.get("steady_state_error", math.inf)
        ok = _reproduced(reported, measured, 0.1, 0.02)
        score += 0.5 * ok
        lines.append(_compare(key, reported, measured, "N", ok))
    return Outcome(score, "; ".join(lines))


@check("Q5 predictions and choices", 2.0, CHECKS)
def q5(ctx) -> Outcome:
    answers = _answers(ctx)
    right, lines = 0, []
    for key, (expected, options) in CHOICES.items():
        value = answers.get(key)
        if value not in options:
            lines.append(f"{key} must be one of {', '.join(options)}, got {value!r}")
            continue
        right += value == expected
        lines.append(f"{key}: {value!r} is " + ("right" if value == expected else "not what the physics says"))
    return Outcome(right / len(CHOICES), "; ".join(lines))
