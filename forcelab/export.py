"""From notebooks to the lab's three code artifacts.

Students write their code in notebook cells. A cell whose first line is an
export marker, e.g. ::

    # forcelab: export to impedance_controller.py

belongs to that module (a cell may also carry the marker in its metadata,
``{"forcelab": {"export": "impedance_controller"}}``, which survives a student
deleting the comment). :func:`build_modules` gathers the marked cells of the
lab's notebooks, in notebook order, and writes ``impedance_controller.py``,
``force_controller.py`` and ``surface_following.py``. The same function makes
``solutions/`` from the instructor sources, lets a later notebook import the
student's own code from an earlier one, and gives the grader what it grades.
"""

from __future__ import annotations

import importlib
import importlib.util
import io
import json
import re
import sys
import tokenize
from pathlib import Path

from forcelab import manifest

# The lab's (``lab07``'s) student modules and notebooks, as the manifest declares them.
MODULES = manifest.LAB07.module_names
NOTEBOOKS = manifest.LAB07.notebook_files
# The extension assignment (lab07_extensions): its notebooks export their own modules and import the core ones.
EXTENSION_MODULES = manifest.LAB07_EXTENSIONS.module_names
EXTENSION_NOTEBOOKS = manifest.LAB07_EXTENSIONS.notebook_files
ASSIGNMENT_NOTEBOOKS = {assignment.name: assignment.notebook_files for assignment in manifest.ASSIGNMENTS.values()}
EXPORT_MARKER = re.compile(r"^\s*#\s*forcelab:\s*export to\s+([A-Za-z_][A-Za-z0-9_]*)\.py\s*$")
SOLUTION_MARKERS = ("### BEGIN SOLUTION", "### END SOLUTION")


class NotebookError(ValueError):
    """A notebook that cannot be read (not JSON, not a notebook)."""


def read_notebook(path: Path) -> dict:
    """The notebook at ``path`` as a plain dict; :class:`NotebookError` if it is not one."""
    try:
        notebook = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise NotebookError(f"{Path(path).name} is not a readable notebook: {error}") from error
    if not isinstance(notebook, dict) or not isinstance(notebook.get("cells"), list):
        raise NotebookError(f"{Path(path).name} is not a notebook (no list of cells)")
    for cell in notebook["cells"]:
        source = cell.get("source", "") if isinstance(cell, dict) else None
        if (
            not isinstance(cell, dict)
            or not isinstance(cell.get("metadata", {}), dict)
            or not (
                isinstance(source, str) or (isinstance(source, list) and all(isinstance(line, str) for line in source))
            )
        ):
            raise NotebookError(f"{Path(path).name} is not a notebook (a cell is not a cell)")
    return notebook


def cell_source(cell: dict) -> str:
    source = cell.get("source", "")
    return "".join(source) if isinstance(source, list) else str(source)


def export_target(cell: dict) -> str | None:
    """The module a code cell exports to, or None."""
    if cell.get("cell_type") != "code":
        return None
    lines = cell_source(cell).splitlines()
    if lines:
        match = EXPORT_MARKER.match(lines[0])
        if match:
            return match.group(1)
    target = (cell.get("metadata") or {}).get("forcelab", {}).get("export")
    return target if isinstance(target, str) else None


def _starts_statement(previous_lines: list[str]) -> bool:
    """Whether the line after ``previous_lines`` starts a new statement.

    It does not when it continues one: inside brackets, a string, or after a
    backslash (``    != b`` or ``    % value`` in formatted code are not magics).
    """
    text = "".join(line + "\n" for line in previous_lines)
    try:
        for _ in tokenize.generate_tokens(io.StringIO(text).readline):
            pass
    except tokenize.TokenError:  # EOF inside brackets, a string or a backslash continuation
        return False
    except SyntaxError:  # code that does not tokenize: treat the line as a statement of its own
        return True
    return True


def _is_magic(line: str, previous_lines: list[str]) -> bool:
    """An IPython magic (``%matplotlib``) or shell line (``!pip``), as IPython reads it."""
    stripped = line.strip()
    if not stripped.startswith(("%", "!")) or stripped.startswith("!="):
        return False
    return _starts_statement(previous_lines)


def exported_code(notebook: dict, strip_solution_markers: bool = True) -> dict[str, list[str]]:
    """{module: [cell code, ...]} for the export cells of one notebook.

    IPython magics (``%matplotlib``) and shell lines (``!pip``) are dropped; so
    are nbgrader's solution-region markers when ``strip_solution_markers``.
    """
    code: dict[str, list[str]] = {}
    for cell in notebook["cells"]:
        target = export_target(cell)
        if target is None:
            continue
        kept = []
        for line in cell_source(cell).splitlines():
            stripped = line.strip()
            if EXPORT_MARKER.match(line) or _is_magic(line, kept):
                continue
            if strip_solution_markers and stripped in SOLUTION_MARKERS:
                continue
            kept.append(line.rstrip())
        code.setdefault(target, []).append("\n".join(kept).strip("\n"))
    return code


def module_sources(notebook_dir: Path, strip_solution_markers: bool = True) -> dict[str, str]:
    """The text of each lab module built from the lab notebooks found in ``notebook_dir``.

    A module none of whose cells is found is left out. Notebooks that cannot
    be read raise :class:`NotebookError`.
    """
    notebook_dir = Path(notebook_dir)
    parts: dict[str, list[tuple[str, str]]] = {}
    for name in manifest.all_notebook_files():  # every assignment's, in order: a folder may hold several
        path = notebook_dir / name
        if not path.exists():
            continue
        for module, cells in exported_code(read_notebook(path), strip_solution_markers).items():
            parts.setdefault(module, []).extend((name, cell) for cell in cells)
    sources = {}
    for module, cells in parts.items():
        origin = ", ".join(dict.fromkeys(name for name, _ in cells))
        header = f'"""{module}.py: generated by forcelab from {origin}. Edit the notebooks, not this file."""\n'
        sources[module] = header + "\n\n\n".join(cell for _, cell in cells) + "\n"
    return sources


def build_modules(
    notebook_dir: Path, out_dir: Path | None = None, strip_solution_markers: bool = True
) -> dict[str, Path]:
    """Write the lab modules built from the notebooks in ``notebook_dir`` into ``out_dir`` (default: that folder)."""
    out_dir = Path(out_dir if out_dir is not None else notebook_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for module, text in module_sources(notebook_dir, strip_solution_markers).items():
        path = out_dir / f"{module}.py"
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
            # A .pyc is trusted when the source's size and mtime (whole seconds) match: an edit
            # within the same second that keeps the size would import the old code.
            Path(importlib.util.cache_from_source(str(path))).unlink(missing_ok=True)
        written[module] = path
    return written


def use_student_code(notebook_dir: str | Path = ".", quiet: bool = False) -> dict[str, Path]:
    """Build the lab modules from the *saved* notebooks next to this one and (re)import them.

    Call it at the top of a notebook that uses code from earlier notebooks.
    Save the earlier notebooks first: what is on disk is what is imported,
    and what the grader grades. A folder that holds none of the lab's notebooks
    raises :class:`forcelab.messages.LabFolderMissing` (one line: where to put it).
    """
    notebook_dir = Path(notebook_dir).resolve()
    if not any((notebook_dir / name).is_file() for name in manifest.all_notebook_files()):
        from forcelab.messages import lab_folder_missing

        raise lab_folder_missing(notebook_dir)  # e.g. the extensions' ../lab07, not unzipped beside them
    written = build_modules(notebook_dir)
    if str(notebook_dir) not in sys.path:
        sys.path.insert(0, str(notebook_dir))
    importlib.invalidate_caches()
    for module in manifest.all_module_names():  # in dependency order, so a reload sees its fresh imports
        if module in sys.modules and module in written:
            importlib.reload(sys.modules[module])
    if not quiet:
        yours = modules_with_student_code(notebook_dir)
        for module in (module for module in written if module in yours):
            print(f"using your {module}.py (from the saved notebooks in {notebook_dir.name}/)")
        from forcelab.messages import warn_if_unsaved

        warn_if_unsaved(notebook_dir)
    return written


STUB_LINE = "raise NotImplementedError()"


def modules_with_student_code(notebook_dir: Path) -> set[str]:
    """The lab modules for which the saved notebooks in ``notebook_dir`` hold code written in place of a stub.

    A module whose cells are all still the release's stubs (a later notebook not started yet) is not one.
    """
    found = set()
    for path in sorted(Path(notebook_dir).glob("*.ipynb")):
        try:
            notebook = read_notebook(path)
        except NotebookError:
            continue
        for cell in notebook["cells"]:
            target = export_target(cell)
            is_solution = ((cell.get("metadata") or {}).get("nbgrader") or {}).get("solution")
            if target and is_solution and STUB_LINE not in cell_source(cell):
                found.add(target)
    return found


ANSWERS_MARKER = re.compile(r"^\s*#\s*forcelab:\s*answers\s*$")


class AnswersError(ValueError):
    """The analysis answers cannot be read (missing cell, not a literal, ...)."""


def answers_cell(notebook: dict) -> dict | None:
    """The analysis notebook's answer cell (marker line or ``{"forcelab": {"answers": true}}`` metadata)."""
    found = None
    for cell in notebook["cells"]:
        if cell.get("cell_type") != "code":
            continue
        lines = cell_source(cell).splitlines()
        marked = bool(lines) and bool(ANSWERS_MARKER.match(lines[0]))
        if marked or (cell.get("metadata") or {}).get("forcelab", {}).get("answers"):
            found = cell
    return found


def read_answers(notebook: dict) -> dict:
    """The ``ANSWERS`` dict of the answer cell, read without running anything (``ast.literal_eval``).

    Raises :class:`AnswersError` with a reason a student can act on.
    """
    import ast

    cell = answers_cell(notebook)
    if cell is None:
        raise AnswersError("no answer cell (a code cell starting with '# forcelab: answers') was found")
    source = "\n".join(line for line in cell_source(cell).splitlines() if line.strip() not in SOLUTION_MARKERS)
    try:
        tree = ast.parse(source)
    except SyntaxError as error:
        raise AnswersError(f"the answer cell is not valid Python (line {error.lineno}: {error.msg})") from None
    value = None
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "ANSWERS" for t in node.targets):
            value = node.value
    if value is None:
        raise AnswersError("the answer cell does not assign ANSWERS = {...}")
    try:
        answers = ast.literal_eval(value)
    except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
        raise AnswersError(
            "ANSWERS must be a plain dict of numbers, lists of numbers and strings (write the numbers you "
            "measured, not expressions or variable names)"
        ) from None
    if not isinstance(answers, dict):
        raise AnswersError(f"ANSWERS is a {type(answers).__name__}, not a dict")
    return answers
