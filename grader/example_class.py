"""The bundled example class of the main job, and submissions made from the instructor's code.

* :func:`student_notebooks`: what a student hands in: the release notebooks with
  the instructor's solution cells filled in, with a mistake patched in;
* :func:`release_through_exchange`: a fresh course whose instructor released an
  assignment into its own nbgrader exchange;
* :func:`make_example_class`: such a course whose students submitted through
  the exchange (fetch, submit, collect);
* :func:`build`: the main job's class of eight students, each with a realistic
  mistake (or none): :data:`grader.examples.MISTAKES` written into the release
  notebooks, as a student would have typed it; their analysis answers are the
  numbers their own code gives, as an honest student copies them (one student
  copied a friend's).
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

import nbformat

from forcelab import export
from grader import examples, lifetime
from grader.coursedir import nbgrader
from grader.layout import ASSIGNMENT, CONFIG_FILE, COURSE_ROOT


def student_notebooks(
    course_root: Path,
    assignment: str,
    patches: Iterable[tuple[str, str, str]] = (),
    answers: dict | None = None,
    blank: bool = False,
) -> dict[str, dict]:
    """What a student hands in: the release notebooks with every solution cell filled in.

    The filled cells are the instructor's solution cells (markers removed)
    with ``patches`` applied: (module, old text, new text), as in the bank.
    ``blank`` leaves the stubs in place (a student who did nothing).
    """
    source_dir = Path(course_root) / "source" / assignment
    release_dir = Path(course_root) / "release" / assignment
    sources = {p.name: nbformat.read(p, as_version=4) for p in sorted(source_dir.glob("*.ipynb"))}
    solutions = {}
    for notebook in sources.values():
        for cell in notebook.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
            if cell.metadata.get("nbgrader", {}).get("solution") and grade_id:
                solutions[grade_id] = cell
    remaining = list(patches)
    result = {}
    for name in sorted(p.name for p in release_dir.glob("*.ipynb")):
        notebook = nbformat.read(release_dir / name, as_version=4)
        for cell in notebook.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
            if blank or grade_id not in solutions:
                continue
            text = "\n".join(
                line for line in solutions[grade_id].source.splitlines() if line.strip() not in export.SOLUTION_MARKERS
            )
            module = export.export_target(cell)
            for patch in list(remaining):
                patch_module, old, new = patch
                if patch_module == module and old in text:
                    text = text.replace(old, new)
                    remaining.remove(patch)
            if answers is not None and export.answers_cell({"cells": [cell]}) is cell:
                text = "# forcelab: answers\nANSWERS = " + repr(answers)
            cell.source = text
        result[name] = notebook
    if remaining:
        raise ValueError(f"patches that match no solution cell: {remaining}")
    return result


# -- the example class ---------------------------------------------------------


EXCHANGE = "exchange"  # the example course's nbgrader exchange folder, inside the course root


def release_through_exchange(
    destination: Path, assignment: str = ASSIGNMENT, log: Callable[[str], None] = print
) -> Path:
    """A fresh course at ``destination`` whose instructor released ``assignment`` into its own nbgrader exchange.

    The course's ``nbgrader_config.py`` is the repository's with ``Exchange.root`` set to
    ``destination / EXCHANGE``; the release is ``nbgrader generate_assignment`` then
    ``nbgrader release_assignment``, as an instructor runs them. Returns the course root.
    """
    destination = Path(destination).resolve()
    if destination.exists():
        shutil.rmtree(destination)
    (destination / "source").mkdir(parents=True)
    shutil.copytree(COURSE_ROOT / "source" / assignment, destination / "source" / assignment)
    config = (COURSE_ROOT / CONFIG_FILE).read_text(encoding="utf-8")
    exchange = destination / EXCHANGE
    exchange.mkdir()
    config += (
        f"\n# the example class's exchange folder (nbgrader release/fetch/submit/collect)\n"
        f"c.Exchange.root = {str(exchange)!r}\nc.ExchangeCollect.check_owner = False\n"
    )
    (destination / CONFIG_FILE).write_text(config, encoding="utf-8")
    log(f"course {destination}: generating the release with nbgrader")
    nbgrader(destination, "generate_assignment", assignment, "--force")
    nbgrader(destination, "release_assignment", assignment, "--force")
    return destination


def make_example_class(
    destination: Path, students: dict[str, dict], assignment: str = ASSIGNMENT, log: Callable[[str], None] = print
) -> Path:
    """A fresh course at ``destination`` whose ``students`` submitted through nbgrader's exchange.

    ``students``: {student id: {"patches": [...], "answers": {...} | None, "blank": bool,
    "corrupt": [notebook names to truncate]}}.
    """
    destination = release_through_exchange(destination, assignment, log)
    homes = destination / "student_homes"
    for student, plan in students.items():
        home = homes / student
        home.mkdir(parents=True)
        shutil.copy(destination / CONFIG_FILE, home / CONFIG_FILE)  # the exchange location
        nbgrader(home, "fetch_assignment", assignment, "--course", "forcelab")
        work = home / assignment
        notebooks = student_notebooks(
            destination, assignment, plan.get("patches", ()), plan.get("answers"), plan.get("blank", False)
        )
        for name, notebook in notebooks.items():
            nbformat.write(notebook, work / name)
        for name in plan.get("corrupt", ()):
            text = (work / name).read_text(encoding="utf-8")
            (work / name).write_text(text[: len(text) // 2], encoding="utf-8")  # a save cut short
        nbgrader(home, "submit", assignment, "--course", "forcelab", f"--student={student}")
        log(f"  {student}: fetched, worked, submitted")
    nbgrader(destination, "collect", assignment, "--update")
    log(f"collected {len(students)} submissions into {destination / 'submitted'}")
    return destination


STUDENTS = {
    "ada_correct": None,  # the reference, analysis included
    "ben_q_null_zeros": "q_null_zeros",
    "chen_raw_sensor": "raw_sensor_reading",
    "dana_dead_integral": "integral_never_accumulates",
    "eli_jacobian_rows": "jacobian_rows_swapped",
    "fay_ignores_path": "surface_following_ignores_path",
    "gus_clip_forgotten": "torques_not_clipped",
    "hal_blank": "blank",
}
COPIED_ANSWERS = {"dana_dead_integral"}  # reported the reference's numbers instead of her own


def _answers(args):
    name, patches = args
    with tempfile.TemporaryDirectory() as scratch:
        folder = examples.patched_reference(patches, Path(scratch) / name)
        return name, examples.measure_answers(folder)


def build(destination: Path, log=print, jobs: int = 2) -> Path:
    plans, to_measure = {}, []
    for student, mistake in STUDENTS.items():
        if mistake == "blank":
            plans[student] = {"blank": True}
            continue
        patches = examples.MISTAKES[mistake] if mistake else ()
        plans[student] = {"patches": patches, "answers": None}
        if mistake and student not in COPIED_ANSWERS:
            to_measure.append((student, patches))
    log(f"measuring the analysis answers of {len(to_measure)} students with their own code")
    pool = lifetime.worker_pool(jobs)
    try:
        for student, answers in pool.map(_answers, to_measure):
            plans[student]["answers"] = answers
    except BaseException:
        lifetime.stop_pool(pool)
        raise
    pool.shutdown()
    return make_example_class(destination, plans, log=log)
