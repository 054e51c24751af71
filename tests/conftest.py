"""Shared fixtures: the repository's paths and the reference solutions as a :class:`forcelab.experiments.Lab`.

The reference solutions import each other by bare name (``from impedance_controller
import ...``), so using them needs ``solutions/`` on ``sys.path``. The fixtures below
put it there only while a test module that asks for them runs, and put ``sys.path``
and ``sys.modules`` back afterwards, so that no other test imports the reference
solutions by accident.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

import forcelab  # noqa: F401  (before any test module imports mujoco: picks the headless renderer, MUJOCO_GL=egl)
from forcelab.experiments import Lab
from forcelab.export import MODULES

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"


@pytest.fixture(scope="module")
def solutions_on_path():
    """``solutions/`` first on ``sys.path`` for one test module; the lab modules it imported are forgotten after."""
    saved_path = list(sys.path)
    saved_modules = {name: sys.modules.pop(name) for name in MODULES if name in sys.modules}
    sys.path.insert(0, str(SOLUTIONS))
    try:
        yield SOLUTIONS
    finally:
        sys.path[:] = saved_path
        for name in MODULES:
            sys.modules.pop(name, None)
        sys.modules.update(saved_modules)


@pytest.fixture(scope="module")
def reference_lab(solutions_on_path) -> Lab:
    """The reference solutions (``solutions/*.py``) as the lab's student code."""
    lab = Lab.from_modules()
    missing = [name for name, value in vars(lab).items() if value is None]
    assert not missing, f"solutions/ does not define {missing}"
    return lab


# nbgrader runs the `alembic` program of its environment: make this Python's bin directory visible.
os.environ["PATH"] = str(Path(sys.executable).parent) + os.pathsep + os.environ.get("PATH", "")


@pytest.fixture(scope="session")
def student_environments(tmp_path_factory):
    """``get(assignment)``: that assignment's student bundle of the committed release, installed alone in a
    fresh venv of its own (see tests/student_env.py); each is built once per test session, when first asked for.
    """
    from student_env import make_student_environment

    made = {}

    def get(assignment: str):
        if assignment not in made:
            where = tmp_path_factory.mktemp(f"student-machine-{assignment}")
            made[assignment] = make_student_environment(where, assignment=assignment)
        return made[assignment]

    return get


@pytest.fixture(scope="session")
def student_environment(student_environments):
    """The core lab's (lab07) student bundle, installed alone in a fresh venv."""
    from grader.layout import ASSIGNMENT

    return student_environments(ASSIGNMENT)
