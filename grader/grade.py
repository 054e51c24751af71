"""Grading one submission: the assignment's criteria in order, each in a fresh student process.

A criterion's score depends only on the student's code for that criterion.
Where its checks need another part (impedance and force control need a
Jacobian; surface following needs a ForceController) and the student's part
failed the checks that decide it, the grader puts a stand-in in its place and
says so in that criterion's notes. A part whose deciding checks are
closed-loop runs and which a criterion's code subclasses (the core
ForceController, for extensions 09 and 10: ``Part.only_when_short``) is decided
only when that criterion falls short on the student's own part, and the grade
on its stand-in is kept only when it is higher. What each criterion loads and
which parts may stand in are the manifest's (:mod:`forcelab.manifest`); which
checks decide a part is said by the checks (``decides=``).
"""

from __future__ import annotations

import contextlib
import importlib
from collections.abc import Callable

from forcelab import manifest
from grader import substitutes as substitutes_for
from grader.rubric import CriterionResult, Grade
from grader.runner import not_submitted, not_written, run_criterion
from grader.sandbox import Limits, Sandbox, forked_student_processes
from grader.submission import Submission, with_core_lab

# {criterion: the student modules it loads} of the lab (a view of the manifest, for scripts)
CRITERION_MODULES = {criterion.name: criterion.loads for criterion in manifest.LAB07.criteria}
FAILED_WORDS = ("failed some of its own checks", "failed its own checks")


def _stand_in_note(part: manifest.Part, results: dict) -> str:
    """The part's note, saying "is not written yet" when the student's part is a stub (not "failed its checks")."""
    provider = results.get(part.provider)
    state = None
    if provider is not None and not_written(provider):
        state = "is not written yet"
    elif provider is not None and not_submitted(provider):
        state = "is not in your submission"
    note = part.note
    for words in FAILED_WORDS if state else ():
        note = note.replace(words, state)
    return note


def _borrowed_bug_notes(
    assignment: manifest.Assignment, name: str, result: CriterionResult, sandbox: Sandbox, results: dict
) -> list[str]:
    """Notes naming the student's own functions that carried another criterion's bug into this one.

    The functions are those the criterion's own module (``graded_by`` in the manifest) takes from the
    student's other modules; the criterion testing each is the manifest's (``tested_by``, else the
    module's ``graded_by``). A function of the core lab borrowed by an extension is not noted: the
    extension's grading does not run the core lab's criteria (a failed core part is stood in for).
    """
    own_module = assignment.module_graded_by(name)
    if result.passed or own_module is None:
        return []
    report = sandbox.load_report.get(own_module) or {}
    uses = report.get("uses") if isinstance(report, dict) else None
    by_owner: dict[str, list[str]] = {}
    for function, module in sorted((uses or {}).items()):
        owner = assignment.criterion_testing(function, module)
        if owner is None or owner == name or function in sandbox.substitutes or owner not in results:
            continue
        if not results[owner].passed and not not_submitted(results[owner]):
            by_owner.setdefault(owner, []).append(function)
    notes = []
    for owner, functions in by_owner.items():
        failed = [check.name for check in results[owner].checks if check.score < check.max - 1e-9][:3]
        names = ", ".join(f"`{function}`" for function in functions)
        notes.append(
            f"Your {own_module}.py uses your {names} from {assignment.criterion(owner).notebook}, whose "
            f"checks failed ({'; '.join(failed)}): your {assignment.titles[name].lower()} really runs that code, "
            "so a bug there can cost points here too."
        )
    return notes


def checks_of(criterion: str, assignment: manifest.Assignment = manifest.LAB07) -> list:
    """The ``CHECKS`` of a criterion's check module, as the manifest names it."""
    return importlib.import_module(assignment.criterion(criterion).checks).CHECKS


def parts_failed(criterion: str, failed_checks: set[str], assignment: manifest.Assignment = manifest.LAB07) -> set:
    """The parts the criterion's failed checks decide against (``decides=`` on each check)."""
    return {part for check in checks_of(criterion, assignment) if check.name in failed_checks for part in check.decides}


def _missing_base_modules(
    submission: Submission, assignment: manifest.Assignment, criterion: manifest.Criterion
) -> list[str]:
    """A note when the criterion loads modules of the assignment it builds on that the student's files lack."""
    if not assignment.builds_on:
        return []
    base = manifest.get(assignment.builds_on).module_names
    missing = [name for name in criterion.loads if name in base and name not in submission.modules]
    stood_in = {assignment.module_defining(part.name) for part in assignment.parts if part.stand_in == "code"}
    missing = [name for name in missing if name not in stood_in]
    if not missing:
        return []
    return [manifest.CORE_MISSING_NOTE.format(modules=" and ".join(f"{name}.py" for name in missing))]


def core_parts_failed(
    submission: Submission,
    assignment: manifest.Assignment,
    isolated: bool = True,
    limits: Limits | None = None,
    when_short: bool = False,
) -> tuple[set[str], dict[str, CriterionResult]]:
    """The parts from the assignment it builds on (``builds_on``) that fail the checks deciding them there.

    Only the provider's checks that decide one of those parts run (``decides=``; for the core lab's
    compute_jacobian and sensor_wrench_world: queries at held states, no closed-loop run), on the
    student's core code found with the submission; a part not found fails them. ``when_short``: the
    parts decided only when a criterion falls short (``Part.only_when_short``: the ForceController, whose
    checks are closed-loop runs) instead of the others. Returns the failed parts and the providers'
    results (for the stand-in notes).
    """
    borrowed = [
        part
        for part in assignment.parts
        if assignment.provider_assignment(part) is not assignment and part.only_when_short == when_short
    ]
    failed: set[str] = set()
    results: dict[str, CriterionResult] = {}
    for provider in dict.fromkeys(part.provider for part in borrowed):
        owner = assignment.provider_assignment(next(p for p in borrowed if p.provider == provider))
        wanted = {part.name for part in borrowed if part.provider == provider}
        checks = [check for check in checks_of(provider, owner) if set(check.decides) & wanted]
        criterion = owner.criterion(provider)
        with Sandbox(submission.modules_for(criterion.loads), {}, limits, isolated) as sandbox:
            sandbox.submission = submission.core or submission
            points = sum(check.points for check in checks)
            results[provider], failed_checks = run_criterion(provider, points, checks, sandbox)
        failed |= {part for check in checks if check.name in failed_checks for part in check.decides} & wanted
    return failed, results


def grade(
    submission: Submission,
    isolated: bool = True,
    limits: Limits | None = None,
    progress: Callable[[str, object], None] | None = None,
    criteria=None,
) -> Grade:
    """Grade ``submission`` against its assignment's whole rubric (or the named ``criteria``).

    Its student processes (one per criterion) are forked from one process that imported the harness once
    (:func:`grader.sandbox.forked_student_processes`), each as isolated as a process of its own.
    """
    with forked_student_processes() if isolated else contextlib.nullcontext():
        return _grade(submission, isolated, limits, progress, criteria)


def _grade(submission, isolated, limits, progress, criteria) -> Grade:
    assignment = manifest.get(submission.assignment)
    results = {}
    confinement = {}
    failed: set[str] = set()  # the parts that failed the checks deciding them, in the criteria graded so far
    deciders: dict[str, CriterionResult] = {}  # the results of the criteria that decided a part (for its note)
    decided_when_short = None  # (failed parts, deciders) of the parts tried only when short, once decided
    if assignment.builds_on:  # the extensions: the student's core lab, and which of its parts fail
        submission = with_core_lab(submission)
        failed, deciders = core_parts_failed(submission, assignment, isolated, limits)

    def graded(name: str, standing_in: list, known: dict):
        criterion = assignment.criterion(name)
        stand_in_notes = [_stand_in_note(part, known) for part in standing_in]
        notes = stand_in_notes + _missing_base_modules(submission, assignment, criterion) + list(submission.problems)
        stand_ins = substitutes_for.for_parts({part.name for part in standing_in}, assignment)
        modules = submission.modules_for(criterion.loads)
        for part in standing_in:  # a core module not found at all: its stand-ins still go in it
            if part.stand_in == "code" and assignment.provider_assignment(part) is not assignment:
                modules.setdefault(assignment.module_defining(part.name), [])
        with Sandbox(modules, stand_ins, limits, isolated) as sandbox:
            sandbox.submission = submission
            checks = checks_of(name, assignment)
            result, failed_checks = run_criterion(name, criterion.points, checks, sandbox, notes)
            where = sandbox.confinement if isolated else "none (in-process)"
            if not_submitted(result):  # nothing of this criterion is there: nothing was stood in for
                result.notes = [note for note in result.notes if note not in stand_in_notes]
            result.notes.extend(_borrowed_bug_notes(assignment, name, result, sandbox, results))
        return result, failed_checks, where

    for name in criteria or assignment.criterion_names:
        criterion = assignment.criterion(name)
        substitutable = [part for part in assignment.parts if part.name in criterion.substitutable]
        standing_in = [part for part in substitutable if part.name in failed and not part.only_when_short]
        if progress:
            progress("start", name)
        result, failed_checks, confinement[name] = graded(name, standing_in, {**deciders, **results})
        when_short = [part for part in substitutable if part.only_when_short]
        handed_in = assignment.module_graded_by(name) in submission.modules  # its own module, even if it failed
        if when_short and handed_in and result.score < criterion.points - 1e-9:
            if decided_when_short is None:
                decided_when_short = core_parts_failed(submission, assignment, isolated, limits, when_short=True)
            failed_when_short, when_short_deciders = decided_when_short
            tried = [part for part in when_short if part.name in failed_when_short]
            if tried:  # graded again on the stand-in; the better grade is kept
                known = {**deciders, **when_short_deciders, **results}
                again = graded(name, standing_in + tried, known)
                if again[0].score > result.score:
                    result, failed_checks, confinement[name] = again
        failed |= parts_failed(name, failed_checks, assignment)
        results[name] = result
        if progress:
            progress("done", result)
    isolation = {"process": "separate" if isolated else "in-process", "confinement": confinement}
    return Grade(results, isolation, assignment.name)
