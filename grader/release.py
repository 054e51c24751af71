"""Releasing the lab: the student version generated with nbgrader, ``solutions/`` from the instructor notebooks.

* :func:`release`: generate ``release/<assignment>`` (and, in this repository, ``solutions/``);
* :func:`drift`: what differs between the committed release / solutions and a fresh generation (CI fails on any).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from forcelab import export
from grader.coursedir import check_course, nbgrader
from grader.layout import ASSIGNMENT, CONFIG_FILE, COURSE_ROOT, SOLUTIONS


def release(course_root: Path = COURSE_ROOT, assignment: str = ASSIGNMENT, solutions: Path | None = None) -> Path:
    """Generate ``release/<assignment>`` from ``source/<assignment>`` with nbgrader; also ``solutions`` if given."""
    course_root = check_course(course_root)
    nbgrader(course_root, "generate_assignment", assignment, "--force")
    if solutions is not None:
        export.build_modules(course_root / "source" / assignment, solutions)
        shutil.rmtree(Path(solutions) / "__pycache__", ignore_errors=True)
    return course_root / "release" / assignment


def drift(
    course_root: Path = COURSE_ROOT, assignment: str = ASSIGNMENT, solutions: Path | None = SOLUTIONS
) -> list[str]:
    """What a fresh generation would change in the committed release (and solutions): one line per file."""
    course_root = check_course(course_root)
    problems = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        shutil.copy(course_root / CONFIG_FILE, scratch / CONFIG_FILE)
        shutil.copytree(course_root / "source" / assignment, scratch / "source" / assignment)
        nbgrader(scratch, "generate_assignment", assignment, "--force")
        fresh, committed = scratch / "release" / assignment, course_root / "release" / assignment
        names = {p.name for p in fresh.glob("*.ipynb")} | {p.name for p in committed.glob("*.ipynb")}
        for name in sorted(names):
            a, b = fresh / name, committed / name
            if not b.exists():
                problems.append(f"release/{assignment}/{name} is missing (run `forcelab release`)")
            elif not a.exists():
                problems.append(f"release/{assignment}/{name} has no source notebook")
            elif json.loads(a.read_text()) != json.loads(b.read_text()):
                problems.append(f"release/{assignment}/{name} differs from a fresh generation (run `forcelab release`)")
    if solutions is not None:
        for module, text in export.module_sources(course_root / "source" / assignment).items():
            path = Path(solutions) / f"{module}.py"
            if not path.exists() or path.read_text(encoding="utf-8") != text:
                problems.append(f"solutions/{module}.py differs from the instructor notebooks (run `forcelab release`)")
    return problems
