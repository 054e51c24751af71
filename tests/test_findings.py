"""The eight findings of independently written solutions, each a class of solution the grader must get right.

Each test runs the checks the finding is about on a solution of that class
(one of the bank's independent alternatives, or the reference with the bank's
patch), in this process (``isolated=False``: the same checks and scores, see
``tests/test_bank.py``), except where the confinement itself is the point.
Each fails on the grader as it was before the findings were fixed.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import nbformat
import numpy as np
import pytest
from bank import variants

from forcelab.runtime import confine
from grader import course, grade, layout, rubric, submission
from grader import substitutes as substitutes_for
from grader.checks.impedance import orientation_error_ok
from grader.rubric import CRITERIA
from grader.runner import run_criterion
from grader.sandbox import Sandbox


def _folder(name: str, tmp_path: Path, patches=()) -> Path:
    variant = variants.VARIANTS[name]
    if patches:
        variant = variants.Variant(f"{name}_patched", None, "", variant.patches + tuple(patches), variant.source)
    return variants.materialize(variant, tmp_path / name)


def _run(folder: Path, criterion: str, names, parts=(), isolated=False):
    """The named checks of ``criterion`` on the code in ``folder``: ({check name: CheckResult}, CriterionResult)."""
    loaded = submission.load(folder)
    checks = [check for check in grade.checks_of(criterion) if check.name in names]
    assert len(checks) == len(names), f"no such check among {[c.name for c in grade.checks_of(criterion)]}"
    modules = loaded.modules_for(grade.CRITERION_MODULES[criterion])
    with Sandbox(modules, substitutes_for.for_parts(set(parts)), None, isolated) as sandbox:
        result, _ = run_criterion(criterion, CRITERIA[criterion], checks, sandbox)
    return {check.name: check for check in result.checks}, result


def _full(check) -> bool:
    return check.score == pytest.approx(check.max)


# -- 1. a correct orientation error of another form ------------------------------------------------------------


def test_finding_1_the_rotation_matrix_orientation_error_scores_and_a_failure_shows_the_difference(tmp_path):
    checks, _ = _run(
        _folder("rotmat_lab_layout", tmp_path), "impedance", ["pose error: orientation (sign, frame, double cover)"]
    )
    assert all(_full(check) for check in checks.values()), [c.message for c in checks.values()]
    # sin(angle), 2 sin(angle/2) and the angle are all accepted; half the quaternion vector is not, and says why
    axis, angle = np.array([0.0, 0.0, 1.0]), 0.05
    for size in (math.sin(angle), 2 * math.sin(angle / 2), angle):
        assert orientation_error_ok(size * axis, angle * axis)[0]
    ok, why = orientation_error_ok(math.sin(angle / 2) * axis, angle * axis)
    assert not ok and "0.024997" in why and "+0.025" in why and "[0.049929, 0.05005]" in why, why


# -- 2. orientation held during force control --------------------------------------------------------------------


def test_finding_2_a_force_controller_that_feeds_back_no_orientation_error_loses_its_regulation_checks(tmp_path):
    names = ["regulation to 10 N", "position and orientation held on the other axes"]
    folder = _folder("force_orientation_not_fed_back", tmp_path)
    checks, _ = _run(folder, "force_control", names)
    assert checks["regulation to 10 N"].score == 0.0 and "tilted" in checks["regulation to 10 N"].message
    assert checks[names[1]].score <= 0.5 * checks[names[1]].max, checks[names[1]].message
    correct, _ = _run(_folder("reference", tmp_path), "force_control", names)
    assert all(_full(check) for check in correct.values()), [c.message for c in correct.values()]


# -- 3. contact is the condition for surface-following credit ---------------------------------------------------


def test_finding_3_tracing_the_circle_without_pressing_earns_no_path_credit(tmp_path):
    checks, _ = _run(
        _folder("surface_following_pulls", tmp_path), "surface_following", ["the lab's circle (5 cm, 5 N)"]
    )
    (circle,) = checks.values()
    assert circle.score == 0.0 and "path credit needs contact" in circle.message, circle.message


# -- 4. the stand-in accepts what students add ---------------------------------------------------------------------


def test_finding_4_the_stand_in_force_controller_takes_extra_keyword_arguments_and_names_them(tmp_path):
    folder = _folder("extra_kwargs", tmp_path)
    checks, result = _run(folder, "surface_following", ["the lab's circle (5 cm, 5 N)"], parts=["ForceController"])
    (circle,) = checks.values()
    assert _full(circle), circle.message
    assert "TypeError" not in circle.message and "<locals>" not in circle.message
    assert any("xdot_des" in note and "ignored" in note for note in result.notes), result.notes


# -- 5. an out-of-range torque costs the torque-limit check, not every closed-loop check -------------------------


def test_finding_5_clipping_in_the_run_loop_scores_and_an_unclipped_controller_loses_only_its_torque_check(tmp_path):
    names = ["hold from a perturbed start", "gravity compensation", "torques within actuator limits"]
    checks, _ = _run(_folder("rotmat_lab_layout", tmp_path), "impedance", names)
    assert all(_full(check) for check in checks.values()), [c.message for c in checks.values()]
    unclipped, _ = _run(_folder("torques_not_clipped", tmp_path), "impedance", names)
    assert _full(unclipped["hold from a perturbed start"]) and _full(unclipped["gravity compensation"])
    limit = unclipped["torques within actuator limits"]
    assert limit.score == 0.0 and limit.max >= 3.0
    assert "joint" in limit.message and "N·m at t =" in limit.message and "outside its range" in limit.message


# -- 6. a student's helper that carries a bug into another criterion is named -------------------------------------


def test_finding_6_a_bug_in_a_helper_the_force_controller_imports_is_named_in_the_force_control_notes(tmp_path):
    broken_helper = (
        "impedance_controller",
        "[np.asarray(x_des, dtype=float) - data.xpos[body_id], orientation_error(quat_des, data.xquat[body_id])]",
        "[np.asarray(x_des, dtype=float) - data.xpos[body_id], -orientation_error(quat_des, data.xquat[body_id])]",
    )
    folder = _folder("shared_helpers", tmp_path, [broken_helper])
    result = grade.grade(submission.load(folder), isolated=False, criteria=["impedance", "force_control"])
    assert result.criteria["impedance"].score < CRITERIA["impedance"]
    assert result.criteria["force_control"].score < CRITERIA["force_control"]  # it really runs the bug
    notes = " ".join(result.criteria["force_control"].notes)
    assert "`tip_pose_error`" in notes and "03_impedance_control" in notes, notes
    assert "`compute_jacobian`" not in notes and "`sensor_wrench_world`" not in notes


# -- 7. unwritten code reads as unwritten; a refusal says what was refused ----------------------------------------


def test_finding_7_the_untouched_release_reads_not_written_yet_once_per_criterion_without_stand_in_notes():
    blank = course.student_notebooks(layout.COURSE_ROOT, layout.ASSIGNMENT, blank=True)
    with tempfile.TemporaryDirectory() as folder:
        for name, notebook in blank.items():
            nbformat.write(notebook, Path(folder) / name)
        result = grade.grade(submission.load(folder), isolated=False)
    for name in ("jacobian", "impedance", "force_control", "surface_following"):
        criterion = result.criteria[name]
        messages = [check.message for check in criterion.checks]
        assert criterion.score == 0.0
        assert sum(message.startswith("not written yet: ") for message in messages) == 1, messages
        assert all(message.startswith("not written yet") for message in messages), messages
        assert not any("failed" in note or "stand" in note for note in criterion.notes), criterion.notes
        assert not any("largest error 0" in message for message in messages)


@pytest.mark.skipif(not confine.landlock_abi(), reason="needs the confinement that refuses the fork")
def test_finding_7_a_refused_fork_or_socket_at_import_says_what_was_refused(tmp_path):
    for name, code, refused in (
        ("fork", "import os\nos.fork()\n", "starting another process"),
        ("socket", "import socket\nsocket.socket().connect(('127.0.0.1', 9))\n", "opening a network socket"),
    ):
        (tmp_path / name).mkdir()
        (tmp_path / name / "impedance_controller.py").write_text(code)
        checks, _ = _run(tmp_path / name, "jacobian", ["shape (6, nv)"], isolated=True)
        (shape,) = checks.values()
        assert refused in shape.message and "refused by the grader's sandbox" in shape.message, shape.message


# -- 8. notebook 01 graded on its own ------------------------------------------------------------------------------


def test_finding_8_notebook_01_alone_scores_its_own_cell_for_sensor_wrench_world(tmp_path):
    release = nbformat.read(layout.COURSE_ROOT / "release" / layout.ASSIGNMENT / "01_force_sensing.ipynb", 4)
    graded = [cell for cell in release.cells if cell.metadata.get("nbgrader", {}).get("grade")]
    assert [cell.metadata["nbgrader"]["grade_id"] for cell in graded] == ["autograder_force_sensing"]
    assert graded[0].metadata["nbgrader"]["points"] == rubric.CELL_POINTS["force_sensing"] > 0
    assert "sensor_wrench_world" in graded[0].source
    filled = course.student_notebooks(layout.COURSE_ROOT, layout.ASSIGNMENT)["01_force_sensing.ipynb"]
    nbformat.write(filled, tmp_path / "01_force_sensing.ipynb")
    result = grade.grade(
        submission.load(tmp_path / "01_force_sensing.ipynb"), isolated=False, criteria=["force_control"]
    )
    cells = rubric.cells(result.as_dict()["criteria"])
    assert cells["autograder_force_sensing"]["score"] == rubric.CELL_POINTS["force_sensing"]
    assert all("sensor_wrench_world" in check["name"] for check in cells["autograder_force_sensing"]["checks"])
