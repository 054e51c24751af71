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

import traceback
from pathlib import Path

import jsonschema
from nbformat.v4 import new_output
from nbgrader.coursedir import CourseDirectory
from nbgrader.nbgraderformat import MetadataValidator, SchemaTooNewError, SchemaTooOldError, ValidationError
from nbgrader.nbgraderformat.common import BaseMetadataValidator
from nbgrader.preprocessors import CheckCellMetadata, DeduplicateIds, NbGraderPreprocessor, OverwriteCells
from nbgrader.utils import is_grade

from forcelab import manifest
from grader import feedback, records
from grader.records import records_dir  # lives with the records; importable from here too
from grader.rubric import PARTS, cells

CELL_PREFIX = manifest.AUTOGRADER_CELL_PREFIX


class GradeWithForceLab(NbGraderPreprocessor):
    """Fill each autograder cell with the isolated grader's score and feedback for its criterion."""

    def preprocess(self, nb, resources):
        coursedir = CourseDirectory(config=self.config)
        student = resources["nbgrader"]["student"]
        assignment = resources["nbgrader"]["assignment"]
        submitted = Path(coursedir.format_path(coursedir.submitted_directory, student, assignment))
        record = records.load_or_grade(records_dir(coursedir.root, assignment), student, submitted)
        known = manifest.get(assignment).criterion_names if assignment in manifest.ASSIGNMENTS else ()
        results = cells({k: v for k, v in record["grade"]["criteria"].items() if k in known})
        for cell in nb.cells:
            grade_id = cell.metadata.get("nbgrader", {}).get("grade_id", "")
            if cell.cell_type != "code" or not is_grade(cell) or grade_id not in results:
                continue
            name = grade_id[len(CELL_PREFIX) :]
            result = results[grade_id]
            plots_of = None if name in PARTS else name  # a part's cell shows no plots
            points = float(cell.metadata["nbgrader"]["points"])
            score = max(0.0, min(points, float(result["score"]) * points / float(result["max"])))
            cell.execution_count = None
            cell.outputs = [
                new_output(
                    "display_data",
                    data={
                        "text/html": feedback.criterion_html(name, result, record.get("plots", {}).get(plots_of)),
                        "text/plain": feedback.criterion_text(name, result),
                    },
                ),
                new_output("execute_result", data={"text/plain": repr(float(round(score, 3)))}, execution_count=None),
            ]
        return nb, resources


class RestoreDeletedCells(OverwriteCells):
    """nbgrader's ``OverwriteCells`` with ``add_missing_cells`` fixed for a grade cell below a read-only cell.

    nbgrader 0.9.6 puts a deleted grade cell back after the source cell just
    before it, and raises ``KeyError`` when that cell is neither a grade nor a
    solution cell (here: the locked markdown cell above every autograder cell),
    which fails the student's whole notebook. This puts it after the nearest
    earlier cell of the source that the submitted notebook still has (or first).
    """

    def preprocess(self, nb, resources):
        self._source_cell_names = None  # this notebook's, read from the gradebook once (not once per cell)
        return super().preprocess(nb, resources)

    def preprocess_cell(self, cell, resources, cell_index):
        """A cell whose grade_id is not this notebook's (pasted from another notebook) becomes an ordinary cell.

        nbgrader 0.9.6 drops only its ``grade_id`` and keeps the rest of its
        nbgrader metadata, and a later step fails the whole notebook on it.
        """
        grade_id = cell.metadata.get("nbgrader", {}).get("grade_id")
        if grade_id is not None:
            if self._source_cell_names is None:
                source = self.gradebook.find_notebook(self.notebook_id, self.assignment_id)
                self._source_cell_names = {source_cell.name for source_cell in source.source_cells}
            if grade_id not in self._source_cell_names:
                self.log.warning("Cell %r is not one of this notebook's: treated as an ordinary cell", grade_id)
                del cell.metadata["nbgrader"]
                return cell, resources
        return super().preprocess_cell(cell, resources, cell_index)

    def add_missing_grade_cells(self, nb, resources):
        source_notebook = self.gradebook.find_notebook(self.notebook_id, self.assignment_id)
        source_cells = list(source_notebook.source_cells)
        grade_cells = {cell.name: cell for cell in source_notebook.grade_cells}
        solution_ids = {cell.name for cell in source_notebook.solution_cells}
        for index, source_cell in enumerate(source_cells):
            if source_cell.name not in grade_cells:
                continue
            present = {
                cell.metadata["nbgrader"]["grade_id"]: position
                for position, cell in enumerate(nb.cells)
                if "grade_id" in cell.metadata.get("nbgrader", {})
            }
            if source_cell.name in present:
                continue
            self.log.warning(f"Missing grade cell {source_cell.name} encountered, adding to notebook")
            cell = self.missing_cell_transform(
                source_cell, grade_cells[source_cell.name].max_score, is_solution=source_cell.name in solution_ids
            )
            earlier = [present[c.name] for c in source_cells[:index] if c.name in present]
            nb.cells.insert(max(earlier) + 1 if earlier else 0, cell)
        return nb, resources


class DropDuplicateIds(DeduplicateIds):
    """nbgrader's ``DeduplicateIds``, but a pasted copy of an nbgrader cell loses its ``nbgrader`` metadata entirely.

    nbgrader 0.9.6 keeps the last cell of each ``grade_id`` and leaves
    ``"nbgrader": {}`` on the earlier copies, which ``CheckCellMetadata`` then
    rejects as an outdated schema: the whole notebook fails ("use an old version
    of the nbgrader metadata format", jupyter/nbgrader#1083). A student who
    copies a read-only cell in JupyterLab would lose the notebook's points.
    """

    def preprocess_cell(self, cell, resources, cell_index):
        cell, resources = super().preprocess_cell(cell, resources, cell_index)
        if cell.metadata.get("nbgrader", None) == {}:
            del cell.metadata["nbgrader"]
        return cell, resources


_COMPILED_SCHEMAS: dict = {}  # {nbgrader metadata schema version: its compiled jsonschema validator}


def _compiled_schema(schema_version: int, schema: dict):
    """nbgrader's cell-metadata JSON schema (of one version: one file), checked and compiled once per process.

    ``jsonschema.validate`` does both for every cell.
    """
    if schema_version not in _COMPILED_SCHEMAS:
        validator_class = jsonschema.validators.validator_for(schema)
        validator_class.check_schema(schema)
        _COMPILED_SCHEMAS[schema_version] = validator_class(schema)
    return _COMPILED_SCHEMAS[schema_version]


class _SchemaCompiledOnce(BaseMetadataValidator):
    """``BaseMetadataValidator.validate_cell`` with the compiled schema: the same checks, errors and messages."""

    def validate_cell(self, cell) -> None:
        if "nbgrader" not in cell.metadata:
            return
        schema = cell.metadata["nbgrader"].get("schema_version", 0)
        if schema < self.schema_version:
            raise SchemaTooOldError(
                f"Outdated schema version: {schema} (expected {self.schema_version})", schema, self.schema_version
            )
        if schema > self.schema_version:
            raise SchemaTooNewError(
                f"Schema version is too new: {schema} (expected {self.schema_version})", schema, self.schema_version
            )
        compiled = _compiled_schema(self.schema_version, self.schema)
        error = jsonschema.exceptions.best_match(compiled.iter_errors(cell.metadata["nbgrader"]))
        if error is not None:  # what jsonschema.validate raises
            raise error


class _MetadataValidatorCompiled(MetadataValidator, _SchemaCompiledOnce):
    """nbgrader's metadata validator (its version's checks) over :class:`_SchemaCompiledOnce`."""


class CheckCellMetadataCompiled(CheckCellMetadata):
    """nbgrader's ``CheckCellMetadata`` with its JSON schema compiled once per process, not checked for every cell.

    ``jsonschema.validate`` checks the schema itself against its meta-schema
    before each cell's metadata: a third of nbgrader's autograde time of a
    notebook. The cells are validated as before, with the same errors.
    """

    def preprocess(self, nb, resources):
        try:
            _MetadataValidatorCompiled().validate_nb(nb)
        except ValidationError:
            self.log.error(traceback.format_exc())
            message = "Notebook failed to validate; the nbgrader metadata may be corrupted."
            self.log.error(message)
            raise ValidationError(message)  # noqa: B904 - as nbgrader's CheckCellMetadata raises it
        return nb, resources
