"""How long grading takes on this machine: one submission, a class, the control loop, the process boundary.

Run it from the repository root (nbgrader needs the venv's ``bin`` on ``PATH``;
this script puts it there for its own subprocesses)::

    .venv/bin/python benchmarks/grading.py            # everything: ~10 min on 2 quiet cores, more under load
    .venv/bin/python benchmarks/grading.py --only 3,4 # some sections only
    .venv/bin/python benchmarks/grading.py --only 1 --baseline 4a0b1c4  # CPU per check, that commit against this one

It measures, in one run, and prints beside each target:

1. one submission (the reference solution as a student hands it in: the
   release notebooks with the instructor's solution cells filled in, i.e.
   ``notebooks/source/lab07`` in notebook form): ``forcelab grade --json``
   as a subprocess, ``grade.grade()`` in this process, and ``nbgrader
   autograde`` in a temporary course with the grade-record cache empty (so
   the physics runs inside nbgrader through ``GradeWithForceLab``), beside
   ``nbgrader autograde`` of a one-cell assignment run by nbgrader's own
   ``Execute`` preprocessor;
   and the CPU time (the grader's process and the student's) of each
   criterion and of each check; with ``--baseline COMMIT``, that CPU time
   before (COMMIT's code, from ``git archive``, in both processes) and after
   (this checkout's), the two measured in turn ``--repeat`` times (medians);
2. a class of copies of that submission (each with one comment line changed,
   so every submission hash differs) through ``grader.course.autograde``
   with 2 workers, its phases (physics, gradebook, feedback, export) as its
   summary line reports them (the gradebook and feedback after the physics,
   i.e. what the instructor waits for, and those done beside it); nbgrader's phases of a few of them again, as
   commands (a process per student, as before) and through its API (as
   ``forcelab autograde`` runs them now), and the CPU a student of those
   phases in this process with nbgrader's own preprocessors, engines and
   nbconvert's exporter (before) and with ForceLab's cuts (after), paired;
   then the physics of a few of them again with 1 worker and with
   2, back to back, for the speed-up (``--full``: all), and on a real local
   Dask cluster (``dask scheduler`` + ``dask worker``) with 1 worker, then 2;
3. control steps per second: bare ``mj_step``, the reference impedance loop
   in plain Python, the same loop under the grader's recording
   (``sim.record_run``, the harness's ``op_experiment``, a whole check run
   through a sandbox), and the grader's ``sim.replay``;
4. the isolation overhead: ``grade.grade(isolated=True)`` against
   ``isolated=False``, the cost of one round trip through a started
   :class:`grader.sandbox.Sandbox`, and surface following graded with the
   ForceController as a remote (lockstep) substitute.

It is a benchmark, not a test: it says PASS/MISS per target and exits 0.
The machine is shared and noisy: compare figures within one run; cheap
measurements are repeated and their median is shown; the expensive ones
(whole gradings) run once.
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import json
import os
import pstats
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent
# nbgrader calls the `alembic` program of its environment (see /work/shared/conventions.md)
os.environ["PATH"] = str(VENV_BIN) + os.pathsep + os.environ.get("PATH", "")
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import mujoco  # noqa: E402
import nbformat  # noqa: E402
import numpy as np  # noqa: E402

from forcelab import experiments, scene, sim, tasks  # noqa: E402
from forcelab.runtime import harness, wire  # noqa: E402
from grader import course, grade, records, submission, substitutes  # noqa: E402
from grader.nbgrader_plugin import records_dir  # noqa: E402
from grader.rubric import CRITERIA  # noqa: E402
from grader.runner import Context, run_criterion  # noqa: E402
from grader.sandbox import Sandbox  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cpu_per_check import cpu_per_check  # noqa: E402

ASSIGNMENT = course.ASSIGNMENT
TRIVIAL_ASSIGNMENT = "one_cell"
TIMESTAMP = "2026-12-14 12:00:00.000000 UTC"  # nbgrader's submitted/<student>/<assignment>/timestamp.txt

TARGET_NBGRADER_SECONDS = 30.0  # [s] one full submission through nbgrader autograde, 2 cores
TARGET_CHECK_OVERHEAD = 2.0  # [-] time per step under the grader's machinery / plain Python loop
TARGET_ISOLATION = 1.5  # [-] grade(isolated=True) / grade(isolated=False)
TARGET_CLASS_PER_MINUTE = 6.5  # [submissions/min] a class of 20 at jobs=2 (a class of 200 in about 30 minutes)
TARGET_NBGRADER_PHASES_PER_STUDENT = 1.0  # [s] gradebook + feedback per student

CLASS_SIZE = 20  # submissions in the class of section 2
JOBS_SUBSET = 4  # submissions whose records are graded again, jobs=1 then jobs=2 (--full: the whole class)
LOOP_SECONDS = 5.0  # [s] simulated time of each control-loop measurement (2500 steps of 2 ms)
ROUND_TRIPS = 300  # requests timed per round-trip figure


# -- small utilities -----------------------------------------------------------


def timed(function: Callable, *args, **kwargs) -> tuple[float, object]:
    """(wall seconds, return value) of one call."""
    started = time.perf_counter()
    value = function(*args, **kwargs)
    return time.perf_counter() - started, value


def median_seconds(function: Callable, repeat: int) -> float:
    """Median wall time [s] of ``repeat`` calls."""
    return statistics.median(timed(function)[0] for _ in range(repeat))


@contextlib.contextmanager
def stderr_to(path: Path):
    """Send this process's fd 2 (autograde's progress bars, worker noise) to ``path``."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(path, "a") as log:
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)


def ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


def verdict(passed: bool) -> str:
    return "PASS" if passed else "MISS"


def print_section(title: str) -> None:
    load = ", ".join(f"{value:.2f}" for value in os.getloadavg())
    print(f"\n{title}\n{'=' * len(title)}\n  (load average {load} at the start)", flush=True)


def print_rows(rows: list[tuple[str, str, str]]) -> None:
    """Rows of (figure, value with unit, note)."""
    width = max(len(row[0]) for row in rows)
    value_width = max(len(row[1]) for row in rows)
    for name, value, note in rows:
        print(f"  {name:<{width}}  {value:>{value_width}}  {note}".rstrip(), flush=True)


def seconds(value: float) -> str:
    return f"{value:.2f} s"


def per_step(seconds_per_step: float) -> str:
    return f"{seconds_per_step * 1e6:.1f} µs/step"


def rate(steps_per_second: float) -> str:
    return f"{steps_per_second:,.0f} steps/s"


# -- submissions and courses ---------------------------------------------------


def write_reference_submission(folder: Path) -> Path:
    """The reference solution in the form a student hands it in: release notebooks, solution cells filled in."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, notebook in course.student_notebooks(course.COURSE_ROOT, ASSIGNMENT).items():
        nbformat.write(notebook, folder / name)
    return folder


def tag_submission(folder: Path, tag: str) -> None:
    """Change one line of the submission (a comment in the surface_following cell): its hash changes, not its grade."""
    path = folder / "05_surface_following.ipynb"
    notebook = nbformat.read(path, as_version=4)
    for cell in notebook.cells:
        if cell.cell_type == "code" and "def surface_following(" in cell.source:
            cell.source += f"\n# submission {tag}"
            break
    else:
        raise RuntimeError("no surface_following cell to tag")
    nbformat.write(notebook, path)


def submit(course_root: Path, student: str, assignment: str, notebooks: Path, tag: str | None = None) -> Path:
    """Put ``notebooks`` where ``nbgrader collect`` would: submitted/<student>/<assignment>, with timestamp.txt."""
    destination = course_root / "submitted" / student / assignment
    shutil.copytree(notebooks, destination, ignore=shutil.ignore_patterns("*.txt", "__pycache__"))
    if tag is not None:
        tag_submission(destination, tag)
    (destination / "timestamp.txt").write_text(TIMESTAMP, encoding="utf-8")
    return destination


def make_lab_course(root: Path) -> Path:
    """A course like notebooks/ (same nbgrader_config.py, so GradeWithForceLab), with lab07 generated."""
    (root / "source").mkdir(parents=True)
    shutil.copy(course.COURSE_ROOT / course.CONFIG_FILE, root / course.CONFIG_FILE)
    shutil.copytree(course.COURSE_ROOT / "source" / ASSIGNMENT, root / "source" / ASSIGNMENT)
    course.nbgrader(root, "generate_assignment", ASSIGNMENT, "--force")
    return root


def make_trivial_course(root: Path) -> Path:
    """An nbgrader course with default preprocessors (Execute) and a one-cell assignment: one autograder test."""
    (root / "source" / TRIVIAL_ASSIGNMENT).mkdir(parents=True)
    (root / "nbgrader_config.py").write_text('c = get_config()\nc.CourseDirectory.course_id = "trivial"\n')
    test_cell = nbformat.v4.new_code_cell(
        "assert 1 + 1 == 2",
        metadata={
            "nbgrader": {
                "grade": True,
                "grade_id": "test_one",
                "locked": True,
                "points": 1,
                "schema_version": 3,
                "solution": False,
                "task": False,
            }
        },
    )
    notebook = nbformat.v4.new_notebook(cells=[test_cell])
    notebook.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nbformat.write(notebook, root / "source" / TRIVIAL_ASSIGNMENT / "one.ipynb")
    course.nbgrader(root, "generate_assignment", TRIVIAL_ASSIGNMENT, "--force")
    return root


def nbgrader_autograde(course_root: Path, assignment: str, student: str) -> float:
    """Wall time [s] of ``nbgrader autograde <assignment> --student=<student> --force`` (whole command)."""
    elapsed, _ = timed(course.nbgrader, course_root, "autograde", assignment, f"--student={student}", "--force")
    return elapsed


# -- section 1: one submission -------------------------------------------------


def grade_with_cli(path: Path) -> dict:
    """``forcelab grade PATH --json`` as a subprocess: wall time [s] and the total it printed."""
    command = [str(VENV_BIN / "forcelab"), "grade", str(path), "--json"]
    elapsed, completed = timed(subprocess.run, command, capture_output=True, text=True, check=True)
    return {"seconds": elapsed, "total": json.loads(completed.stdout)["total"]}


def cli_startup(repeat: int = 2) -> float:
    """[s] ``forcelab grade --help``: the command's start-up (Python, imports, argparse), median."""
    command = [str(VENV_BIN / "forcelab"), "grade", "--help"]
    return median_seconds(lambda: subprocess.run(command, check=True, capture_output=True), repeat)


def import_seconds(statement: str, repeat: int = 2) -> float:
    """[s] ``statement`` (imports) timed inside a fresh Python (interpreter start excluded), median."""
    code = f"import time; t = time.perf_counter(); {statement}; print(time.perf_counter() - t)"
    runs = [float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout)
            for _ in range(repeat)]  # fmt: skip
    return statistics.median(runs)


def grade_in_process(loaded: submission.Submission, isolated: bool, criteria: list[str] | None = None) -> dict:
    """``grade.grade()`` here: total wall [s], per criterion wall (sandbox start to close) and runner seconds."""
    marks: dict[str, float] = {}
    walls: dict[str, float] = {}

    def progress(event, value):
        if event == "start":
            marks[value] = time.perf_counter()
        else:
            walls[value.name] = time.perf_counter() - marks[value.name]

    elapsed, result = timed(grade.grade, loaded, isolated=isolated, progress=progress, criteria=criteria)
    return {
        "seconds": elapsed,
        "total": result.total,
        "criteria": walls,
        "runner": {name: value.seconds for name, value in result.criteria.items()},
        "result": result,
    }


def feedback_plot_seconds(result) -> float:
    """[s] rendering the feedback plots of a graded submission (done once per submission, in the record)."""
    from grader import feedback

    return timed(lambda: {name: feedback.criterion_plots(value) for name, value in result.criteria.items()})[0]


def nbgrader_one_submission(work: Path, notebooks: Path) -> dict:
    """lab07 through nbgrader autograde with the record cache empty, then again with it warm."""
    root = make_lab_course(work / "lab_course")
    submit(root, "reference", ASSIGNMENT, notebooks)
    cache = records_dir(root, ASSIGNMENT)
    shutil.rmtree(cache, ignore_errors=True)  # empty: the physics runs inside nbgrader
    cold = nbgrader_autograde(root, ASSIGNMENT, "reference")
    record = records.load(cache, "reference")
    warm = nbgrader_autograde(root, ASSIGNMENT, "reference")  # the record is reused: nbgrader's own cost
    return {
        "cold": cold,
        "warm": warm,
        "record_total_seconds": record["seconds_total"],
        "record_criteria_seconds": record["seconds"],
        "total": record["grade"]["total"],
    }


def nbgrader_trivial(work: Path, repeat: int = 3) -> dict:
    """The baseline: nbgrader autograde of a one-cell assignment, executed by nbgrader's Execute (median)."""
    root = make_trivial_course(work / "trivial_course")
    submit(root, "student", TRIVIAL_ASSIGNMENT, root / "release" / TRIVIAL_ASSIGNMENT)
    times = [nbgrader_autograde(root, TRIVIAL_ASSIGNMENT, "student") for _ in range(repeat)]
    return {"seconds": statistics.median(times), "all": times}


def checkout_of(commit: str, folder: Path) -> Path:
    """The repository's files at ``commit`` (``git archive``) in ``folder``: the code to compare with."""
    folder.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def cpu_per_check_of(checkout: Path, notebooks: Path) -> dict:
    """:func:`cpu_per_check` of ``notebooks`` graded by ``checkout``'s code (both processes), in a fresh Python."""
    command = [sys.executable, str(Path(__file__).with_name("cpu_per_check.py")), str(checkout), str(notebooks)]
    completed = subprocess.run(command, check=True, capture_output=True, text=True, cwd=checkout)
    return json.loads(completed.stdout.strip().splitlines()[-1])


def paired_cpu_per_check(checkout: Path, notebooks: Path, repeat: int) -> tuple[dict, dict]:
    """(before, after): the median CPU per check, ``checkout``'s and this one's, runs taken in turn ``repeat`` times."""
    runs: dict[str, list[dict]] = {"before": [], "after": []}
    for _ in range(repeat):
        runs["before"].append(cpu_per_check_of(checkout, notebooks))
        runs["after"].append(cpu_per_check_of(ROOT, notebooks))

    def median(samples: list[dict]) -> dict:
        return {
            name: {
                check: tuple(statistics.median(sample[name][check][i] for sample in samples) for i in (0, 1))
                for check in samples[0][name]
            }
            for name in samples[0]
        }

    return median(runs["before"]), median(runs["after"])


def print_cpu_before_after(before: dict, after: dict, commit: str, repeat: int) -> None:
    """Per criterion and check: grader + student CPU before (``commit``) and after (this checkout), and the ratio."""
    print(f"  CPU per criterion and check (isolated, grader + student), median of {repeat} runs of each, in turn")
    print(f"  {'':<64}{'before':>9}{'after':>9}{'after/before':>14}")
    print(f"  {'':<64}{commit[:8]:>9}{'this':>9}")

    def row(label, old, new):
        print(f"  {label:<64}{old:>8.2f}s{new:>8.2f}s{ratio(new, old):>13.2f}x")

    for name in after:
        old_checks, new_checks = before.get(name, {}), after[name]
        row(name, sum(map(sum, old_checks.values())), sum(map(sum, new_checks.values())))
        for check, spent in new_checks.items():
            if check in old_checks:
                row(f"  {check[:60]}", sum(old_checks[check]), sum(spent))
    old_total = sum(sum(v) for checks in before.values() for v in checks.values())
    new_total = sum(sum(v) for checks in after.values() for v in checks.values())
    row("whole submission", old_total, new_total)


def print_cpu_per_check(spent: dict) -> None:
    print(f"  {'CPU per criterion and check (isolated)':<64}{'grader':>9}{'student':>9}{'total':>9}")
    for name, checks in spent.items():
        own = sum(value[0] for value in checks.values())
        student = sum(value[1] for value in checks.values())
        print(f"  {name:<64}{own:>8.2f}s{student:>8.2f}s{own + student:>8.2f}s")
        for check, (own, student) in checks.items():
            print(f"    {check[:62]:<62}{own:>8.2f}s{student:>8.2f}s{own + student:>8.2f}s")
    total = sum(v[0] + v[1] for checks in spent.values() for v in checks.values())
    print(f"  {'whole submission':<64}{'':>18}{total:>8.2f}s")


def section_one(work: Path, notebooks: Path, figures: dict, baseline: str | None = None, repeat: int = 3) -> None:
    print_section("1. One submission (the reference solution, 6 notebooks)")
    loaded = submission.load(notebooks)
    cli = grade_with_cli(notebooks)
    startup = cli_startup()
    grading_imports = import_seconds("import grader.grade, grader.report, grader.submission")
    lark_grammars = import_seconds("import rfc3987_syntax")
    isolated = grade_in_process(loaded, isolated=True)
    plots = feedback_plot_seconds(isolated["result"])
    nbg = nbgrader_one_submission(work, notebooks)
    trivial = nbgrader_trivial(work)
    spent = cpu_per_check(loaded)
    figures.update(one_isolated=isolated, nbgrader=nbg, trivial=trivial)

    names = list(CRITERIA)
    head = f"  {'criterion':<18}{'(b) grade.grade()':>20}{'(b) checks only':>17}{'(c) inside nbgrader':>21}"
    print(head)
    print(f"  {'':<18}{'wall, s':>20}{'runner, s':>17}{'record, s':>21}")
    for name in names:
        print(
            f"  {name:<18}{isolated['criteria'][name]:>20.2f}{isolated['runner'][name]:>17.2f}"
            f"{nbg['record_criteria_seconds'][name]:>21.2f}"
        )
    print(
        f"  {'total':<18}{isolated['seconds']:>20.2f}{sum(isolated['runner'].values()):>17.2f}"
        f"{nbg['record_total_seconds']:>21.2f}   (record total includes the feedback plots)"
    )
    print("  ((a) forcelab grade --json prints no per-criterion times: its whole-command time is below)\n")
    print_cpu_per_check(spent)
    if baseline:
        print()
        before, after = paired_cpu_per_check(checkout_of(baseline, work / "baseline"), notebooks, repeat)
        print_cpu_before_after(before, after, baseline, repeat)
        old_total = sum(sum(v) for checks in before.values() for v in checks.values())
        new_total = sum(sum(v) for checks in after.values() for v in checks.values())
        change = f"{old_total:.2f} -> {new_total:.2f} s, {ratio(new_total, old_total):.2f} x"
        figures["targets"].append((f"1. CPU per submission, this checkout against {baseline[:8]}", change, "", None))
    print()
    rows = [
        ("(a) forcelab grade --json, whole command", seconds(cli["seconds"]), f"score {cli['total']:g}/100"),
        ("    its start-up: forcelab grade --help", seconds(startup), "Python + cli.main's imports + argparse"),
        (
            "    imports grading needs (grader.grade, report, submission)",
            seconds(grading_imports),
            "cli.main also imports grader.course -> nbgrader, nbformat",
        ),
        (
            "    import rfc3987_syntax (jsonschema -> nbformat -> nbgrader)",
            seconds(lark_grammars),
            "lark grammars built at import, in every nbgrader process",
        ),
        (
            "(b) grade.grade(isolated=True), in process",
            seconds(isolated["seconds"]),
            f"score {isolated['total']:g}/100",
        ),
        ("    feedback plots of that grade (matplotlib)", seconds(plots), "rendered once per record"),
        ("(c) nbgrader autograde lab07, record cache empty", seconds(nbg["cold"]), f"score {nbg['total']:g}/100"),
        ("    of which the plugin's grade record", seconds(nbg["record_total_seconds"]), "grade + plots"),
        ("    nbgrader autograde lab07, record cached", seconds(nbg["warm"]), "nbgrader's own cost, 6 notebooks"),
        (
            "    baseline: nbgrader autograde, 1-cell notebook",
            seconds(trivial["seconds"]),
            "Execute preprocessor; median of " + ", ".join(f"{t:.2f}" for t in trivial["all"]) + " s",
        ),
        ("    ratio lab07 (cache empty) / 1-cell baseline", f"{ratio(nbg['cold'], trivial['seconds']):.1f} x", ""),
        ("    ratio lab07 (cached) / 1-cell baseline", f"{ratio(nbg['warm'], trivial['seconds']):.1f} x", ""),
    ]
    print_rows(rows)
    passed = nbg["cold"] < TARGET_NBGRADER_SECONDS
    figures["targets"].append(
        (
            "1. one full submission through nbgrader autograde",
            f"{nbg['cold']:.1f} s",
            f"< {TARGET_NBGRADER_SECONDS:g} s",
            passed,
        )
    )
    print(
        f"  target: < {TARGET_NBGRADER_SECONDS:g} s through nbgrader on 2 cores: {nbg['cold']:.1f} s  {verdict(passed)}"
    )


# -- section 2: class throughput -----------------------------------------------


def make_class(work: Path, notebooks: Path, size: int) -> tuple[Path, list[str]]:
    root = make_lab_course(work / "class_course")
    students = [f"student{index:02d}" for index in range(1, size + 1)]
    for student in students:
        submit(root, student, ASSIGNMENT, notebooks, tag=student)
    hashes = {records.submission_hash(root / "submitted" / s / ASSIGNMENT) for s in students}
    if len(hashes) != size:
        raise RuntimeError("class submissions do not all differ")
    return root, students


def autograde_class(
    root: Path, jobs: int, students: list[str], full: bool, log_file: Path, scheduler: str | None = None
) -> dict:
    """``course.autograde`` timed; its phases (physics, gradebook, feedback, export) as it reports them."""
    with stderr_to(log_file):
        started = time.perf_counter()
        result = course.autograde(
            root,
            ASSIGNMENT,
            jobs=jobs,
            students=students,
            feedback=full,
            export_grades=full,
            log=lambda _: None,
            scheduler=scheduler,
        )
        ended = time.perf_counter()
    totals = [row["total"] for row in course.class_table(root, ASSIGNMENT) if row["student"] in students]
    return {
        "seconds": ended - started,
        "phases": result["seconds"],
        "beside": result.get("beside_physics") or {},
        "graded": len(result["graded"]),
        "failed": result["failed"],
        "summary": course.summary_line(result),
        "all_full_marks": all(total == 100.0 for total in totals),
    }


def regrade_records(root: Path, students: list[str], jobs: int, log_file: Path, scheduler: str | None = None) -> dict:
    """The physics phase alone for ``students``: their records deleted, the gradebook current."""
    for student in students:
        records.record_path(records_dir(root, ASSIGNMENT), student).unlink(missing_ok=True)
    return autograde_class(root, jobs, students, False, log_file, scheduler)


def nbgrader_command_line_phases(root: Path, students: list[str]) -> dict:
    """The nbgrader phases as ``forcelab autograde`` ran them before: a process per student, then one for feedback.

    On the graded course (the records are current: no physics), ``students``
    are autograded into the gradebook again by ``nbgrader autograde``, one
    command each, then ``nbgrader generate_feedback`` and ``nbgrader export``.
    """
    gradebook = timed(lambda: [nbgrader_autograde(root, ASSIGNMENT, s) for s in students])[0]
    prefix = os.path.commonprefix(students)
    pattern = prefix + "[" + "".join(sorted({s[len(prefix)] for s in students if len(s) > len(prefix)})) + "]*"
    if len(students) == 1:
        pattern = students[0]
    feedback = timed(course.nbgrader, root, "generate_feedback", ASSIGNMENT, f"--student={pattern}", "--force")[0]
    export = timed(course.nbgrader, root, "export")[0]
    return {"gradebook": gradebook, "feedback": feedback, "export": export, "students": len(students)}


def nbgrader_api_phases(root: Path, students: list[str], jobs: int) -> dict:
    """The same through nbgrader's API in long-lived processes (:mod:`grader.nbgrader_phases`)."""
    from grader import gradebook, nbgrader_phases
    from grader.exports import export_csv

    def gradebook_phase():
        runner = nbgrader_phases.InProcess(root)
        for student in students:
            gradebook.autograde_student(root, ASSIGNMENT, student, runner=runner)
        return runner

    seconds_gradebook, runner = timed(gradebook_phase)
    feedback = timed(nbgrader_phases.generate_feedback, root, ASSIGNMENT, students, jobs, course.GRADEBOOK_WAIT)[0]
    export = timed(export_csv, root, runner=runner)[0]
    return {"gradebook": seconds_gradebook, "feedback": feedback, "export": export, "students": len(students)}


@contextlib.contextmanager
def nbgraders_own_ways(runner):
    """``runner`` (an ``InProcess``) as nbgrader's API ran the phases before ForceLab's cuts, for the block.

    nbgrader's ``CheckCellMetadata`` (the JSON schema checked for every cell),
    a new SQLAlchemy engine for every gradebook, and nbconvert's own
    ``HTMLExporter`` for the feedback (the same offline math).
    """
    import nbgrader.api
    import sqlalchemy
    from nbconvert.exporters import HTMLExporter
    from nbgrader.preprocessors import CheckCellMetadata

    from grader import feedback_html
    from grader.nbgrader_plugin import CheckCellMetadataCompiled

    class NbconvertsOwn(HTMLExporter):
        def from_notebook_node(self, nb, resources=None, **kw):
            output, resources = super().from_notebook_node(nb, resources=resources, **kw)
            return feedback_html.offline_math(output), resources

    config = runner.config
    saved = (
        list(config.Autograde.sanitize_preprocessors),
        list(config.Autograde.autograde_preprocessors),
        config.GenerateFeedback.exporter_class,
        nbgrader.api.create_engine,
    )

    def own(preprocessors):
        return [CheckCellMetadata if p is CheckCellMetadataCompiled else p for p in preprocessors]

    config.Autograde.sanitize_preprocessors = own(saved[0])
    config.Autograde.autograde_preprocessors = own(saved[1])
    config.GenerateFeedback.exporter_class = NbconvertsOwn
    nbgrader.api.create_engine = sqlalchemy.create_engine
    try:
        yield
    finally:
        config.Autograde.sanitize_preprocessors, config.Autograde.autograde_preprocessors = saved[0], saved[1]
        config.GenerateFeedback.exporter_class, nbgrader.api.create_engine = saved[2], saved[3]


def nbgrader_api_cpu_per_student(root: Path, students: list[str]) -> dict:
    """CPU [s] a student of the gradebook and feedback phases in this process, nbgrader's own ways and ours.

    Paired: each student but the first (whose turn loads what the process
    keeps) goes through ours, then nbgrader's own ways; medians. Ours first,
    so that its remembered cells are other students' only, as in a run. The
    results are the same either way (tests/test_nbgrader.py).
    """
    from grader import gradebook, nbgrader_phases

    runner = nbgrader_phases.InProcess(root)
    spent = {way: {"gradebook": [], "feedback": []} for way in ("before", "after")}

    def cpu(function, *args, **kwargs) -> float:
        started = time.process_time()
        function(*args, **kwargs)
        return time.process_time() - started

    def both(student, way):
        spent[way]["gradebook"].append(cpu(gradebook.autograde_student, root, ASSIGNMENT, student, runner=runner))
        completed = []
        arguments = ("generate_feedback", ASSIGNMENT, f"--student={student}", "--force")
        spent[way]["feedback"].append(cpu(lambda: completed.append(runner.run(*arguments))))
        if completed[0].returncode != 0:
            raise RuntimeError(f"generate_feedback failed: {completed[0].stderr[-2000:]}")

    for index, student in enumerate(students):
        both(student, "after")
        with nbgraders_own_ways(runner):
            both(student, "before")
        if index == 0 and len(students) > 1:  # the first student's turn loaded the process: not counted
            spent = {way: {"gradebook": [], "feedback": []} for way in ("before", "after")}
    return {way: {phase: statistics.median(times) for phase, times in phases.items()} for way, phases in spent.items()}


def dask_scaling(work: Path, root: Path, students: list[str], log_file: Path) -> dict:
    """The physics of ``students`` on a real local Dask cluster with one worker, then with two."""
    from grader import cluster

    with cluster.LocalCluster(work / "dask", workers=1) as local_cluster:
        local_cluster.wait_for_workers(1)
        one = regrade_records(root, students, 1, log_file, local_cluster.address)
        local_cluster.add_worker()
        local_cluster.wait_for_workers(2)
        two = regrade_records(root, students, 2, log_file, local_cluster.address)
    return {"one": one, "two": two}


def section_two(work: Path, notebooks: Path, size: int, subset_size: int, figures: dict, dask: bool) -> None:
    print_section(f"2. Class throughput: {size} submissions through grader.course.autograde")
    root, students = make_class(work, notebooks, size)
    log_file = work / "autograde-stderr.log"
    two = autograde_class(root, 2, students, True, log_file)
    # nbgrader's phases, before (a process per student) and after (the API), on the same records
    subset = students[:subset_size]
    before = nbgrader_command_line_phases(root, subset)  # nbgrader's phases: a command per student...
    after = nbgrader_api_phases(root, subset, 2)  # ...and its API, on the same records
    cpu_per_student = nbgrader_api_cpu_per_student(root, subset)  # the API: nbgrader's own ways and ForceLab's
    # jobs=1 against jobs=2 on the same submissions, back to back (the load of the shared machine drifts)
    one = regrade_records(root, subset, 1, log_file)
    two_again = regrade_records(root, subset, 2, log_file)
    scaling = dask_scaling(work, root, subset, log_file) if dask else None
    figures.update(class_two=two, class_one=one)

    def per_minute(count, elapsed):
        return f"{60.0 * count / elapsed:.2f} submissions/min" if elapsed > 0 else "n/a"

    p2, p1, p2_again = two["phases"], one["phases"], two_again["phases"]
    beside = two["beside"]
    rate_1 = ratio(one["graded"], p1["physics"])
    rate_2 = ratio(two_again["graded"], p2_again["physics"])
    nbgrader_phases = p2["gradebook"] + p2["feedback"] + p2["export"]
    projected_1 = size / rate_1 + nbgrader_phases
    rows = [
        ("jobs=2, whole autograde (physics, gradebook, feedback, export)", seconds(two["seconds"]),
         per_minute(size, two["seconds"])),
        ("        physics phase (2 local workers)", seconds(p2["physics"]), per_minute(two["graded"], p2["physics"])),
        ("        gradebook phase after the physics (nbgrader's API in this process)", seconds(p2["gradebook"]),
         f"{ratio(p2['gradebook'], size):.2f} s per student"),
        ("        generate_feedback after the physics (this process, or 2 if many)", seconds(p2["feedback"]),
         f"{ratio(p2['feedback'], size):.2f} s per student"),
        (f"        beside the physics, this process: gradebook + feedback of {beside.get('students', 0)}",
         seconds(beside.get("gradebook", 0.0) + beside.get("feedback", 0.0)),
         f"gradebook {beside.get('gradebook', 0.0):.1f} s + feedback {beside.get('feedback', 0.0):.1f} s, "
         "inside the physics phase"),
        ("        export", seconds(p2["export"]), ""),
        (f"physics phase only, {one['graded']} submissions, jobs=1", seconds(p1["physics"]),
         per_minute(one["graded"], p1["physics"])),
        (f"physics phase only, the same {two_again['graded']}, jobs=2", seconds(p2_again["physics"]),
         f"{per_minute(two_again['graded'], p2_again['physics'])}; right after jobs=1"),
        ("physics phase speed-up, jobs=2 / jobs=1", f"{ratio(rate_2, rate_1):.2f} x", "(2 cores, shared)"),
        (f"jobs=1, whole autograde of {size}, projected", seconds(projected_1),
         f"{per_minute(size, projected_1)} (physics at the jobs=1 rate + the nbgrader phases above)"),
    ]  # fmt: skip
    if scaling is not None:
        d1, d2 = scaling["one"], scaling["two"]
        dask_rate_1 = ratio(d1["graded"], d1["phases"]["physics"])
        dask_rate_2 = ratio(d2["graded"], d2["phases"]["physics"])
        rows += [
            (f"Dask, 1 worker: physics of the same {d1['graded']}", seconds(d1["phases"]["physics"]),
             per_minute(d1["graded"], d1["phases"]["physics"])),
            (f"Dask, 2 workers: physics of the same {d2['graded']}", seconds(d2["phases"]["physics"]),
             per_minute(d2["graded"], d2["phases"]["physics"])),
            ("Dask speed-up, 2 workers / 1", f"{ratio(dask_rate_2, dask_rate_1):.2f} x",
             f"(2 cores, shared); Dask vs local at 1: {ratio(dask_rate_1, rate_1):.2f} x"),
        ]  # fmt: skip
    for label, phases in (("BEFORE (a command each)", before), ("AFTER (nbgrader's API)", after)):
        each = ratio(phases["gradebook"] + phases["feedback"], phases["students"])
        rows.append(
            (f"nbgrader phases per student, {phases['students']} students, {label}", seconds(each),
             f"autograde {ratio(phases['gradebook'], phases['students']):.2f} s + feedback "
             f"{ratio(phases['feedback'], phases['students']):.2f} s; export {phases['export']:.2f} s")
        )  # fmt: skip
    for way, label in (("before", "nbgrader's own ways (before)"), ("after", "ForceLab's cuts (after)")):
        phases = cpu_per_student[way]
        rows.append(
            (f"nbgrader's API, CPU per student, {label}", seconds(phases["gradebook"] + phases["feedback"]),
             f"gradebook {phases['gradebook']:.2f} s + feedback {phases['feedback']:.2f} s (median, paired)")
        )  # fmt: skip
    print_rows(rows)
    print(f"  the summary line of the jobs=2 run: {two['summary']}")
    runs = [two, one, two_again] + ([scaling["one"], scaling["two"]] if scaling else [])
    problems = {student: why for run in runs for student, why in run["failed"].items()}
    full_marks = all(run["all_full_marks"] for run in runs)
    print(f"  every submission graded 100/100: {full_marks}; failures: {problems or 'none'}")
    throughput = 60.0 * size / two["seconds"]
    per_student_now = ratio(p2["gradebook"] + p2["feedback"], size)
    for phase in ("gradebook", "feedback"):
        figures["targets"].append(
            (
                f"2. {phase} per student after the physics (jobs=2)",
                f"{ratio(p2[phase], size):.2f} s",
                "",
                None,
            )
        )
    spent_in_all = p2["gradebook"] + p2["feedback"] + beside.get("gradebook", 0.0) + beside.get("feedback", 0.0)
    figures["targets"].append(
        (
            "2. gradebook + feedback per student, beside + after physics",
            f"{ratio(spent_in_all, size):.2f} s",
            "",
            None,
        )
    )
    figures["targets"].append(
        (
            "2. class throughput at jobs=2",
            f"{throughput:.2f}/min",
            f">= {TARGET_CLASS_PER_MINUTE:g}/min",
            throughput >= TARGET_CLASS_PER_MINUTE,
        )
    )
    figures["targets"].append(
        (
            "2. gradebook + feedback per student after the physics",
            f"{per_student_now:.2f} s",
            f"< {TARGET_NBGRADER_PHASES_PER_STUDENT:g} s",
            per_student_now < TARGET_NBGRADER_PHASES_PER_STUDENT,
        )
    )


# -- section 3: control steps per second ---------------------------------------


def load_student_harness(loaded: submission.Submission, workdir: Path) -> harness.Harness:
    """The harness in this process, with the submission's code loaded (as the student's process has it)."""
    student = harness.Harness(str(workdir), None)
    student.op_load({"modules": loaded.modules, "substitutes": {}})
    return student


def impedance_hold_drive(lab: experiments.Lab, steps: int) -> Callable:
    """The plain controller loop: ImpedanceController.compute_torques + mujoco.mj_step, holding home."""

    def drive(model, data):
        controller = lab.ImpedanceController(model, data, model.body(scene.EE_BODY).id)
        x_home, quat_home = tasks.home_pose(model, data)
        for _ in range(steps):
            data.ctrl[:] = controller.compute_torques(x_home, quat_home)
            mujoco.mj_step(model, data)  # looked up at call time: sim.recording's wrapper when recording

    return drive


def interleaved_times(runs: dict[str, Callable[[], object]], repeat: int) -> dict[str, list[float]]:
    """Wall times [s] of each callable, run in turn ``repeat`` times (a load change hits all of them alike)."""
    times: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(repeat):
        for name, run in runs.items():
            times[name].append(timed(run)[0])
    return times


def loop_seconds_per_step(loaded, student: harness.Harness, experiment: experiments.Hold, repeat: int = 5) -> tuple:
    """({measurement: median s/step}, {measurement: best s/step}, ctrl): one loop, bare and under each layer.

    bare: mujoco.mj_step alone (10x the steps); plain: the Python loop on a fresh episode (sim.start included,
    as record_run includes it); record_run: the loop under sim.record_run; op_experiment: the harness's request
    handler (the student's process); check_isolated / check_in_process: a whole check run, Context.run
    (the student's run, the answer over the pipe, the grader's replay and measure); replay: sim.replay.
    """
    steps = int(round(experiment.duration / experiments.DT))
    episode = experiment.episode
    drive = impedance_hold_drive(student.lab(), steps)
    message = {"op": "experiment", "spec": experiment.spec()}
    ctrl = student.op_experiment(message)["ctrl"]
    bare_model, bare_data = scene.make_scene()

    def bare():
        step = mujoco.mj_step
        for _ in range(10 * steps):
            step(bare_model, bare_data)

    def plain():
        model, data = sim.start(episode)
        drive(model, data)

    modules = loaded.modules_for(grade.CRITERION_MODULES["impedance"])
    with Sandbox(modules, isolated=True) as isolated, Sandbox(modules, isolated=False) as direct:
        isolated.ensure_started()
        direct.ensure_started()
        times = interleaved_times(
            {
                "bare": bare,
                "plain": plain,
                "record_run": lambda: sim.record_run(episode, drive, steps),
                "op_experiment": lambda: student.op_experiment(message),
                "check_isolated": lambda: Context(isolated, "impedance").run(experiment),
                "check_in_process": lambda: Context(direct, "impedance").run(experiment),
                "replay": lambda: sim.replay(episode, ctrl),
            },
            repeat,
        )
    scale = {name: (10 if name == "bare" else 1) * steps for name in times}
    median = {name: statistics.median(values) / scale[name] for name, values in times.items()}
    best = {name: min(values) / scale[name] for name, values in times.items()}
    return median, best, ctrl


def recording_parts_seconds(ctrl: np.ndarray, calls: int = 2000) -> dict:
    """[s/call] the pieces the recording adds to each step: the safety rule and the ground-truth sample."""
    model, data = scene.make_scene()
    row = np.asarray(ctrl[0], dtype=float)
    recorder = sim.Recorder(model, data)

    def fault_rule():
        for _ in range(calls):
            sim.torque_fault(model, row, data.time)

    def sample():
        for _ in range(calls):
            recorder.sample(row)

    def actuator_names():
        for _ in range(calls):
            for joint in range(model.nu):
                _ = model.actuator(joint).name

    return {
        "torque_fault": median_seconds(fault_rule, 3) / calls,
        "of which model.actuator(j).name": median_seconds(actuator_names, 3) / calls,
        "Recorder.sample": median_seconds(sample, 3) / calls,
    }


def section_three(work: Path, loaded: submission.Submission, figures: dict) -> None:
    print_section("3. Control steps per second (reference ImpedanceController holding home, 2 ms steps)")
    experiment = experiments.Hold(duration=LOOP_SECONDS)
    student = load_student_harness(loaded, work / "harness")
    per, best, ctrl = loop_seconds_per_step(loaded, student, experiment)
    parts = recording_parts_seconds(ctrl)
    figures["loop"] = per
    plain = per["plain"]

    def versus_plain(name, extra=""):
        return f"{per_step(per[name])}  {ratio(per[name], plain):.2f} x (b){extra}"

    steps = int(round(LOOP_SECONDS / experiments.DT))
    print(f"  {steps} steps per run ({LOOP_SECONDS:g} s simulated), median of 5 runs taken in turn\n")
    rows = [
        ("(a) bare mujoco.mj_step", rate(1 / per["bare"]), per_step(per["bare"])),
        ("(b) plain Python loop: compute_torques + mj_step", rate(1 / plain), per_step(plain)),
        ("(c) sim.record_run (recording wrapper)", rate(1 / per["record_run"]), versus_plain("record_run")),
        ("(c) harness op_experiment (the student's process)", rate(1 / per["op_experiment"]),
         versus_plain("op_experiment")),
        ("(c) a whole check run, Context.run, isolated", rate(1 / per["check_isolated"]),
         versus_plain("check_isolated", "  (student run + pipe + replay + measure)")),
        ("(c) a whole check run, Context.run, in process", rate(1 / per["check_in_process"]),
         versus_plain("check_in_process")),
        ("(d) the grader's sim.replay", rate(1 / per["replay"]), versus_plain("replay")),
        ("controller alone, (b) - (a)", "", per_step(plain - per["bare"])),
        ("recording's cost, op_experiment - (b)", "", per_step(per["op_experiment"] - plain)),
    ]  # fmt: skip
    rows += [(f"  per step: {name}", "", per_step(value)) for name, value in parts.items()]
    print_rows(rows)
    overhead = ratio(per["op_experiment"], plain)
    end_to_end = ratio(per["check_isolated"], plain)
    print(
        f"  best of 5 instead of median: op_experiment / plain {ratio(best['op_experiment'], best['plain']):.2f} x, "
        f"record_run / plain {ratio(best['record_run'], best['plain']):.2f} x, "
        f"whole check run / plain {ratio(best['check_isolated'], best['plain']):.2f} x"
    )
    passed = overhead < TARGET_CHECK_OVERHEAD
    figures["targets"].append(
        ("3. checks' simulation overhead, op_experiment / plain loop", f"{overhead:.2f} x",
         f"< {TARGET_CHECK_OVERHEAD:g} x", passed)
    )  # fmt: skip
    figures["targets"].append(
        ("3. the same, whole check run (with replay, measure, pipe)", f"{end_to_end:.2f} x",
         f"< {TARGET_CHECK_OVERHEAD:g} x", end_to_end < TARGET_CHECK_OVERHEAD)
    )  # fmt: skip
    print(
        f"  target: checks' overhead < {TARGET_CHECK_OVERHEAD:g} x the plain loop: {overhead:.2f} x (op_experiment) "
        f"{verdict(passed)}; {end_to_end:.2f} x for a whole check run {verdict(end_to_end < TARGET_CHECK_OVERHEAD)}"
    )


# -- section 4: isolation overhead ---------------------------------------------


def sandbox_start_seconds(loaded, isolated: bool, repeat: int = 3) -> float:
    """[s] start a Sandbox, load the code, close it (what every criterion pays once)."""

    def start_and_close():
        with Sandbox(loaded.modules_for(grade.CRITERION_MODULES["analysis"]), isolated=isolated) as sandbox:
            sandbox.ensure_started()

    return median_seconds(start_and_close, repeat)


def submission_starts(loaded, repeat: int = 4) -> dict:
    """{"new", "forked"}: {"wall", "cpu"} [s], medians: a submission's student processes (one per criterion) started,
    loaded and closed, each a new interpreter (``python -m forcelab.runtime.harness``) or forked from one zygote
    (``sandbox.forked_student_processes``, its own start included), taken in turn. CPU: the processes' own
    (``RUSAGE_CHILDREN``, counted once they are waited for) and this one's."""
    from grader import sandbox

    def cpu() -> float:
        own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime

    def starts(forked: bool) -> tuple[float, float]:
        wall, spent = time.perf_counter(), cpu()
        with sandbox.forked_student_processes() if forked else contextlib.nullcontext():
            for loads in grade.CRITERION_MODULES.values():
                with Sandbox(loaded.modules_for(loads)) as started:
                    started.ensure_started()
        return time.perf_counter() - wall, cpu() - spent

    samples: dict[str, list] = {"new": [], "forked": []}
    for _ in range(repeat):
        for way in samples:
            samples[way].append(starts(way == "forked"))
    return {
        way: {"wall": statistics.median(s[0] for s in runs), "cpu": statistics.median(s[1] for s in runs)}
        for way, runs in samples.items()
    }


def round_trip_seconds(loaded, count: int = ROUND_TRIPS) -> dict:
    """{isolated flag: {query: {"median", "mean", "p90"} [s]}}: requests to two started sandboxes, taken in turn.

    Queries: a 1-item jacobian query (the harness allocates an MjData and runs mj_forward twice), and an empty
    one (nothing but the round trip: the message over the pipe and back, and the handler's dispatch).
    """
    model = scene.load_model()
    queries = {
        "jacobian": {
            "op": "jacobian",
            "items": [{"qpos": model.key(scene.HOME_KEY).qpos.tolist(), "body": scene.EE_BODY}],
        },
        "empty": {"op": "jacobian", "items": []},
    }
    modules = loaded.modules_for(grade.CRITERION_MODULES["jacobian"])
    times = {flag: {name: [] for name in queries} for flag in (True, False)}
    with Sandbox(modules, isolated=True) as isolated, Sandbox(modules, isolated=False) as direct:
        sandboxes = {True: isolated, False: direct}
        for sandbox in sandboxes.values():
            sandbox.request(queries["jacobian"], 30.0)  # starts it, and loads the model
        for _ in range(count):
            for name, message in queries.items():
                for flag, sandbox in sandboxes.items():
                    times[flag][name].append(timed(sandbox.request, message, 30.0)[0])
    return {
        flag: {
            name: {"median": float(np.median(v)), "mean": float(np.mean(v)), "p90": float(np.percentile(v, 90))}
            for name, v in by_query.items()
        }
        for flag, by_query in times.items()
    }


def lockstep_codec_seconds(calls: int = 1000) -> float:
    """[s] wire.encode + decode of one lockstep exchange: the ForceController call and its reply (JSON + base64)."""
    call = {
        "op": "ref_call", "target": "ForceController", "method": "compute_torques",
        "args": [np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(6), 0.002], "pending_ctrl": np.zeros((1, 7)),
    }  # fmt: skip
    reply = {"result": {"tau": np.zeros(7), "force_after": np.zeros(6)}}

    def codec():
        for _ in range(calls):
            wire.decode(wire.encode(call)[4:])
            wire.decode(wire.encode(reply)[4:])

    return median_seconds(codec, 3) / calls


def surface_following_seconds(loaded, remote: bool, isolated: bool) -> dict:
    """The surface_following criterion (3 circles), its ForceController the student's or the remote reference."""
    parts = ["ForceController"] if remote else []
    modules = loaded.modules_for(grade.CRITERION_MODULES["surface_following"])
    calls, handling = [0], [0.0]
    with Sandbox(modules, substitutes.for_parts(parts), None, isolated) as sandbox:
        sandbox.submission = loaded
        handle = sandbox.reference.handle

        def counted(call, *args):
            calls[0] += 1
            started = time.perf_counter()
            try:
                return handle(call, *args)
            finally:
                handling[0] += time.perf_counter() - started

        sandbox.reference.handle = counted
        elapsed, (result, _) = timed(
            run_criterion, "surface_following", CRITERIA["surface_following"],
            grade.checks_of("surface_following"), sandbox, [],
        )  # fmt: skip
    return {
        "seconds": elapsed,
        "score": result.score,
        "ref_calls": calls[0],
        "handle_seconds": handling[0],  # the grader's reference answering the calls (mirror steps included)
        "steps": sum(len(run.trace) for run in result.runs.values()),
    }


def grade_isolated_and_not(loaded: submission.Submission) -> dict:
    """{isolated flag: {"criteria": {name: wall s}, "seconds": total, "total": score}}, criterion by criterion.

    Each criterion is graded isolated and in process back to back (alternating which goes first), so that a
    change of load on the shared machine falls on both. For the reference every check passes, so grading one
    criterion alone is what grade.grade does for it inside a whole grading (no substitutes).
    """
    out = {flag: {"criteria": {}, "seconds": 0.0, "total": 0.0} for flag in (True, False)}
    for index, name in enumerate(CRITERIA):
        for flag in (True, False) if index % 2 == 0 else (False, True):
            graded = grade_in_process(loaded, flag, criteria=[name])
            out[flag]["criteria"][name] = graded["seconds"]
            out[flag]["seconds"] += graded["seconds"]
            out[flag]["total"] += graded["total"]
    return out


def section_four(loaded: submission.Submission, figures: dict) -> None:
    print_section("4. Isolation overhead (student code in its own process vs in this one)")
    graded = grade_isolated_and_not(loaded)
    isolated, direct = graded[True], graded[False]
    starts = {flag: sandbox_start_seconds(loaded, flag) for flag in (True, False)}
    per_submission = submission_starts(loaded)
    trips = round_trip_seconds(loaded)
    follow = {
        (remote, flag): surface_following_seconds(loaded, remote, flag)
        for remote, flag in ((False, True), (True, True), (True, False))
    }

    print("  grade.grade(criteria=[one]) per criterion, isolated and in process back to back")
    print(f"  {'criterion':<18}{'isolated, s':>13}{'in process, s':>15}{'ratio':>8}")
    for name in CRITERIA:
        a, b = isolated["criteria"][name], direct["criteria"][name]
        print(f"  {name:<18}{a:>13.2f}{b:>15.2f}{ratio(a, b):>7.2f}x")
    total_ratio = ratio(isolated["seconds"], direct["seconds"])
    print(f"  {'total':<18}{isolated['seconds']:>13.2f}{direct['seconds']:>15.2f}{total_ratio:>7.2f}x")
    print(f"  scores: isolated {isolated['total']:g}/100, in process {direct['total']:g}/100\n")

    plain, remote, remote_direct = follow[(False, True)], follow[(True, True)], follow[(True, False)]
    lockstep_trip = ratio(remote["seconds"] - remote_direct["seconds"], remote["ref_calls"])
    codec = lockstep_codec_seconds()

    def ms(value):
        return f"{value * 1e3:.3f} ms"

    def trip(flag, what):
        d = trips[flag][what]
        return ms(d["median"]), f"mean {ms(d['mean'])}, p90 {ms(d['p90'])} ({ROUND_TRIPS} requests, in turn)"

    boundary = {k: trips[True]["empty"][k] - trips[False]["empty"][k] for k in ("median", "mean")}
    rows = [
        ("sandbox start + load + close, isolated", seconds(starts[True]), "paid once per criterion, 5 per submission"),
        ("sandbox start + load + close, in process", seconds(starts[False]), ""),
        (f"a submission's {len(grade.CRITERION_MODULES)} student processes, each a new interpreter",
         seconds(per_submission["new"]["wall"]), f"CPU {per_submission['new']['cpu']:.2f} s (median, in turn)"),
        (f"the same {len(grade.CRITERION_MODULES)}, forked from one zygote (as grade.grade starts them)",
         seconds(per_submission["forked"]["wall"]),
         f"CPU {per_submission['forked']['cpu']:.2f} s, the zygote's start included: "
         f"{ratio(per_submission['new']['cpu'], per_submission['forked']['cpu']):.1f} x less"),
        ("round trip, 1-item jacobian query, isolated", *trip(True, "jacobian")),
        ("round trip, 1-item jacobian query, in process", *trip(False, "jacobian")),
        ("round trip, empty query, isolated", *trip(True, "empty")),
        ("round trip, empty query, in process", *trip(False, "empty")),
        ("process boundary per round trip (empty query)", ms(boundary["median"]),
         f"isolated - in process, medians (means: {ms(boundary['mean'])})"),
        ("surface following, student's ForceController, isolated", seconds(plain["seconds"]),
         f"{plain['score']:g}/20, {plain['steps']} steps, {plain['ref_calls']} reference calls"),
        ("surface following, remote reference ForceController, isolated", seconds(remote["seconds"]),
         f"{remote['score']:g}/20, {remote['ref_calls']} reference calls "
         f"({ratio(remote['ref_calls'], remote['steps']):.2f}/step), {remote['handle_seconds']:.2f} s answering them; "
         f"{ratio(remote['seconds'], plain['seconds']):.2f} x the student's own"),
        ("surface following, remote reference, in process", seconds(remote_direct["seconds"]),
         f"{remote_direct['score']:g}/20, {remote_direct['ref_calls']} reference calls, "
         f"{remote_direct['handle_seconds']:.2f} s answering them"),
        ("lockstep cost per reference call (process boundary)", f"{lockstep_trip * 1e6:.0f} µs",
         "(remote isolated - remote in process) / calls"),
        ("  of which JSON+base64 encode/decode of call and reply", f"{codec * 1e6:.0f} µs",
         "wire.encode/decode, both directions; the rest is the pipe and waking the other process"),
    ]  # fmt: skip
    print_rows(rows)
    for what, run in (("remote, isolated", remote), ("remote, in process", remote_direct), ("own", plain)):
        if run["score"] != CRITERIA["surface_following"]:
            print(f"  WARNING: surface following ({what}) scored {run['score']:g}, not full marks: times not valid")
    passed = total_ratio <= TARGET_ISOLATION
    figures["targets"].append(
        ("4. grade isolated / in process", f"{total_ratio:.2f} x", f"<= {TARGET_ISOLATION:g} x", passed)
    )
    print(f"  target: isolated <= {TARGET_ISOLATION:g} x in process: {total_ratio:.2f} x  {verdict(passed)}")


# -- optional: where the time of one in-process grading goes ------------------


PROFILED = (  # (label, file name, function): cumulative time of these in one grading
    ("student side: harness.op_experiment (the recorded runs)", "harness.py", "op_experiment"),
    ("  Experiment.drive: the student's loops (the wrapper inside)", "experiments.py", "drive"),
    ("  sim.recording's mj_step wrapper", "sim.py", "mj_step"),
    ("grader side: sim.replay", "sim.py", "replay"),
    ("sim.torque_fault (recording and replay)", "sim.py", "torque_fault"),
    ("sim.Recorder.sample (recording and replay)", "sim.py", "sample"),
    ("mujoco.mj_step itself", "~", "<built-in method mujoco._functions.mj_step>"),
    ("numpy cross (in the reference controllers)", "numeric.py", "cross"),
    ("numpy pinv (in the reference controllers)", "_linalg.py", "pinv"),
    ("Experiment.measure (all kinds)", "experiments.py", "measure"),
)


def profile_grade(loaded: submission.Submission, top: int = 15) -> None:
    print_section("Profile: grade.grade(isolated=False) under cProfile")
    profiler = cProfile.Profile()
    profiler.runcall(grade.grade, loaded, isolated=False)
    stats = pstats.Stats(profiler)
    total = stats.total_tt
    print(f"  {total:.2f} s under the profiler (it slows Python code more than C: shares are indicative)")
    for label, filename, function in PROFILED:
        cumulative = sum(
            entry[3]
            for (file, _, name), entry in stats.stats.items()
            if Path(file).name == filename and name == function
        )
        print(f"  {label:<66} {cumulative:6.2f} s {100 * cumulative / total:5.1f} %")
    print("  own time, top functions:")
    entries = sorted(stats.stats.items(), key=lambda item: item[1][2], reverse=True)[:top]
    for (filename, line, function), (_, calls, own, cumulative, _) in entries:
        where = f"{Path(filename).name}:{line} {function}"
        print(f"  {own:7.2f} s {100 * own / total:5.1f} %  cum {cumulative:6.2f} s  {calls:>8} calls  {where}")


# -- main ----------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--only", default="1,2,3,4", help="sections to run, e.g. 3,4")
    parser.add_argument("--class-size", type=int, default=CLASS_SIZE)
    parser.add_argument("--subset", type=int, default=JOBS_SUBSET, help="submissions regraded with jobs=1 and 2")
    parser.add_argument("--full", action="store_true", help="regrade the whole class with jobs=1 and 2")
    parser.add_argument("--no-dask", action="store_true", help="section 2 without the local Dask cluster")
    parser.add_argument("--profile", action="store_true", help="also profile one in-process grading")
    parser.add_argument("--keep", action="store_true", help="keep the temporary courses")
    parser.add_argument(
        "--baseline", metavar="COMMIT", help="section 1 also measures the CPU per check of COMMIT's code, paired"
    )
    parser.add_argument("--repeat", type=int, default=3, help="paired runs of each for --baseline (medians)")
    args = parser.parse_args(argv)
    sections = {int(part) for part in args.only.split(",") if part.strip()}

    started = time.perf_counter()
    print(f"ForceLab grading benchmark: MuJoCo {mujoco.__version__}, {os.cpu_count()} cores, load {os.getloadavg()}")
    work = Path(tempfile.mkdtemp(prefix="forcelab-bench-"))
    figures: dict = {"targets": []}
    try:
        notebooks = write_reference_submission(work / "reference_submission")
        loaded = submission.load(notebooks)
        if 1 in sections:
            section_one(work, notebooks, figures, args.baseline, args.repeat)
        if 2 in sections:
            subset = args.class_size if args.full else min(args.subset, args.class_size)
            section_two(work, notebooks, args.class_size, subset, figures, dask=not args.no_dask)
        if 3 in sections:
            section_three(work, loaded, figures)
        if 4 in sections:
            section_four(loaded, figures)
        if args.profile:
            profile_grade(loaded)
    finally:
        if args.keep:
            print(f"\n(temporary courses kept in {work})")
        else:
            shutil.rmtree(work, ignore_errors=True)

    print_section("Targets")
    for name, measured, target, passed in figures["targets"]:
        mark = "-" if passed is None else verdict(passed)
        print(f"  {name:<60} {measured:>28}  {target:>8}  {mark}")
    print(f"\nwhole benchmark: {time.perf_counter() - started:.0f} s; load average now {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
