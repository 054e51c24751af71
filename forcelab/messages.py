"""What a student reads when something is not done yet: one line that says the next step.

* :func:`install` (run by ``import forcelab`` in a notebook's kernel) shows every
  ``NotImplementedError`` that reaches a cell as one short line naming the stub
  ("compute_jacobian is not implemented yet: ..."), instead of a chained traceback.
  The cell still fails (an ``error`` output, so nbgrader's Validate sees it).
* :class:`LabFolderMissing`: a notebook that imports the student's earlier lab
  (``forcelab.use_student_code("../lab07")``) where that folder is not, in one line.
* :func:`unsaved_cells` compares the lab's cells the kernel ran (export cells,
  the answers cell) with the *saved* notebooks: the grader grades the saved
  files, and later notebooks import them. :func:`warn_if_unsaved` prints
  :data:`SAVE_FIRST` when they differ.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

SAVE_FIRST = "save this notebook first: the grader reads the saved file"
NOT_IMPLEMENTED = "not implemented yet"


class LabFolderMissing(FileNotFoundError):
    """The folder of the student's earlier lab a notebook imports from (``../lab07``) is not there."""

    def _render_traceback_(self) -> list[str]:  # IPython shows these lines in place of a traceback
        return [f"{type(self).__name__}: {self}"]


def lab_folder_missing(folder: Path) -> LabFolderMissing:
    """The one-line error for a missing lab folder: where it should be, and what it should hold."""
    return LabFolderMissing(
        f"{folder} holds none of the lab's notebooks: put your {folder.name} folder (with your saved notebooks) "
        f"at {folder}, next to this notebook's folder, then run this cell again"
    )


# -- one line per stub ----------------------------------------------------------------


def _stub_frame(tb):
    """The innermost frame of a traceback (where ``raise NotImplementedError()`` is)."""
    frame = None
    while tb is not None:
        frame, tb = tb.tb_frame, tb.tb_next
    return frame


def stub_line(error: BaseException, tb) -> str:
    """One line for a ``NotImplementedError``: its own message if it has one, else the stub it came from."""
    message = str(error).strip().splitlines()[0] if str(error).strip() else ""
    if message:
        return f"{type(error).__name__}: {message}"
    frame = _stub_frame(tb)
    code = frame.f_code if frame is not None else None
    name = getattr(code, "co_qualname", None) or getattr(code, "co_name", "<module>")
    if name == "<module>":  # a stub at the top of a cell (the answers cell of notebook 6)
        return (
            f"NotImplementedError: this cell is {NOT_IMPLEMENTED}: replace its `raise NotImplementedError()` "
            "with your code, then run it again"
        )
    return (
        f"NotImplementedError: {name} is {NOT_IMPLEMENTED}: write it in its cell (in place of "
        "`raise NotImplementedError()`), run that cell, then run this one again"
    )


def _show_stub(shell, etype, value, tb, tb_offset=None):
    sys.last_type, sys.last_value, sys.last_traceback = etype, value, tb  # as IPython's own display keeps them
    shell._showtraceback(etype, value, [stub_line(value, tb)])


def install() -> bool:
    """Show NotImplementedError as one line in this IPython kernel; False where there is no IPython."""
    shell = _shell()
    if shell is None or not hasattr(shell, "set_custom_exc"):
        return False
    shell.set_custom_exc((NotImplementedError,), _show_stub)
    return True


# -- what the kernel ran against what is saved ----------------------------------------------


def _normalised(source: str) -> str:
    return "\n".join(line.rstrip() for line in source.strip().splitlines())


def _cell_key(source: str) -> tuple[str, frozenset] | None:
    """What a lab cell is, whatever its version: (its marker line, the names it defines); None if not a lab cell."""
    from forcelab.export import ANSWERS_MARKER, EXPORT_MARKER

    lines = source.strip().splitlines()
    if not lines or not (EXPORT_MARKER.match(lines[0]) or ANSWERS_MARKER.match(lines[0])):
        return None
    names = set()
    try:
        for node in ast.parse(source).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.Assign):
                names |= {target.id for target in node.targets if isinstance(target, ast.Name)}
    except SyntaxError:
        pass
    return lines[0].strip(), frozenset(names)


def _shell():
    ipython = sys.modules.get("IPython")
    return ipython.get_ipython() if ipython is not None and hasattr(ipython, "get_ipython") else None


def kernel_value(name: str):
    """The value of ``name`` in this IPython kernel's namespace (None outside IPython or when unset)."""
    shell = _shell()
    return None if shell is None else shell.user_ns.get(name)


def executed_sources() -> list[str]:
    """The cells this IPython kernel ran, oldest first (empty outside IPython)."""
    shell = _shell()
    if shell is None:
        return []
    return [source for source in shell.user_ns.get("In", []) if isinstance(source, str)]


def unsaved_cells(notebook_dir: str | Path = ".", executed: list[str] | None = None) -> list[str]:
    """The lab cells whose last run in this kernel is not what the saved notebooks in ``notebook_dir`` hold.

    Returns the names those cells define (or their marker line). A cell is matched by its marker and
    the names it defines, so an edited cell that was run and then saved is not reported.
    """
    from forcelab.export import NotebookError, cell_source, read_notebook

    latest: dict[tuple, str] = {}
    for source in executed if executed is not None else executed_sources():
        key = _cell_key(source)
        if key is not None:
            latest[key] = _normalised(source)
    if not latest:
        return []
    saved = set()
    folder = Path(notebook_dir)
    for path in sorted(folder.glob("*.ipynb")) if folder.is_dir() else []:
        try:
            notebook = read_notebook(path)
        except NotebookError:
            continue
        saved |= {_normalised(cell_source(cell)) for cell in notebook["cells"] if cell.get("cell_type") == "code"}
    return [", ".join(sorted(names)) or marker for (marker, names), text in latest.items() if text not in saved]


def warn_if_unsaved(notebook_dir: str | Path = ".") -> list[str]:
    """Print :data:`SAVE_FIRST` (and which cells) if the saved notebooks differ from what this kernel ran."""
    unsaved = unsaved_cells(notebook_dir)
    if unsaved:
        print(f"{SAVE_FIRST} (changed since the last save: {'; '.join(unsaved)})")
    return unsaved
