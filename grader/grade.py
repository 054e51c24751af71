"""Grading one submission: the assignment's criteria in order, each in a fresh student process.

A criterion's score depends only on the student's code for that criterion.
Where its checks need another part (impedance and force control need a
Jacobian; surface following needs a ForceController) and the student's part
failed the checks that decide it, the grader puts a stand-in in its place and
says so in that criterion's notes. What each criterion loads and which parts
may stand in are the manifest's (:mod:`forcelab.manifest`); which checks
decide a part is said by the checks (``decides=``).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from forcelab import manifest
from grader import substitutes as substitutes_for
from grader.rubric import Grade
from grader.runner import run_criterion
from grader.sandbox import Limits, Sandbox
from grader.submission import Submission

# {criterion: the student modules it loads} of the lab (a view of the manifest, for scripts)
CRITERION_MODULES = {criterion.name: criterion.loads for criterion in manifest.LAB07.criteria}


def checks_of(criterion: str, assignment: manifest.Assignment = manifest.LAB07) -> list:
    """The ``CHECKS`` of a criterion's check module, as the manifest names it."""
    return importlib.import_module(assignment.criterion(criterion).checks).CHECKS


def parts_failed(criterion: str, failed_checks: set[str], assignment: manifest.Assignment = manifest.LAB07) -> set:
    """The parts the criterion's failed checks decide against (``decides=`` on each check)."""
    return {part for check in checks_of(criterion, assignment) if check.name in failed_checks for part in check.decides}


def grade(
    submission: Submission,
    isolated: bool = True,
    limits: Limits | None = None,
    progress: Callable[[str, object], None] | None = None,
    criteria=None,
) -> Grade:
    """Grade ``submission`` against its assignment's whole rubric (or the named ``criteria``)."""
    assignment = manifest.get(submission.assignment)
    results = {}
    confinement = {}
    failed: set[str] = set()  # the parts that failed the checks deciding them, in the criteria graded so far
    for name in criteria or assignment.criterion_names:
        criterion = assignment.criterion(name)
        standing_in = [
            part for part in assignment.parts if part.name in criterion.substitutable and part.name in failed
        ]
        notes = [part.note for part in standing_in] + list(submission.problems)
        if progress:
            progress("start", name)
        stand_ins = substitutes_for.for_parts({part.name for part in standing_in}, assignment)
        with Sandbox(submission.modules_for(criterion.loads), stand_ins, limits, isolated) as sandbox:
            sandbox.submission = submission
            checks = checks_of(name, assignment)
            result, failed_checks = run_criterion(name, criterion.points, checks, sandbox, notes)
            confinement[name] = sandbox.confinement if isolated else "none (in-process)"
        failed |= parts_failed(name, failed_checks, assignment)
        results[name] = result
        if progress:
            progress("done", result)
    isolation = {"process": "separate" if isolated else "in-process", "confinement": confinement}
    return Grade(results, isolation, assignment.name)
