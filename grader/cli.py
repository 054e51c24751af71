"""``forcelab``: the instructor's command.

forcelab grade PATH [--json]        grade one submission (notebook, folder of notebooks, or code files)
forcelab autograde [-j N]           grade a whole class in an nbgrader course directory
forcelab autograde --scheduler tcp://HOST:PORT
                                    the same, the physics fanned out over a dask.distributed cluster
forcelab release                    generate the student version (and solutions/) from the instructor notebooks,
                                    and the student bundle (notebooks + student-side wheel) in bundle/ASSIGNMENT
forcelab check-release              fail if the committed release or solutions/ differ from a fresh generation
forcelab validate                   the instructor notebooks must score full marks, the blank release 0
                                    (--assignment lab07_extensions: the extension assignment, here and for
                                    grade, autograde, release and check-release)
forcelab example-class [DEST]       the main job: a bundled example class, released, submitted, collected,
                                    autograded through nbgrader, with feedback, exports and the class table
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
from pathlib import Path

from forcelab import manifest

SCHEDULER_HELP = (
    "a dask.distributed scheduler (tcp://HOST:PORT): one task per submission on its workers; the gradebook, "
    "feedback and exports stay here (needs the cluster extra: pip install -e '.[cluster]')"
)


def _err(*parts) -> None:
    print(*parts, file=sys.stderr, flush=True)


def cmd_grade(args) -> int:
    from grader import grade, report, submission

    try:
        loaded = submission.load(args.path, args.assignment)
    except submission.SubmissionError as error:
        _err(f"forcelab grade: {error}")
        return 2
    progress = (
        None if args.json else (lambda event, value: _err(f"  grading {value} ...") if event == "start" else None)
    )
    result = grade.grade(loaded, isolated=not args.no_isolation, progress=progress)
    if args.json:
        sys.stdout.write(json.dumps(result.as_dict()) + "\n")
    else:
        print(report.rubric_table(result))
    return 0


def _run_stopped_errors():
    """What stops a class's run with a message and exit code 2 (nothing graded is lost)."""
    from grader import course, gradebook_lock, storage

    return (course.CourseError, storage.StorageFull, gradebook_lock.GradebookLocked)


def _gradebook_wait(args) -> float:
    from grader import course

    return course.GRADEBOOK_WAIT if args.gradebook_wait is None else args.gradebook_wait


def _scheduler_unreachable(args, command: str) -> bool:
    """``--scheduler`` given and nothing listening there: say so at once, before loading the grader."""
    if not args.scheduler:
        return False
    from grader import cluster

    try:
        cluster.check_reachable(args.scheduler)
    except cluster.ClusterError as error:
        _err(f"forcelab {command}: {error}")
        return True
    return False


def cmd_autograde(args) -> int:
    if _scheduler_unreachable(args, "autograde"):
        return 2
    from grader import course, lifetime

    try:
        with lifetime.interruptible():
            result = course.autograde(
                Path(args.course),
                args.assignment,
                args.jobs,
                args.student or None,
                feedback=not args.no_feedback,
                export_grades=not args.no_export,
                wait=not args.no_wait,
                log=_err,
                gradebook_wait=_gradebook_wait(args),
                scheduler=args.scheduler,
            )
    except lifetime.Interrupted as stop:
        _err(f"\n{stop.message()}")
        return lifetime.INTERRUPTED_EXIT_CODE
    except _run_stopped_errors() as error:
        _err(f"\nforcelab autograde: {error}")
        return 2
    print_class_table(Path(args.course), args.assignment)
    print(course.summary_line(result))
    return _report_failures(result)


def _report_failures(result: dict) -> int:
    """Each student's problem on stderr; 1 if a student is not in the gradebook (the next run grades them)."""
    for student, why in sorted(result["failed"].items()):
        _err(f"  {student}: {why}")
    missing = result.get("not_graded", [])
    if missing:
        _err(
            f"{len(missing)} of the submissions are not in the gradebook: {', '.join(missing)} "
            "(see above; run the same command again once that is fixed)"
        )
        return 1
    return 0


def print_class_table(course_root: Path, assignment: str) -> None:
    from grader import course

    rubric = manifest.get(assignment)
    criteria = rubric.points
    short = {name: title.split()[0] for name, title in rubric.titles.items()}  # "Jacobian computation" -> "Jacobian"
    header = f"{'student':<22}" + "".join(f"{short[n][:9]:>10}" for n in criteria) + f"{'total':>8}"
    print(header)
    print(f"{'(max)':<22}" + "".join(f"{criteria[n]:>10.0f}" for n in criteria) + f"{rubric.max_total:>8.0f}")
    print("-" * len(header))
    for row in course.class_table(course_root, assignment):
        if row["total"] is None:
            print(f"{row['student']:<22}  (not graded)")
            continue
        print(f"{row['student']:<22}" + "".join(f"{row[n]:>10.2f}" for n in criteria) + f"{row['total']:>8.2f}")


def cmd_release(args) -> int:
    from grader import course

    course_root = Path(args.course)
    solutions = course.SOLUTIONS if course_root.resolve() == course.COURSE_ROOT.resolve() else None
    try:
        release_dir = course.release(course_root, args.assignment, solutions)
    except course.CourseError as error:
        _err(f"forcelab release: {error}")
        return 2
    print(f"released {release_dir}" + (f"; solutions in {solutions}" if solutions else ""))
    from grader import bundle

    bundle_dir = bundle.build(course_root, args.assignment)
    print(f"the student bundle (release notebooks + the student-side library): {bundle_dir} and {bundle_dir}.zip")
    return cmd_check_release(args)


def cmd_check_release(args) -> int:
    from grader import course

    course_root = Path(args.course)
    solutions = course.SOLUTIONS if course_root.resolve() == course.COURSE_ROOT.resolve() else None
    problems = course.drift(course_root, args.assignment, solutions)
    for problem in problems:
        _err(f"drift: {problem}")
    if not problems:
        print("the committed release and solutions match a fresh generation")
    return 1 if problems else 0


def cmd_validate(args) -> int:
    from grader import grade, report, submission

    course_root = Path(args.course)
    full = manifest.get(args.assignment).max_total
    ok = True
    for label, folder, expected in (
        ("instructor source", course_root / "source" / args.assignment, full),
        ("blank release", course_root / "release" / args.assignment, 0.0),
    ):
        result = grade.grade(submission.load(folder, args.assignment))
        passed = result.total == expected
        ok &= passed
        print(f"{label}: {result.total:g}/{full:g} (expected {expected:g}) {'ok' if passed else 'FAILED'}")
        if not passed:
            print(report.rubric_table(result))
    return 0 if ok else 1


def cmd_example_class(args) -> int:
    from grader import course, example_class, lifetime

    destination = Path(args.dest).resolve()
    if _scheduler_unreachable(args, "example-class"):
        return 2
    if args.scheduler:  # a cluster without workers, or with another grader, is refused before the build too
        from grader import cluster

        try:
            cluster.connect(args.scheduler, log=_err).close()
        except cluster.ClusterError as error:
            _err(f"forcelab example-class: {error}")
            return 2
    try:
        with lifetime.interruptible():
            try:
                example_class.build(destination, log=_err, jobs=args.jobs)
            except lifetime.Interrupted:
                _err("\ninterrupted while building the example class: run the same command again (it starts afresh)")
                return lifetime.INTERRUPTED_EXIT_CODE
            result = course.autograde(
                destination,
                course.ASSIGNMENT,
                args.jobs,
                log=_err,
                gradebook_wait=_gradebook_wait(args),
                scheduler=args.scheduler,
            )
    except lifetime.Interrupted as stop:
        _err(f"\n{stop.message()}")
        _err(f"(to resume: forcelab autograde --course {destination})")
        return lifetime.INTERRUPTED_EXIT_CODE
    except _run_stopped_errors() as error:
        _err(f"\nforcelab example-class: {error}")
        return 2
    print()
    print(
        f"Example class in {destination}: gradebook {destination / 'gradebook.db'}, grades {result['csv']}, "
        f"feedback in {destination / 'feedback'}"
    )
    print_class_table(destination, course.ASSIGNMENT)
    csv_scores = course.gradebook_scores(destination)
    rows = {row["student"]: row["total"] for row in course.class_table(destination, course.ASSIGNMENT)}
    mismatched = {s: (rows.get(s), v) for s, v in csv_scores.items() if rows.get(s) is None or abs(rows[s] - v) > 0.01}
    if mismatched:
        _err(f"gradebook and grade records disagree: {mismatched}")
        return 1
    print(f"nbgrader's gradebook holds the same totals for all {len(csv_scores)} students")
    print(course.summary_line(result))
    return _report_failures(result)


def _workers(text: str) -> int:
    """``-j``: a whole number of grading workers, at least 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number of workers, at least 1, not {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(
            f"must be at least 1, not {value} (the number of grading processes; this machine has "
            f"{os.cpu_count() or 1} cores)"
        )
    return value


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number of seconds, not {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be 0 s or more (and finite), not {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    # nbgrader calls `alembic`: make this Python's bin directory visible to it
    os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")
    from grader import layout  # not grader.course: `forcelab grade` need not load nbgrader (~3 s)

    parser = argparse.ArgumentParser(
        prog="forcelab",
        description=__doc__.split("\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__,
    )
    commands = parser.add_subparsers(dest="command", required=True)

    grade_parser = commands.add_parser("grade", help="grade one submission")
    grade_parser.add_argument("path", help="a notebook, a folder of the lab's notebooks, or a folder of code files")
    grade_parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else on stdout")
    grade_parser.add_argument(
        "--no-isolation",
        action="store_true",
        help="run the student's code in this process (benchmarks only: never for real grading)",
    )
    grade_parser.add_argument(
        "--assignment",
        choices=list(manifest.ASSIGNMENTS),
        help="whose rubric (default: the assignment the submission's files belong to, e.g. lab07_extensions "
        "for the extension notebooks; the extensions' core lab is found beside them in ../lab07)",
    )
    grade_parser.set_defaults(run=cmd_grade)

    def course_args(sub):
        sub.add_argument("--course", default=str(layout.COURSE_ROOT), help="the nbgrader course directory")
        sub.add_argument("--assignment", default=layout.ASSIGNMENT, choices=list(manifest.ASSIGNMENTS))

    auto = commands.add_parser("autograde", help="grade a whole class (parallel, resumable)")
    course_args(auto)
    auto.add_argument("-j", "--jobs", type=_workers, default=os.cpu_count() or 1, help="parallel grading workers")
    auto.add_argument("--student", action="append", help="only this student (repeatable)")
    auto.add_argument("--no-feedback", action="store_true")
    auto.add_argument("--no-export", action="store_true")
    auto.add_argument(
        "--no-wait", action="store_true", help="refuse instead of waiting if another run holds the course"
    )
    gradebook_wait = {
        "type": _seconds,
        "default": None,
        "metavar": "SECONDS",
        "help": "how long to wait for a gradebook another program holds locked (default: one minute)",
    }
    auto.add_argument("--gradebook-wait", **gradebook_wait)
    auto.add_argument("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
    auto.set_defaults(run=cmd_autograde)

    for name, function, text in (
        ("release", cmd_release, "generate the student version"),
        ("check-release", cmd_check_release, "check the release and solutions for drift"),
        ("validate", cmd_validate, "instructor notebooks 100, blank release 0"),
    ):
        sub = commands.add_parser(name, help=text)
        course_args(sub)
        sub.set_defaults(run=function)

    example = commands.add_parser("example-class", help="run the whole instructor workflow on a bundled class")
    example.add_argument("dest", nargs="?", default=str(Path(tempfile.gettempdir()) / "forcelab-example-class"))
    example.add_argument("-j", "--jobs", type=_workers, default=os.cpu_count() or 1)
    example.add_argument("--gradebook-wait", **gradebook_wait)
    example.add_argument("--scheduler", metavar="ADDRESS", help=SCHEDULER_HELP)
    example.set_defaults(run=cmd_example_class)

    args = parser.parse_args(argv)
    try:
        with contextlib.suppress(BrokenPipeError):
            return args.run(args)
    except KeyboardInterrupt:  # a Ctrl-C before a command's own handling started (it resumes all the same)
        _err("\ninterrupted: run the same command again to resume")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
