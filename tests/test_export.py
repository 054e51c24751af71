"""From notebooks to the lab's modules (forcelab.export), on small notebooks written for each test."""

from __future__ import annotations

import importlib
import json
import sys
from pathlib import Path

import pytest

from forcelab import export
from forcelab.export import MODULES, NotebookError


def code_cell(source: str, metadata: dict | None = None) -> dict:
    return {
        "cell_type": "code",
        "execution_count": None,
        "metadata": metadata or {},
        "outputs": [],
        "source": source.splitlines(keepends=True),
    }


def markdown_cell(source: str) -> dict:
    return {"cell_type": "markdown", "metadata": {}, "source": source}


def write_notebook(folder: Path, name: str, cells: list[dict]) -> Path:
    notebook = {"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    path = Path(folder) / name
    path.write_text(json.dumps(notebook, indent=1), encoding="utf-8")
    return path


def marked(module: str, body: str) -> dict:
    return code_cell(f"# forcelab: export to {module}.py\n{body}")


def answered(module: str, body: str) -> dict:
    """An export cell the student wrote: nbgrader's solution cell, its stub replaced."""
    cell = marked(module, body)
    cell["metadata"]["nbgrader"] = {"solution": True, "grade": False, "locked": False, "grade_id": f"answer_{module}"}
    return cell


@pytest.fixture
def isolated_imports():
    """The lab module names free for this test's own versions; sys.path and sys.modules put back afterwards."""
    saved_path = list(sys.path)
    saved = {name: sys.modules.pop(name) for name in MODULES if name in sys.modules}
    yield
    sys.path[:] = saved_path
    for name in MODULES:
        sys.modules.pop(name, None)
    sys.modules.update(saved)


# --- which cells, in which order -----------------------------------------------------------------


def test_a_marker_on_the_first_line_exports_the_cell_without_the_marker(tmp_path):
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", "A = 1")])
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "A = 1" in source
    assert "forcelab: export" not in source


def test_a_marker_in_the_cell_metadata_exports_the_cell_too(tmp_path):
    cells = [code_cell("B = 2\n", metadata={"forcelab": {"export": "force_controller"}})]
    write_notebook(tmp_path, "04_force_control.ipynb", cells)
    assert "B = 2" in export.module_sources(tmp_path)["force_controller"]


def test_cells_without_a_marker_on_their_first_line_are_not_exported(tmp_path):
    cells = [
        code_cell("PLOT = 1\n"),
        code_cell("X = 1\n# forcelab: export to impedance_controller.py\n"),  # the marker must be the first line
        markdown_cell("# forcelab: export to impedance_controller.py\nMARKDOWN = 1"),
        marked("impedance_controller", "KEPT = 1"),
    ]
    write_notebook(tmp_path, "01_force_sensing.ipynb", cells)
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "KEPT = 1" in source
    for absent in ("PLOT", "X = 1", "MARKDOWN"):
        assert absent not in source


def test_cells_come_in_notebook_order_then_cell_order(tmp_path):
    # written in the wrong order on purpose: the order is the lab's, not the files'
    write_notebook(tmp_path, "03_impedance_control.ipynb", [marked("impedance_controller", "THIRD = 3")])
    write_notebook(
        tmp_path,
        "01_force_sensing.ipynb",
        [marked("impedance_controller", "FIRST = 1"), marked("impedance_controller", "SECOND = 2")],
    )
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert source.index("FIRST") < source.index("SECOND") < source.index("THIRD")


def test_other_notebooks_in_the_folder_are_ignored(tmp_path):
    write_notebook(tmp_path, "scratch.ipynb", [marked("impedance_controller", "SCRATCH = 1")])
    write_notebook(tmp_path, "02_jacobian.ipynb", [marked("impedance_controller", "JACOBIAN = 1")])
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "JACOBIAN" in source and "SCRATCH" not in source


def test_a_module_without_cells_is_left_out(tmp_path):
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", "A = 1")])
    assert set(export.module_sources(tmp_path)) == {"impedance_controller"}
    assert export.module_sources(tmp_path / "missing") == {}


# --- what is kept of a cell ----------------------------------------------------------------------


def test_solution_markers_are_stripped_and_the_solution_kept(tmp_path):
    body = "def gain():\n    ### BEGIN SOLUTION\n    return 500.0\n    ### END SOLUTION\n"
    write_notebook(tmp_path, "03_impedance_control.ipynb", [marked("impedance_controller", body)])
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "BEGIN SOLUTION" not in source and "END SOLUTION" not in source
    assert "def gain():\n    return 500.0" in source
    unstripped = export.module_sources(tmp_path, strip_solution_markers=False)["impedance_controller"]
    assert "### BEGIN SOLUTION" in unstripped


def test_magics_and_shell_lines_are_dropped(tmp_path):
    body = "%matplotlib inline\n!pip install numpy\n%%capture\nimport numpy as np\n    %time x = 1\nY = 1\n"
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", body)])
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "%" not in source and "!" not in source
    assert "import numpy as np" in source and "Y = 1" in source


def test_operators_that_begin_a_continuation_line_are_code_not_magics(tmp_path):
    # the way ruff/black format long expressions: a line inside brackets may begin with != or %
    body = 'def differs(a, b):\n    return (\n        a\n        != b\n    )\n\n\nLABEL = (\n    "%d N"\n    % 10\n)\n'
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", body)])
    source = export.module_sources(tmp_path)["impedance_controller"]
    assert "        != b\n" in source and "    % 10\n" in source
    namespace = {}
    exec(compile(source, "impedance_controller.py", "exec"), namespace)
    assert namespace["differs"](1, 2) is True
    assert namespace["LABEL"] == "10 N"


def test_the_module_starts_with_a_header_naming_its_notebooks(tmp_path):
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", "import numpy as np")])
    write_notebook(tmp_path, "03_impedance_control.ipynb", [marked("impedance_controller", "A = 1")])
    source = export.module_sources(tmp_path)["impedance_controller"]
    first_line = source.splitlines()[0]
    assert first_line.startswith('"""impedance_controller.py: generated by forcelab from ')
    assert "01_force_sensing.ipynb, 03_impedance_control.ipynb" in first_line
    assert "Edit the notebooks, not this file." in first_line
    compile(source, "impedance_controller.py", "exec")  # a module docstring, then code


# --- broken notebooks ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text",
    ['{"cells": [', "not json at all", '{"nbformat": 4}', "[1, 2]"],
    ids=["truncated", "text", "no-cells", "list"],
)
def test_a_corrupt_notebook_raises_notebook_error_naming_the_file(tmp_path, text):
    write_notebook(tmp_path, "01_force_sensing.ipynb", [marked("impedance_controller", "A = 1")])
    (tmp_path / "04_force_control.ipynb").write_text(text, encoding="utf-8")
    with pytest.raises(NotebookError, match="04_force_control.ipynb"):
        export.module_sources(tmp_path)


def test_a_notebook_that_is_not_utf8_raises_notebook_error(tmp_path):
    (tmp_path / "02_jacobian.ipynb").write_bytes(b'{"cells": [], "x": "\xff\xfe"}')
    with pytest.raises(NotebookError, match="02_jacobian.ipynb"):
        export.module_sources(tmp_path)


# --- writing and importing -----------------------------------------------------------------------


def test_build_modules_writes_each_module_and_leaves_unchanged_files_alone(tmp_path):
    notebooks, out = tmp_path / "nb", tmp_path / "out"
    notebooks.mkdir()
    write_notebook(notebooks, "01_force_sensing.ipynb", [marked("impedance_controller", "A = 1")])
    write_notebook(notebooks, "05_surface_following.ipynb", [marked("surface_following", "B = 2")])
    written = export.build_modules(notebooks, out)
    assert set(written) == {"impedance_controller", "surface_following"}
    assert written["surface_following"] == out / "surface_following.py"
    assert "B = 2" in written["surface_following"].read_text(encoding="utf-8")
    before = written["impedance_controller"].stat().st_mtime_ns
    export.build_modules(notebooks, out)
    assert written["impedance_controller"].stat().st_mtime_ns == before  # not rewritten: same text


def test_use_student_code_writes_the_modules_and_reloads_them_after_an_edit(tmp_path, isolated_imports, capsys):
    sys.dont_write_bytecode, bytecode = False, sys.dont_write_bytecode  # the way a student's kernel runs: with .pyc
    try:

        def save_notebook_01(value):
            body = f"VALUE = {value}\n\n\ndef gain():\n    return VALUE\n"
            write_notebook(tmp_path, "01_force_sensing.ipynb", [answered("impedance_controller", body)])

        save_notebook_01(1)
        body = "from impedance_controller import gain\n\n\ndef doubled():\n    return 2 * gain()\n"
        write_notebook(tmp_path, "04_force_control.ipynb", [answered("force_controller", body)])

        written = export.use_student_code(tmp_path)
        assert (tmp_path / "impedance_controller.py").exists() and (tmp_path / "force_controller.py").exists()
        assert set(written) == {"impedance_controller", "force_controller"}
        assert "using your impedance_controller.py" in capsys.readouterr().out
        impedance_controller = importlib.import_module("impedance_controller")
        force_controller = importlib.import_module("force_controller")
        assert Path(impedance_controller.__file__).parent == tmp_path
        assert force_controller.doubled() == 2

        save_notebook_01(7)  # the student edits notebook 01 (same file size, same second) and saves it
        export.use_student_code(tmp_path, quiet=True)
        assert capsys.readouterr().out == ""
        assert sys.modules["impedance_controller"].VALUE == 7
        assert sys.modules["force_controller"].doubled() == 14, "force_controller still uses the old gain()"
    finally:
        sys.dont_write_bytecode = bytecode


# --- a submission of some of the lab's notebooks (grader.submission) -----------------------------


def test_one_notebook_alone_gets_the_given_code_of_the_others_and_its_jacobian_is_right():
    """02_jacobian.ipynb defines compute_jacobian but imports nothing: 01's locked header does that."""
    import mujoco
    import numpy as np

    from forcelab import scene
    from grader import layout, submission

    handed_in = submission.load(layout.COURSE_ROOT / "source" / layout.ASSIGNMENT / "02_jacobian.ipynb")
    assert set(handed_in.modules) == {"impedance_controller"}  # no other module appears from given code
    namespace: dict = {}
    exec(compile("\n\n".join(handed_in.modules["impedance_controller"]), "impedance_controller", "exec"), namespace)
    model = scene.load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(scene.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    body_id = model.body("end_effector").id
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacp, jacr, body_id)
    np.testing.assert_allclose(namespace["compute_jacobian"](model, data, body_id), np.vstack([jacp, jacr]))


def test_a_folder_with_some_notebooks_keeps_the_students_cells_in_the_labs_order(tmp_path):
    import shutil

    from grader import layout, submission

    source = layout.COURSE_ROOT / "source" / layout.ASSIGNMENT
    for name in ("03_impedance_control.ipynb", "02_jacobian.ipynb"):
        shutil.copy(source / name, tmp_path / name)
    cells = submission.load(tmp_path).modules["impedance_controller"]
    first_lines = [cell.splitlines()[0] for cell in cells]
    assert first_lines[0] == "import mujoco"  # 01's given header
    assert not any("sensor_wrench_world" in line for line in first_lines)  # 01's student stub is not added
    assert first_lines.index(next(x for x in first_lines if "def compute_jacobian" in x)) < first_lines.index(
        "class ImpedanceController:"
    )
