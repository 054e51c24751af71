"""nbgrader integration: an autograde preprocessor that writes the isolated grader's result into the test cells.

It takes the place of nbgrader's ``Execute`` in ``Autograde.autograde_preprocessors``
(see ``notebooks/nbgrader_config.py``): the student's notebook is never run in
a kernel on the grading machine. Instead the whole submission (all of the
student's notebooks, from nbgrader's ``submitted`` folder) is graded once by
the isolated grader, and each autograder cell (``grade_id`` ``autograder_<criterion>``)
gets that criterion's feedback and, as its last output, its score: the value
nbgrader's ``SaveAutoGrades`` records as partial credit. The score therefore
comes from the grader's process, never from anything the student's code printed.
"""

from __future__ import annotations

from pathlib import Path

from nbformat.v4 import new_output
from nbgrader.coursedir import CourseDirectory
from nbgrader.preprocessors import NbGraderPreprocessor
from nbgrader.utils import is_grade

from grader import feedback, records
from grader.rubric import CRITERIA

CELL_PREFIX = "autograder_"


def records_dir(course_root: str | Path, assignment: str) -> Path:
    return Path(course_root) / ".forcelab" / "records" / assignment


class GradeWithForceLab(NbGraderPreprocessor):
    """Fill each autograder cell with the isolated grader's score and feedback for its criterion."""

    def preprocess(self, nb, resources):
        coursedir = CourseDirectory(config=self.config)
        student = resources["nbgrader"]["student"]
        assignment = resources["nbgrader"]["assignment"]
        submitted = Path(coursedir.format_path(coursedir.submitted_directory, student, assignment))
        record = records.load_or_grade(records_dir(coursedir.root, assignment), student, submitted)
        criteria = record["grade"]["criteria"]
        for cell in nb.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id", "")
            if cell.cell_type != "code" or not is_grade(cell) or not grade_id.startswith(CELL_PREFIX):
                continue
            name = grade_id[len(CELL_PREFIX) :]
            if name not in CRITERIA or name not in criteria:
                continue
            result = criteria[name]
            points = float(cell.metadata["nbgrader"]["points"])
            score = max(0.0, min(points, float(result["score"]) * points / float(result["max"])))
            cell.execution_count = None
            cell.outputs = [
                new_output(
                    "display_data",
                    data={
                        "text/html": feedback.criterion_html(name, result, record.get("plots", {}).get(name)),
                        "text/plain": feedback.criterion_text(name, result),
                    },
                ),
                new_output("execute_result", data={"text/plain": repr(float(round(score, 3)))}, execution_count=None),
            ]
        return nb, resources
