"""Where things are in the repository. Importing it costs nothing (:mod:`grader.course` loads nbgrader)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
COURSE_ROOT = REPO_ROOT / "notebooks"  # the nbgrader course directory
SOLUTIONS = REPO_ROOT / "solutions"
ASSIGNMENT = "lab07"
CONFIG_FILE = "nbgrader_config.py"
