"""Grading one submission: the five criteria in order, each in a fresh student process.

A criterion's score depends only on the student's code for that criterion.
Where its checks need another part (impedance and force control need a
Jacobian; surface following needs a ForceController) and the student's part
failed its own checks, the grader puts a stand-in in its place and says so
in that criterion's notes.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from grader import substitutes as substitutes_for
from grader.rubric import CRITERIA, Grade
from grader.runner import run_criterion
from grader.sandbox import Limits, Sandbox
from grader.submission import Submission

# The modules each criterion loads: a broken later module never reaches an earlier criterion.
CRITERION_MODULES = {
    "jacobian": ("impedance_controller",),
    "impedance": ("impedance_controller",),
    "force_control": ("impedance_controller", "force_controller"),
    "surface_following": ("impedance_controller", "force_controller", "surface_following"),
    "analysis": ("impedance_controller", "force_controller", "surface_following"),
}
JACOBIAN_NOTE = (
    "Your compute_jacobian failed its own checks, so this criterion's checks used the lab text's "
    "Jacobian (mj_jacBody at end_effector) in its place: a Jacobian bug costs Jacobian points only."
)
FORCE_NOTE = (
    "Your ForceController failed some of its own checks, so surface following was graded with the "
    "reference ForceController driving your surface_following: a force-control bug costs force-control "
    "points only."
)


def checks_of(criterion: str) -> list:
    return importlib.import_module(f"grader.checks.{criterion}").CHECKS


def grade(
    submission: Submission,
    isolated: bool = True,
    limits: Limits | None = None,
    progress: Callable[[str, object], None] | None = None,
    criteria=None,
) -> Grade:
    """Grade ``submission`` against the whole rubric (or the named ``criteria``)."""
    results = {}
    confinement = {}
    failed: dict[str, set[str]] = {}
    for name in criteria or CRITERIA:
        parts, notes = set(), []
        if name in ("impedance", "force_control", "surface_following") and failed.get("jacobian"):
            parts.add("compute_jacobian")
            notes.append(JACOBIAN_NOTE)
        if name == "surface_following" and _needed_failed("force_control", name, failed):
            parts.add("ForceController")
            notes.append(FORCE_NOTE)
        notes.extend(submission.problems)
        if progress:
            progress("start", name)
        with Sandbox(
            submission.modules_for(CRITERION_MODULES[name]), substitutes_for.for_parts(parts), limits, isolated
        ) as sandbox:
            sandbox.submission = submission
            result, failed[name] = run_criterion(name, CRITERIA[name], checks_of(name), sandbox, notes)
            confinement[name] = sandbox.confinement if isolated else "none (in-process)"
        results[name] = result
        if progress:
            progress("done", result)
    return Grade(results, {"process": "separate" if isolated else "in-process", "confinement": confinement})


def _needed_failed(criterion: str, by: str, failed: dict[str, set[str]]) -> bool:
    if criterion not in failed:
        return False
    return any(check.name in failed[criterion] and by in check.needed_by for check in checks_of(criterion))
