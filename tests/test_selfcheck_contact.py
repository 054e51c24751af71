"""The public self-checks of notebooks 04-06: they pass on the reference and fail on typical bugs.

The bugs are mutants of the reference code in ``solutions/``: its source with
one line changed, the way a student would get it wrong (a raw sensor reading,
the wrong sign, the probe's weight left in, the force axis x instead of z, an
integral that never accumulates or winds up, one torque limit for every
joint, a history of the wrong type, answers that are not literals...).
"""

from __future__ import annotations

import contextlib
import json
import sys
import types
from pathlib import Path

import pytest

from forcelab import experiments
from forcelab.selfcheck import analysis, force_control, surface_following
from forcelab.selfcheck._common import SelfCheckFailed

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"
SOURCE_06 = ROOT / "notebooks" / "source" / "lab07" / "06_analysis.ipynb"


# ---------------------------------------------------------------- reference code and its mutants


def _module(name: str, source: str, imports: dict[str, types.ModuleType] | None = None) -> types.ModuleType:
    """Execute ``source`` as a fresh module; ``imports`` are visible to its import statements only meanwhile."""
    module = types.ModuleType(name)
    module.__file__ = str(SOLUTIONS / f"{name}.py")
    saved = {key: sys.modules.get(key) for key in imports or {}}
    sys.modules.update(imports or {})
    try:
        exec(compile(source, module.__file__, "exec"), module.__dict__)  # noqa: S102 - the reference, mutated
    finally:
        for key, value in saved.items():
            if value is None:
                sys.modules.pop(key, None)
            else:
                sys.modules[key] = value
    return module


@pytest.fixture(scope="module")
def reference() -> dict[str, types.ModuleType]:
    impedance = _module("impedance_controller", (SOLUTIONS / "impedance_controller.py").read_text())
    force = _module(
        "force_controller", (SOLUTIONS / "force_controller.py").read_text(), {"impedance_controller": impedance}
    )
    surface = _module("surface_following", (SOLUTIONS / "surface_following.py").read_text())
    return {"impedance_controller": impedance, "force_controller": force, "surface_following": surface}


def _mutant(reference, module: str, *replacements: tuple[str, str]) -> types.ModuleType:
    source = (SOLUTIONS / f"{module}.py").read_text()
    for old, new in replacements:
        assert source.count(old) == 1, f"the mutation no longer matches solutions/{module}.py: {old!r}"
        source = source.replace(old, new)
    return _module(module, source, {"impedance_controller": reference["impedance_controller"]})


def _failed_lines(check, *args, capsys) -> str:
    """The FAIL lines of the report (empty if every check passed)."""
    try:
        check(*args)
    except SelfCheckFailed:
        pass
    return "\n".join(line for line in capsys.readouterr().out.splitlines() if "[FAIL]" in line)


# ---------------------------------------------------------------- force_control: the reference passes


def test_force_control_passes_on_the_reference(reference, capsys):
    module = reference["force_controller"]
    force_control.run_all(module.ForceController, module.run_force_control)
    out = capsys.readouterr().out
    assert "[FAIL]" not in out and "all 12 self-checks passed" in out


def test_a_clamped_integral_without_contact_gating_is_accepted(reference, capsys):
    """Gating the integral on contact is one remedy for windup, clamping it another: both pass."""
    module = _mutant(reference, "force_controller", ("        if self.in_contact:\n", "        if True:\n"))
    assert "windup" not in _failed_lines(force_control.check_compute_torques, module.ForceController, capsys=capsys)


# ---------------------------------------------------------------- force_control: the sensor

SENSOR_CALL = "return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)"
PROBE_WEIGHT = (
    "self.model.body_subtreemass[self.model.site_bodyid[self.model.sensor_objid[self.sensor_id]]]"
    " * self.model.opt.gravity"
)

SENSOR_BUGS = {
    "raw reading (site frame, sign, weight)": (
        "adr = self.model.sensor_adr[self.sensor_id]\n"
        "        return np.concatenate([self.data.sensordata[adr : adr + 3], np.zeros(3)])",
        "about 0 N in free air",
    ),
    "sign flipped": ("return -" + SENSOR_CALL[len("return ") :], "f_z < 0 when pressing down"),
    "probe weight left in": (
        f"wrench = {SENSOR_CALL[len('return ') :]}\n        wrench[:3] -= {PROBE_WEIGHT}\n        return wrench",
        "about 0 N in free air",
    ),
    "y axis in the site frame": (
        f"wrench = {SENSOR_CALL[len('return ') :]}\n        wrench[1] = -wrench[1]\n        return wrench",
        "world axes, torque about the tip",
    ),
    "torque about the sensor site, not the tip": (
        f"wrench = {SENSOR_CALL[len('return ') :]}\n"
        "        site = self.model.sensor_objid[self.sensor_id]\n"
        "        lever = self.data.xpos[self.ee_body_id] - self.data.site_xpos[site]\n"
        "        wrench[3:] += np.cross(lever, wrench[:3])\n"
        "        return wrench",
        "world axes, torque about the tip",
    ),
}


@pytest.mark.parametrize("bug", SENSOR_BUGS)
def test_sensor_bugs_fail(reference, capsys, bug):
    replacement, failing_check = SENSOR_BUGS[bug]
    module = _mutant(reference, "force_controller", (SENSOR_CALL, replacement))
    failed = _failed_lines(force_control.check_measured_force, module.ForceController, capsys=capsys)
    assert failing_check in failed, failed


def test_sensor_message_names_the_weight(reference, capsys):
    replacement, _ = SENSOR_BUGS["probe weight left in"]
    module = _mutant(reference, "force_controller", (SENSOR_CALL, replacement))
    failed = _failed_lines(force_control.check_measured_force, module.ForceController, capsys=capsys)
    assert "weight" in failed and "4.41 N" in failed


def test_sensor_message_names_the_sign(reference, capsys):
    replacement, _ = SENSOR_BUGS["sign flipped"]
    module = _mutant(reference, "force_controller", (SENSOR_CALL, replacement))
    assert "sign is flipped" in _failed_lines(force_control.check_measured_force, module.ForceController, capsys=capsys)


# ---------------------------------------------------------------- force_control: axes, torques, integral

INTEGRAL_UPDATE = "self.force_integral = np.clip(self.force_integral + F_error * dt, -limit, limit)"

CONTROLLER_BUGS = {
    "force axis x instead of z": (
        force_control.check_force_axis,
        [('AXIS_INDEX = {"x": 0, "y": 1, "z": 2}', 'AXIS_INDEX = {"x": 0, "y": 1, "z": 0}')],
        "set_force_axis('z')",
    ),
    "integral not reset by set_force_axis": (
        force_control.check_force_axis,
        [
            (
                "        self.force_integral = np.zeros(6)\n        self.in_contact = False\n"
                "        self._approach_point = None\n\n    def _orientation_error",
                "        self.in_contact = False\n        self._approach_point = None\n\n    def _orientation_error",
            )
        ],
        "set_force_axis('x')",
    ),
    "one torque limit of 100 N·m for every joint": (
        force_control.check_compute_torques,
        [("return np.clip(tau, self.tau_min, self.tau_max)", "return np.clip(tau, -100.0, 100.0)")],
        "within actuator_ctrlrange",
    ),
    "orientation error zeroed (the lab text)": (
        force_control.check_compute_torques,
        [
            (
                "np.concatenate([x_des - x_cur, self._orientation_error(quat_des)])",
                "np.concatenate([x_des - x_cur, np.zeros(3)])",
            )
        ],
        "holds position and orientation",
    ),
    "orientation error reversed": (
        force_control.check_compute_torques,
        [
            (
                "mujoco.mju_subQuat(err_local, np.asarray(quat_des, dtype=float), quat_cur)",
                "mujoco.mju_subQuat(err_local, quat_cur, np.asarray(quat_des, dtype=float))",
            )
        ],
        "holds position and orientation",
    ),
    "integral winds up in free air (no gate, no clamp)": (
        force_control.check_compute_torques,
        [
            ("        if self.in_contact:\n", "        if True:\n"),
            (INTEGRAL_UPDATE, "self.force_integral = self.force_integral + F_error * dt"),
        ],
        "no windup in free air",
    ),
    "integral never accumulates (= instead of +=)": (
        force_control.check_compute_torques,
        [(INTEGRAL_UPDATE, "self.force_integral = np.clip(F_error * dt, -limit, limit)")],
        "takes up an unmodelled load",
    ),
    "contact never detected (signed force, pushing reads < 0)": (
        force_control.check_compute_torques,
        [
            (
                "f_selected = np.linalg.norm(self.S_f @ F_measured)",
                "f_selected = float(np.sum(self.S_f @ F_measured))",
            )
        ],
        "takes up an unmodelled load",
    ),
}


@pytest.mark.parametrize("bug", CONTROLLER_BUGS)
def test_controller_bugs_fail(reference, capsys, bug):
    check, replacements, failing_check = CONTROLLER_BUGS[bug]
    module = _mutant(reference, "force_controller", *replacements)
    failed = _failed_lines(check, module.ForceController, capsys=capsys)
    assert failing_check in failed, failed


RUN_BUGS = {
    "force_z is the x component": (
        'history["force_z"].append(controller.get_measured_force()[2])',
        'history["force_z"].append(controller.get_measured_force()[0])',
    ),
    "returns a list, not a dict": (
        "return {key: np.array(values) for key, values in history.items()}",
        "return list(history.values())",
    ),
    "records the set-point instead of the tip": (
        'history["z"].append(data.xpos[controller.ee_body_id][2])',
        'history["z"].append(x_des[2])',
    ),
    "records every other step": (
        ("    for _ in range(int(round(duration / dt))):", "    for step in range(int(round(duration / dt))):"),
        (
            '        mujoco.mj_step(model, data)\n        history["time"]',
            '        mujoco.mj_step(model, data)\n        if step % 2:\n            continue\n        history["time"]',
        ),
    ),
}


@pytest.mark.parametrize("bug", RUN_BUGS)
def test_run_force_control_bugs_fail(reference, capsys, bug):
    replacements = RUN_BUGS[bug]
    module = _mutant(
        reference, "force_controller", *(replacements if isinstance(replacements[0], tuple) else [replacements])
    )
    failed = _failed_lines(
        force_control.check_run_force_control, module.ForceController, module.run_force_control, capsys=capsys
    )
    assert "run_force_control" in failed, failed


def test_a_stub_raises_not_implemented(reference, capsys):
    class Stub(reference["force_controller"].ForceController):
        def get_measured_force(self):
            raise NotImplementedError()

    with pytest.raises(NotImplementedError, match="not implemented yet"):  # one line that names the stub
        force_control.check_measured_force(Stub)
    with pytest.raises(SelfCheckFailed):  # the same exception, for code that catches self-check failures
        force_control.check_measured_force(Stub)
    assert "FAIL" not in capsys.readouterr().out  # no list of failed checks for code not written yet


def test_a_real_failure_is_not_reported_as_a_stub(reference):
    replacement, _ = SENSOR_BUGS["sign flipped"]
    module = _mutant(reference, "force_controller", (SENSOR_CALL, replacement))
    with pytest.raises(SelfCheckFailed) as caught:
        force_control.run_all(module.ForceController)
    assert not isinstance(caught.value, NotImplementedError)


# ---------------------------------------------------------------- surface_following


def test_surface_following_passes_on_the_reference(reference, capsys):
    surface_following.run_all(
        reference["surface_following"].surface_following, reference["force_controller"].ForceController
    )
    assert "all 5 self-checks passed" in capsys.readouterr().out


def test_a_staircase_of_set_points_is_accepted(reference, capsys):
    """Holding each waypoint (the lab text's way) lags, but it is not a tracking bug."""
    module = _mutant(
        reference,
        "surface_following",
        ("step(start + (end - start) * k / steps_per_point)", "step(end)"),
    )
    surface_following.run_all(module.surface_following, reference["force_controller"].ForceController)
    assert "[FAIL]" not in capsys.readouterr().out


SURFACE_BUGS = {
    "F_normal pulls instead of pushing": (
        (
            "F_des = np.array([0.0, 0.0, -float(F_normal), 0.0, 0.0, 0.0])",
            "F_des = np.array([0.0, 0.0, float(F_normal), 0.0, 0.0, 0.0])",
        ),
        "touches the table and keeps contact",
    ),
    "force_z is the x component": (
        ("force_z = controller.get_measured_force()[2]", "force_z = controller.get_measured_force()[0]"),
        "presses with about F_normal",
    ),
    "records the set-point instead of the tip": (
        ("p_tip = data.xpos[controller.ee_body_id]", "p_tip = x_des"),
        "one row per step",
    ),
    "a key missing": (
        (
            'history = {"time": [], "x": [], "y": [], "z": [], "force_z": []}',
            'history = {"time": [], "x": [], "y": [], "z": []}',
        ),
        "returns time, x, y, z, force_z",
    ),
    "records only the path, not the approach": (
        (
            "    steps_per_point = max(1, int(round(time_per_point / dt)))\n",
            "    steps_per_point = max(1, int(round(time_per_point / dt)))\n"
            "    for column in history.values():\n        column.clear()\n",
        ),
        "one row per step",
    ),
}


@pytest.mark.parametrize("bug", SURFACE_BUGS)
def test_surface_following_bugs_fail(reference, capsys, bug):
    replacement, failing_check = SURFACE_BUGS[bug]
    module = _mutant(reference, "surface_following", replacement)
    failed = _failed_lines(
        surface_following.run_all,
        module.surface_following,
        reference["force_controller"].ForceController,
        capsys=capsys,
    )
    assert failing_check in failed, failed


# ---------------------------------------------------------------- analysis

GOOD_ANSWERS = {
    "q1_gains": [500.0, 50.0, 100.0, 10.0],
    "q1_deflection": 0.01001,
    "q2_gains_soft": [200.0, 20.0, 40.0, 4.0],
    "q2_gains_stiff": [2000.0, 200.0, 100.0, 10.0],
    "q2_steady_force_soft": 4.087,
    "q2_steady_force_stiff": 39.51,
    "q2_peak_force_soft": 256.0,
    "q2_peak_force_stiff": 2080.0,
    "q3_force": 10.0,
    "q3_steady_state_error": 2.758e-05,
    "q3_settling_time": 0.02,
    "q4_error_with_integral": 0.0006204,
    "q4_error_without_integral": 2.009,
    "q5_stiffness_doubled": "halves",
    "q5_unknown_surface_height": "force",
}


def _notebook(path: Path, *sources: str, metadata: dict | None = None) -> Path:
    cells = [{"cell_type": "markdown", "id": "intro", "metadata": {}, "source": "# 06"}]
    for i, source in enumerate(sources):
        cells.append(
            {
                "cell_type": "code",
                "id": f"c{i}",
                "metadata": dict(metadata or {}),
                "source": source,
                "outputs": [],
                "execution_count": None,
            }
        )
    path.write_text(json.dumps({"cells": cells, "metadata": {}, "nbformat": 4, "nbformat_minor": 5}))
    return path


def _answers_source(answers: dict | str) -> str:
    body = answers if isinstance(answers, str) else "ANSWERS = " + repr(answers)
    return "# forcelab: answers\n" + body + "\n"


def test_the_source_notebook_answers_pass(capsys):
    answers = analysis.read_answers(SOURCE_06)
    assert set(answers) == set(analysis.KEYS)
    analysis.run_all(SOURCE_06)
    assert "[FAIL]" not in capsys.readouterr().out


def test_read_answers_reads_a_literal(tmp_path):
    path = _notebook(tmp_path / "06_analysis.ipynb", "x = 1", _answers_source(GOOD_ANSWERS))
    assert analysis.read_answers(path) == GOOD_ANSWERS


def test_read_answers_finds_the_cell_by_its_metadata(tmp_path):
    path = _notebook(tmp_path / "a.ipynb", "ANSWERS = " + repr(GOOD_ANSWERS), metadata={"forcelab": {"answers": True}})
    assert analysis.read_answers(path) == GOOD_ANSWERS


@pytest.mark.parametrize(
    ("sources", "reason"),
    [
        (["x = 1"], "no answer cell"),
        (["# forcelab: answers\n# YOUR CODE HERE\nraise NotImplementedError()"], "does not assign ANSWERS"),
        (["# forcelab: answers\nq = 0.01\nANSWERS = {'q1_deflection': q}"], "plain dict"),
        (["# forcelab: answers\nANSWERS = {'q3_force': float(10)}"], "plain dict"),
        (["# forcelab: answers\nANSWERS = {'q1_gains': [1, 2,"], "not valid Python"),
        (["# forcelab: answers\nANSWERS = [1, 2]"], "not a dict"),
    ],
)
def test_read_answers_explains_what_is_wrong(tmp_path, sources, reason):
    path = _notebook(tmp_path / "06_analysis.ipynb", *sources)
    with pytest.raises(ValueError, match=reason):
        analysis.read_answers(path)


def test_read_answers_missing_file(tmp_path):
    with pytest.raises(ValueError, match="save the notebook"):
        analysis.read_answers(tmp_path / "nope.ipynb")


WRONG_ANSWERS = {
    "a number as a string": ({"q1_deflection": "0.01001"}, "q1"),
    "a missing key": ({"q4_error_with_integral": None}, "exactly the expected keys"),
    "a misspelt key": ({"q3_settling_tme": 0.02, "q3_settling_time": None}, "exactly the expected keys"),
    "three gains": ({"q1_gains": [500.0, 50.0, 100.0]}, "q1"),
    "K_pos out of range": ({"q2_gains_stiff": [5000.0, 200.0, 100.0, 10.0]}, "q2"),
    "soft stiffer than stiff": ({"q2_gains_soft": [2500.0, 20.0, 40.0, 4.0]}, "q2"),
    "a bool for a number": ({"q4_error_without_integral": True}, "q4"),
    "set-point out of range": ({"q3_force": 25.0}, "q3"),
    "deflection in mm": ({"q1_deflection": 10.01}, "q1"),
    "a choice in capitals": ({"q5_stiffness_doubled": "Halves"}, "q5"),
    "a choice that is not offered": ({"q5_unknown_surface_height": "both"}, "q5"),
}


@pytest.mark.parametrize("bug", WRONG_ANSWERS)
def test_wrong_answers_fail(tmp_path, capsys, bug):
    change, failing_check = WRONG_ANSWERS[bug]
    answers = dict(GOOD_ANSWERS)
    for key, value in change.items():
        if value is None:
            answers.pop(key)
        else:
            answers[key] = value
    path = _notebook(tmp_path / "06_analysis.ipynb", _answers_source(answers))
    failed = _failed_lines(analysis.run_all, path, capsys=capsys)
    assert failing_check in failed, failed


def test_the_release_stub_fails_with_a_reason(tmp_path, capsys):
    path = _notebook(
        tmp_path / "06_analysis.ipynb", "# forcelab: answers\n# YOUR CODE HERE\nraise NotImplementedError()"
    )
    with pytest.raises(SelfCheckFailed):
        analysis.run_all(path)
    assert "does not assign ANSWERS" in capsys.readouterr().out


def test_two_answers_cells_fail(tmp_path, capsys):
    path = _notebook(tmp_path / "06_analysis.ipynb", _answers_source(GOOD_ANSWERS), _answers_source(GOOD_ANSWERS))
    with pytest.raises(SelfCheckFailed):
        analysis.run_all(path)
    assert "found 2 answers cells" in capsys.readouterr().out


def test_a_leftover_raise_fails(tmp_path, capsys):
    path = _notebook(tmp_path / "06_analysis.ipynb", _answers_source(GOOD_ANSWERS) + "raise NotImplementedError()\n")
    with pytest.raises(SelfCheckFailed):
        analysis.run_all(path)
    assert "still raises NotImplementedError" in capsys.readouterr().out


def test_check_earlier_code(reference, capsys):
    lab = experiments.Lab.from_namespace(
        {**vars(reference["impedance_controller"]), **vars(reference["force_controller"])}
    )
    analysis.check_earlier_code(lab)
    assert "[FAIL]" not in capsys.readouterr().out

    class Stub(reference["impedance_controller"].ImpedanceController):
        def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
            raise NotImplementedError()

    lab.ImpedanceController = Stub
    with pytest.raises(NotImplementedError):
        analysis.check_earlier_code(lab)


def test_selfchecks_are_fast(reference):
    """Each public check runs well under a second (the notebooks call them after every edit)."""
    import time

    module = reference["force_controller"]
    for check, args in (
        (force_control.check_measured_force, (module.ForceController,)),
        (force_control.check_force_axis, (module.ForceController,)),
        (force_control.check_compute_torques, (module.ForceController,)),
        (force_control.check_run_force_control, (module.ForceController, module.run_force_control)),
        (surface_following.run_all, (reference["surface_following"].surface_following, module.ForceController)),
    ):
        with contextlib.redirect_stdout(None):
            start = time.perf_counter()
            check(*args)
            assert time.perf_counter() - start < 2.0, check.__name__  # generous for slow CI machines
