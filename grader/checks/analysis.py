"""Analysis (15 points): the analysis notebook's answers, reproduced.

Numbers earn points only when the grader reproduces them by re-running the
student's OWN controllers (no stand-ins) with the parameters the student
stated; predictions and choices are checked against the physics. Answers are
read without running the notebook (``forcelab.export.read_answers``).

Tolerances: the runs are deterministic, so a number copied from the
notebook matches to many digits; 5 % (10 % for peak forces, which depend on
a single impact sample) leaves room for rounding when copying.

A measured figure can be "not measurable" (the force never settled, the
student's code raised): the student then writes ``None``, and that answer is
reproduced when the grader's re-run is not measurable either. The analysis
grades the analysis; the controller's failure is already scored in its own
criterion.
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


def _number(answers, key, low=-math.inf, high=math.inf, allow_none=False) -> float | None:
    if key not in answers:
        raise StudentError(f"{key} is missing from ANSWERS")
    value = answers[key]
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudentError(f"{key} must be a number" + (" (or None)" if allow_none else "") + f", got {value!r}")
    if not low <= value <= high:
        raise StudentError(f"{key} = {value:g} is outside the allowed range [{low:g}, {high:g}]")
    return float(value)


K_POS_RANGE = (100.0, 3000.0)  # [N/m] the translational stiffness an answer's gains may state


def _gains(answers, key) -> tuple:
    value = answers.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 4:
        raise StudentError(f"{key} must be a list of 4 numbers [K_pos, K_ori, D_pos, D_ori], got {value!r}")
    gains = tuple(_number({key: v}, key, 0.0, 1e5) for v in value)
    low, high = K_POS_RANGE
    if not low <= gains[0] <= high:
        raise StudentError(f"{key}: K_pos = {gains[0]:g} N/m is outside [{low:g}, {high:g}]")
    return gains


def _reproduced(reported: float | None, measured: float | None, relative: float, absolute: float) -> bool:
    if reported is None or measured is None:
        return reported is None and measured is None
    return abs(reported - measured) <= max(relative * abs(measured), absolute)


def _measure(ctx, experiment, needs, figure: str) -> float | None:
    """The figure of the student's own run, or None when it is not measurable (raised, stopped, infinite)."""
    ctx.require(*needs)
    try:
        run = ctx.run(experiment)
    except StudentError:
        return None  # the student's code could not run it: not measurable
    value = run.figures.get(figure)
    if run.error or run.fault or value is None or not math.isfinite(value):
        return None
    return float(value)


def _show(value, unit) -> str:
    return "None (not measurable)" if value is None else fmt(value, unit)


def _compare(label, reported, measured, unit, ok) -> str:
    text = f"{label}: you reported {_show(reported, unit)}, re-running gives {_show(measured, unit)}"
    return text + ("" if ok else " (not reproduced)")


def _scaled(value, factor):
    return None if value is None else value * factor


@check("Q1 static stiffness experiment", 3.0, CHECKS)
def q1(ctx) -> Outcome:
    """The static deflection the student reported is reproduced by their own controller (any gains stated)."""
    answers = _answers(ctx)
    gains = _gains(answers, "q1_gains")
    reported = _number(answers, "q1_deflection", allow_none=True)
    measured = _measure(
        ctx, experiments.StaticPush(axis=0, load=5.0, gains=gains), ("ImpedanceController",), "deflection"
    )
    ok = _reproduced(reported, measured, 0.05, 1e-4)
    return Outcome(
        float(ok), _compare("deflection under 5 N along x", _scaled(reported, 1e3), _scaled(measured, 1e3), "mm", ok)
    )


@check("Q2 compliant vs stiff contact", 4.0, CHECKS)
def q2(ctx) -> Outcome:
    """The Step 4 forces reported are reproduced (steady and peak, soft and stiff), within the tolerances."""
    answers = _answers(ctx)
    soft, stiff = _gains(answers, "q2_gains_soft"), _gains(answers, "q2_gains_stiff")
    if not soft[0] < stiff[0]:
        raise StudentError("q2_gains_soft must have a lower K_pos than q2_gains_stiff")
    needs = ("ImpedanceController", "run_impedance_control")
    score, lines = 0.0, []
    for label, gains in (("soft", soft), ("stiff", stiff)):
        for figure, relative, absolute in (("steady_force", 0.05, 0.2), ("peak_force", 0.10, 1.0)):
            key = f"q2_{figure}_{label}"
            reported = _number(answers, key, allow_none=True)
            measured = _measure(ctx, experiments.Step4Contact(gains=gains), needs, figure)
            ok = _reproduced(reported, measured, relative, absolute)
            score += 0.25 * ok
            lines.append(_compare(key, reported, measured, "N", ok))
    return Outcome(score, "; ".join(lines))


@check("Q3 force tracking", 3.0, CHECKS)
def q3(ctx) -> Outcome:
    """Steady-state error and settling time of the student's own force controller are reproduced."""
    answers = _answers(ctx)
    force = _number(answers, "q3_force", 5.0, 20.0)
    score, lines = 0.0, []
    for key, figure, unit, relative, absolute in (
        ("q3_steady_state_error", "steady_state_error", "N", 0.2, 0.02),
        ("q3_settling_time", "settling_time", "s", 0.1, 0.02),
    ):
        reported = _number(answers, key, allow_none=True)
        measured = _measure(ctx, experiments.ForceRegulation(force=force), ("ForceController",), figure)
        ok = _reproduced(reported, measured, relative, absolute)
        score += 0.5 * ok
        lines.append(_compare(key, reported, measured, unit, ok))
    return Outcome(score, "; ".join(lines))


@check("Q4 integral action under a 3 N load", 3.0, CHECKS)
def q4(ctx) -> Outcome:
    """Errors with and without the integral (K_i = 0 set through the attribute) are reproduced."""
    answers = _answers(ctx)
    score, lines = 0.0, []
    for key, overrides in (("q4_error_with_integral", None), ("q4_error_without_integral", {"K_i": 0.0})):
        reported = _number(answers, key, allow_none=True)
        measured = _measure(
            ctx, experiments.ForceRegulation(bias=3.0, overrides=overrides), ("ForceController",), "steady_state_error"
        )
        ok = _reproduced(reported, measured, 0.1, 0.02)
        score += 0.5 * ok
        lines.append(_compare(key, reported, measured, "N", ok))
    return Outcome(score, "; ".join(lines))


@check("Q5 predictions and choices", 2.0, CHECKS)
def q5(ctx) -> Outcome:
    """The predictions: stiffness doubled halves the deflection; force control for an unknown surface height."""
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
