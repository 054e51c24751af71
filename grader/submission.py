"""What a student handed in: the lab's notebooks, one notebook, or the three code artifacts.

Reading a submission never runs it: notebooks are parsed as JSON, code cells
collected by their export markers (:mod:`forcelab.export`), the analysis
answers read with ``ast.literal_eval``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from forcelab import export, manifest
from grader import layout

MODULES = export.MODULES


def release_dir(assignment: str = manifest.DEFAULT) -> Path:
    """The student release of an assignment in the repository's course: the given code of each notebook."""
    return layout.COURSE_ROOT / "release" / assignment


RELEASE = release_dir()


@dataclasses.dataclass
class Submission:
    path: Path
    kind: str  # "notebooks" | "code"
    modules: dict[str, list[str]]  # module -> source of each of its cells, in order
    answers: dict | None = None
    answers_problem: str | None = None  # why ``answers`` is None
    problems: list[str] = dataclasses.field(default_factory=list)  # unreadable files and the like
    assignment: str = manifest.DEFAULT  # the manifest's assignment these files belong to
    core: Submission | None = None  # the student's core lab this one builds on (the manifest's ``builds_on``)

    def modules_for(self, names) -> dict[str, list[str]]:
        return {name: self.modules[name] for name in names if name in self.modules}


class SubmissionError(ValueError):
    """Nothing gradable at that path."""


def load(path: str | Path, assignment: str | None = None) -> Submission:
    """The submission at ``path``, as files of ``assignment`` (default: the manifest's guess from its files)."""
    path = Path(path)
    lab = manifest.get(assignment) if assignment else manifest.assignment_for(path)
    if path.is_file() and path.suffix == ".ipynb":
        return _from_notebooks(path, [path], lab)
    if path.is_dir():
        notebooks = [path / name for name in lab.notebook_files if (path / name).exists()]
        artifacts = {name: path / f"{name}.py" for name in lab.module_names if (path / f"{name}.py").exists()}
        analysis = {notebook.file for notebook in lab.notebooks_with_role(manifest.ANALYSIS)}
        code_notebooks = [p for p in notebooks if p.name not in analysis]
        if code_notebooks or (notebooks and not artifacts):
            # the notebooks are the submission; .py files beside them were built from them (maybe stale)
            return _from_notebooks(path, notebooks, lab)
        if artifacts:
            submission = _from_code(path, artifacts, lab)
            if notebooks:  # code from an editor, analysis in its notebook
                answers = _from_notebooks(path, notebooks, lab)
                submission.answers, submission.answers_problem = answers.answers, answers.answers_problem
                submission.problems.extend(answers.problems)
            return submission
        others = sorted(p.name for p in path.glob("*.ipynb"))
        if others:
            return _from_notebooks(path, [path / name for name in others], lab)
        raise SubmissionError(
            f"{path} holds none of the lab's notebooks ({', '.join(lab.notebook_files)}) "
            f"and none of its code files ({', '.join(m + '.py' for m in lab.module_names)})"
        )
    raise SubmissionError(f"{path} is neither a notebook nor a folder")


def with_core_lab(submission: Submission) -> Submission:
    """A submission of an assignment that builds on another (the extensions on the core lab), with that code added.

    The student's core lab is looked for in the submission's own folder (code files beside the extension
    modules, as in ``solutions/``), then beside it (``../lab07``, as nbgrader lays out a student's
    assignments). Its modules the submission does not carry itself are added to ``modules``; nothing is
    added when none is found (the grader then stands in for the core parts the extensions need).
    """
    builds_on = manifest.get(submission.assignment).builds_on
    if builds_on is None or submission.core is not None:
        return submission
    folder = submission.path if submission.path.is_dir() else submission.path.parent
    for candidate in (folder, folder.parent / builds_on):
        if not candidate.is_dir():
            continue
        try:
            core = load(candidate, builds_on)
        except SubmissionError:
            continue
        if core.modules:
            submission.core = core
            submission.modules = {
                **{m: c for m, c in core.modules.items() if m not in submission.modules},
                **submission.modules,
            }
            break
    return submission


def _from_notebooks(root: Path, notebooks: list[Path], lab: manifest.Assignment) -> Submission:
    submission = Submission(root, "notebooks", {}, assignment=lab.name)
    answers_seen = False
    cells_by_notebook: dict[str, dict[str, list[str]]] = {}  # notebook -> module -> the student's cells
    for path in notebooks:
        try:
            notebook = export.read_notebook(path)
        except export.NotebookError as error:
            submission.problems.append(str(error))
            continue
        cells_by_notebook[path.name] = {
            module: cells for module, cells in export.exported_code(notebook).items() if module in lab.module_names
        }
        if export.answers_cell(notebook) is not None:
            answers_seen = True
            try:
                submission.answers = export.read_answers(notebook)
                submission.answers_problem = None
            except export.AnswersError as error:
                submission.answers, submission.answers_problem = None, f"{path.name}: {error}"
    submission.modules = _merge_with_given_code(cells_by_notebook, [path.name for path in notebooks], lab)
    if not answers_seen and submission.answers_problem is None:
        analysis = [notebook.file for notebook in lab.notebooks_with_role(manifest.ANALYSIS)]
        unreadable = [p for p in submission.problems if any(p.startswith(f"{name} ") for name in analysis)]
        submission.answers_problem = unreadable[0] if unreadable else "the analysis answers were not submitted"
    return submission


def _merge_with_given_code(
    cells_by_notebook: dict[str, dict[str, list[str]]], submitted: list[str], lab: manifest.Assignment
):
    """Each module's cells in the lab's order; where a notebook was not submitted, its given code.

    A module is built from several notebooks (``impedance_controller`` from 01-03; its imports are in
    01's locked header cell), so ``02_jacobian.ipynb`` alone would not import. The locked export cells of
    the notebooks not submitted (imports and constants, the same for every student) are taken from the
    release; the student's own cells are never replaced, and a module the submitted notebooks do not
    touch stays missing. Notebooks with other names keep their order and get nothing added.
    """
    student_modules = {module for cells in cells_by_notebook.values() for module in cells}
    everything = set(lab.notebook_files)
    partial = set(submitted) <= everything and set(submitted) != everything
    order = list(lab.notebook_files) if partial else list(cells_by_notebook)
    modules: dict[str, list[str]] = {}
    for name in order:
        cells = cells_by_notebook[name] if name in cells_by_notebook else _given_cells(name, lab.name)
        for module in student_modules:
            if module in cells:
                modules.setdefault(module, []).extend(cells[module])
    return modules


def _given_cells(notebook_name: str, assignment: str) -> dict[str, list[str]]:
    """{module: [code]} of the locked (non-solution) export cells of one release notebook; {} without one."""
    try:
        notebook = export.read_notebook(release_dir(assignment) / notebook_name)
    except (export.NotebookError, OSError):
        return {}
    locked = [
        cell
        for cell in notebook["cells"]
        if cell.get("metadata", {}).get("nbgrader", {}).get("locked")
        and not cell.get("metadata", {}).get("nbgrader", {}).get("solution")
    ]
    return export.exported_code({**notebook, "cells": locked})


def _from_code(root: Path, artifacts: dict[str, Path], lab: manifest.Assignment) -> Submission:
    submission = Submission(
        root, "code", {}, answers_problem="not submitted (code files carry no analysis)", assignment=lab.name
    )
    for module, path in artifacts.items():
        try:
            submission.modules[module] = [path.read_text(encoding="utf-8", errors="replace")]
        except OSError as error:
            submission.problems.append(f"{path.name} could not be read: {error}")
    return submission
