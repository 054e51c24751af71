"""What a student reads when something is not done yet, or not saved yet: one line that says the next step.

The release notebooks' own runs (tests/test_notebooks.py) check the stub lines in place; these check
the pieces: the line for a stub, the unsaved-cell detection against the saved notebooks, the
analysis self-check's save message, units on printed figures, and the README's promise of videos.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import nbformat
import pytest

from forcelab import experiments, export, manifest, messages
from forcelab.selfcheck import analysis
from forcelab.selfcheck._common import NotImplementedYet, Report, SelfCheckFailed
from grader.layout import ASSIGNMENT, COURSE_ROOT, REPO_ROOT

SOURCE = COURSE_ROOT / "source" / ASSIGNMENT
RELEASE = COURSE_ROOT / "release" / ASSIGNMENT


def raised(function):
    try:
        function()
    except NotImplementedError as error:
        return error, sys.exc_info()[2]
    raise AssertionError("did not raise")


def test_a_bare_stub_is_named_in_one_line():
    def compute_jacobian(model, data, body_id):
        raise NotImplementedError()

    line = messages.stub_line(*raised(lambda: compute_jacobian(None, None, 0)))
    assert "\n" not in line
    assert "compute_jacobian is not implemented yet" in line, line


def test_a_stub_with_a_message_keeps_its_message():
    error, tb = raised(lambda: (_ for _ in ()).throw(NotImplementedYet("sensor_wrench_world is not implemented yet")))
    assert messages.stub_line(error, tb) == "NotImplementedYet: sensor_wrench_world is not implemented yet"


def test_self_check_failures_show_as_one_line_in_ipython_and_stubs_print_no_fail_list(capsys):
    report = Report("checks")
    report.run("shape", lambda: (_ for _ in ()).throw(NotImplementedError()))
    with pytest.raises(NotImplementedYet) as caught:
        report.finish()
    assert capsys.readouterr().out == ""  # no list of FAIL lines for code that is not written yet
    assert len(caught.value._render_traceback_()) == 1
    failed = Report("checks")
    failed.check("sign", False, "f_z > 0 when pressing down")
    with pytest.raises(SelfCheckFailed) as caught:
        failed.finish()
    assert "[FAIL] sign: f_z > 0 when pressing down" in capsys.readouterr().out
    assert caught.value._render_traceback_() == ["SelfCheckFailed: 1 of 1 self-checks failed: sign"]


# -- saved or not -----------------------------------------------------------------------------


ANSWERS_CELL = "# forcelab: answers\nANSWERS = {'q3_force': 10.0}"


def notebook_with(folder: Path, *sources: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source) for source in sources])
    path = folder / "06_analysis.ipynb"
    nbformat.write(notebook, path)
    return path


def test_a_cell_run_but_not_saved_is_reported_and_a_saved_one_is_not(tmp_path):
    jacobian = (
        "# forcelab: export to impedance_controller.py\ndef compute_jacobian(model, data, body_id):\n    return 1"
    )
    edited = jacobian.replace("return 1", "return 2")
    notebook_with(tmp_path, jacobian, ANSWERS_CELL)
    assert messages.unsaved_cells(tmp_path, ["import forcelab", jacobian, ANSWERS_CELL]) == []
    # edited and run, not saved: the grader would grade the old version
    assert messages.unsaved_cells(tmp_path, [jacobian, edited]) == ["compute_jacobian"]
    # the answers typed and run, the saved cell still the stub
    notebook_with(tmp_path, jacobian, "# forcelab: answers\n# YOUR CODE HERE\nraise NotImplementedError()")
    assert messages.unsaved_cells(tmp_path, [ANSWERS_CELL]) == ["ANSWERS"]
    # edited, run and saved: nothing to say (the older run no longer counts)
    notebook_with(tmp_path, edited, ANSWERS_CELL)
    assert messages.unsaved_cells(tmp_path, [jacobian, edited, ANSWERS_CELL]) == []


def test_the_analysis_check_says_save_first_when_the_kernels_answers_are_not_saved(tmp_path, monkeypatch, capsys):
    path = notebook_with(tmp_path, "# forcelab: answers\n# YOUR CODE HERE\nraise NotImplementedError()")
    monkeypatch.setattr(analysis, "kernel_value", lambda name: {"q3_force": 10.0})  # the kernel ran the answers
    with pytest.raises(SelfCheckFailed):
        analysis.run_all(path)
    out = capsys.readouterr().out
    assert messages.SAVE_FIRST in out, out
    assert "does not assign ANSWERS" not in out.split(messages.SAVE_FIRST)[0], out


def test_without_a_kernel_run_the_analysis_check_reports_the_saved_cell_itself(tmp_path, capsys):
    path = notebook_with(tmp_path, "# forcelab: answers\nx = 1")
    with pytest.raises(SelfCheckFailed):
        analysis.run_all(path)
    out = capsys.readouterr().out
    assert "does not assign ANSWERS" in out and messages.SAVE_FIRST not in out, out


def test_use_student_code_names_only_modules_with_code_the_student_wrote(tmp_path, capsys, monkeypatch):
    for name in ("01_force_sensing.ipynb", "02_jacobian.ipynb", "04_force_control.ipynb"):
        (tmp_path / name).write_bytes((RELEASE / name).read_bytes())
    monkeypatch.setattr(sys, "path", list(sys.path))
    for module in export.MODULES:
        monkeypatch.delitem(sys.modules, module, raising=False)
    export.use_student_code(tmp_path)
    assert capsys.readouterr().out == ""  # every module is still a stub: nothing is "yours" yet
    for module in export.MODULES:
        monkeypatch.delitem(sys.modules, module, raising=False)
    assert export.modules_with_student_code(SOURCE) >= {"impedance_controller", "force_controller"}


def test_a_missing_core_lab_folder_says_where_to_put_it_in_one_line(tmp_path):
    """The extensions import the core lab from ../lab07: unzipped elsewhere, the student reads where it goes."""
    (tmp_path / "lab07_extensions").mkdir()
    with pytest.raises(messages.LabFolderMissing) as caught:
        export.use_student_code(tmp_path / "lab07_extensions" / ".." / "lab07", quiet=True)
    [line] = caught.value._render_traceback_()
    assert line.startswith("LabFolderMissing: ") and str(tmp_path / "lab07") in line, line
    assert "put your lab07 folder" in line, line


# -- figures and promises ----------------------------------------------------------------------


def test_every_figure_an_experiment_measures_prints_with_its_unit():
    commented = dict(
        re.findall(r'^\s*"([a-z_]+)": .*# \[([^\]]+)\]', (REPO_ROOT / "forcelab" / "experiments.py").read_text(), re.M)
    )
    assert len(commented) > 20
    for name, unit in commented.items():
        assert experiments.FIGURE_UNITS.get(name) == unit, (
            f"{name}: FIGURE_UNITS says {experiments.FIGURE_UNITS.get(name)}"
        )
    assert experiments.figure_text("radial_rms", 0.0002623) == "0.2623 mm"
    assert experiments.figure_text("angle_swept", 6.033) == "6.033 rad"
    assert experiments.figure_text("contact_kept", 1.0) == "100 %"


@pytest.mark.parametrize("assignment", list(manifest.ASSIGNMENTS))
def test_no_notebook_prints_a_figure_picked_by_a_variable_without_its_unit(assignment):
    """``print(f"{key} {figures[key]:.4g}")`` cannot carry a unit; experiments.print_figures does."""
    bare = re.compile(r"print\(.*figures\[[a-z_]+\]")  # figures[key], not figures["name"]
    found = []
    paths = [COURSE_ROOT / "source" / assignment / name for name in manifest.get(assignment).notebook_files]
    for path in paths:
        for index, cell in enumerate(nbformat.read(path, as_version=4).cells):
            found += [
                f"{path.name} cell {index}: {line.strip()}" for line in cell.source.splitlines() if bare.search(line)
            ]
    assert found == []


def test_the_readme_promises_videos_only_in_the_notebooks_that_show_one():
    text = (REPO_ROOT / "README.md").read_text(encoding="utf-8")
    promise = re.search(r"notebooks (\d\d)-(\d\d) also show a short video", text.replace("\n", " "))
    assert promise, "the README's student quickstart does not say which notebooks show a video"
    promised = {f"{n:02d}" for n in range(int(promise.group(1)), int(promise.group(2)) + 1)}
    with_video = {
        path.name[:2]
        for path in RELEASE.glob("*.ipynb")
        if any("video." in cell.source for cell in nbformat.read(path, as_version=4).cells if cell.cell_type == "code")
    }
    assert promised == with_video, (
        f"README promises a video in {sorted(promised)}; the notebooks with one: {sorted(with_video)}"
    )
