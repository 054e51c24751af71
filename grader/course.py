"""The instructor's chores on an nbgrader course directory, by job (this module gathers their public names).

* :mod:`grader.coursedir`: the course directory, running nbgrader in it, its gradebook, its submissions;
* :mod:`grader.release`: :func:`release` the student version and ``solutions/``; :func:`drift` (CI fails on any);
* :mod:`grader.example_class`: :func:`student_notebooks`, :func:`make_example_class` and the main job's class;
* :mod:`grader.autograde`: :func:`autograde` a whole class - the physics in parallel into grade records
  (:mod:`grader.records`, which also has ``records_dir``), then nbgrader's phases - resumable, one run at a time;
* :mod:`grader.gradebook`: ``nbgrader autograde`` of one submission, and the repairs nbgrader needs;
* :mod:`grader.exports`: Gradescope ``results.json``, the class table, ``grades.csv`` read back.
"""

from __future__ import annotations

from forcelab import export  # noqa: F401 (course.export was reachable before the split)
from grader.autograde import Progress, autograde, course_lock, summary_line
from grader.coursedir import (
    GRADEBOOK_WAIT,
    CourseError,
    check_course,
    gradebook_url,
    nbgrader,
    open_gradebook,
    submitted_students,
)
from grader.example_class import make_example_class, student_notebooks
from grader.exports import class_table, export_csv, gradebook_scores, write_gradescope_results
from grader.gradebook_lock import GradebookLocked
from grader.layout import ASSIGNMENT, CONFIG_FILE, COURSE_ROOT, REPO_ROOT, SOLUTIONS
from grader.records import records_dir
from grader.release import drift, release

__all__ = [
    "ASSIGNMENT",
    "GRADEBOOK_WAIT",
    "GradebookLocked",
    "CONFIG_FILE",
    "COURSE_ROOT",
    "REPO_ROOT",
    "SOLUTIONS",
    "CourseError",
    "Progress",
    "autograde",
    "check_course",
    "class_table",
    "course_lock",
    "drift",
    "export_csv",
    "gradebook_url",
    "gradebook_scores",
    "make_example_class",
    "nbgrader",
    "open_gradebook",
    "records_dir",
    "release",
    "student_notebooks",
    "submitted_students",
    "summary_line",
    "write_gradescope_results",
]
