"""A subclass of the stand-in ForceController behaves as the same subclass of the reference one.

Extensions 09 and 10 subclass the student's own core ``ForceController``. When that part fails the core
lab's checks (or is missing) and an extension falls short on it, the grader grades the extension again
on the reference ForceController, which answers from the grader's process
(``grader.sandbox.ReferenceService``) while the student's subclass runs on top of it in the student's
process, and keeps the better of the two grades (``Part.only_when_short`` in the manifest). Its
attributes live in the student's process and travel both ways at each call; a method the subclass
overrides is what the reference calls too (a call back into the student's process).

Everything runs through the real sandbox: a confined student process, the grader's reference.
"""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import numpy as np
import pytest
from bank import extensions_ii

from forcelab import export, manifest, scene
from forcelab.runtime import harness
from grader import grade, reference, submission
from grader import substitutes as substitutes_for
from grader.runner import run_criterion
from grader.sandbox import Sandbox

ROOT = Path(__file__).resolve().parents[1]
SOLUTIONS = ROOT / "solutions"
RELEASE = ROOT / "notebooks" / "release" / manifest.LAB07.name
EXTENSIONS = manifest.LAB07_EXTENSIONS
API = {"__init__", "compute_torques", "get_measured_force", "set_force_axis"}
PRESSED = np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0])  # [N, N·m] what the probe's override reports (3 N, pushing)
INTEGRAL_START = 0.05  # [N·s] the force integral the probe sets, in place, before the call

# A student's subclass of their ForceController: its own attribute, an override the reference's law calls,
# a skeleton attribute changed in place, a skeleton helper called through super().
PROBE = """
import numpy as np
from force_controller import ForceController


class Pressing(ForceController):
    def __init__(self, model, data, ee_body_id, sensor_id):
        super().__init__(model, data, ee_body_id, sensor_id)
        self.readings = 0  # this subclass's own attribute

    def get_measured_force(self):
        self.readings += 1
        return np.array(PRESSED)

    def _orientation_error(self, quat_des):
        return super()._orientation_error(quat_des)


def probe(model, data):
    controller = Pressing(model, data, model.body("end_effector").id, model.sensor("ee_force").id)
    controller.in_contact = True
    controller.force_integral[2] = INTEGRAL_START
    x_des = data.xpos[controller.ee_body_id] + np.array([0.01, 0.0, -0.02])
    tau = controller.compute_torques(x_des, data.xquat[controller.ee_body_id], np.array([0, 0, -5.0, 0, 0, 0]))
    return np.concatenate([tau, [controller.readings, controller.force_integral[2]]])
""".replace("PRESSED", repr(PRESSED.tolist())).replace("INTEGRAL_START", repr(INTEGRAL_START))


def _probe_on_the_reference(workdir: Path) -> np.ndarray:
    """The probe on the reference ForceController itself, at the state the student's process queries at."""
    namespace = {"ForceController": reference.namespace()["ForceController"]}
    exec(PROBE.replace("from force_controller import ForceController\n", ""), namespace)  # noqa: S102
    model = scene.load_model(None)
    home = harness.Harness(str(workdir), None)._state(model, model.key(scene.HOME_KEY).qpos)
    return namespace["probe"](model, home)


def test_the_stand_in_offers_every_helper_of_the_release_skeleton():
    tree = ast.parse(export.module_sources(RELEASE)["force_controller"])
    skeleton = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == "ForceController")
    methods = {node.name for node in skeleton.body if isinstance(node, ast.FunctionDef)}
    assert set(harness.FORCE_CONTROLLER_HELPERS) == methods - API


def test_a_subclass_of_the_stand_in_computes_the_torques_the_same_subclass_of_the_reference_does(tmp_path):
    stand_in = substitutes_for.for_parts({"ForceController"}, EXTENSIONS)
    with Sandbox({"force_estimation": [PROBE]}, stand_in) as sandbox:
        answer = sandbox.request({"op": "call", "function": "probe", "items": [{"args": []}]}, timeout=30.0)
    result = answer["results"][0]
    assert "value" in result, result
    on_stand_in, on_reference = np.asarray(result["value"]), _probe_on_the_reference(tmp_path)
    tau_stand_in, tau_reference = on_stand_in[:-2], on_reference[:-2]
    assert np.allclose(tau_stand_in, tau_reference, atol=1e-9), (tau_stand_in, tau_reference)
    readings, integral = on_stand_in[-2:]
    assert readings >= 1, "the reference's law did not read the force through the subclass's override"
    assert readings == on_reference[-2]
    assert integral == pytest.approx(on_reference[-1]) and integral != INTEGRAL_START  # changed there, seen here


def test_an_override_that_raises_is_named_in_the_message():
    broken = PROBE.replace("        self.readings += 1\n", "        self.readings += 1\n        1 / 0\n")
    stand_in = substitutes_for.for_parts({"ForceController"}, EXTENSIONS)
    with Sandbox({"force_estimation": [broken]}, stand_in) as sandbox:
        answer = sandbox.request({"op": "call", "function": "probe", "items": [{"args": []}]}, timeout=30.0)
    error = answer["results"][0].get("error", "")
    assert "Pressing.get_measured_force" in error and "ZeroDivisionError" in error, error


def _submission(root: Path, core_force_controller: str | None, patches=()) -> str:
    """The reference extensions 09 and 10 (with ``patches``) beside a core lab with the given force_controller."""
    core, extension = root / manifest.LAB07.name, root / EXTENSIONS.name
    core.mkdir(parents=True)
    extension.mkdir()
    shutil.copyfile(SOLUTIONS / "impedance_controller.py", core / "impedance_controller.py")
    if core_force_controller is not None:
        (core / "force_controller.py").write_text(core_force_controller, encoding="utf-8")
    for module in ("force_estimation", "multi_contact"):
        text = (SOLUTIONS / f"{module}.py").read_text(encoding="utf-8")
        for name, old, new in patches:
            if name == module:
                assert text.count(old) == 1, old
                text = text.replace(old, new)
        (extension / f"{module}.py").write_text(text, encoding="utf-8")
    return str(extension)


@pytest.mark.slow
@pytest.mark.parametrize("core", ["the release's stub", "no force_controller.py"])
def test_the_extensions_beside_a_core_force_controller_that_does_not_work_score_full_marks(tmp_path, core):
    text = export.module_sources(RELEASE)["force_controller"] if core == "the release's stub" else None
    result = grade.grade(submission.load(_submission(tmp_path, text))).as_dict()["criteria"]
    for name in ("sensorless_force", "multi_contact"):
        lost = [f"{c['name']}: {c['message'][:200]}" for c in result[name]["checks"] if c["score"] < c["max"]]
        assert result[name]["score"] == EXTENSIONS.points[name], lost
        assert any("graded again on the reference ForceController" in note for note in result[name]["notes"])
    assert result["admittance"]["score"] == 0 and result["variable_impedance"]["score"] == 0  # not handed in


@pytest.mark.slow
def test_the_stand_in_never_lowers_a_grade(tmp_path):
    """An extension short on its own bug, whose subclass calls a helper of its own base, beside a core that fails
    a core check: graded again on the stand-in it loses more (the stand-in lacks that helper), so the grade on
    the student's own ForceController is the one given, with no stand-in note."""
    core = (SOLUTIONS / "force_controller.py").read_text(encoding="utf-8")
    integral = "self.force_integral = np.clip(self.force_integral + F_error * dt, -limit, limit)"
    assert core.count(integral) == 1
    core = core.replace(integral, "self.force_integral = np.clip(F_error * dt, -limit, limit)")  # never accumulates
    core += "\n\nForceController._tilt_error = ForceController._orientation_error  # a helper of this student's own\n"
    stiff_tilt = next(v for v in extensions_ii.VARIANTS if v.name == "no_rotational_compliance").patches
    own_helper = (("multi_contact", "self._orientation_error(quat_des)", "self._tilt_error(quat_des)"),)
    handed_in = submission.load(_submission(tmp_path, core, stiff_tilt + own_helper))
    result = grade.grade(handed_in, criteria=("multi_contact",)).as_dict()["criteria"]["multi_contact"]
    on_own_base = 10.0  # the stiff tilt's grade (tests/test_bank_extensions_ii.py): its presses fail, the rest holds
    assert result["score"] == on_own_base, [(c["name"], c["score"]) for c in result["checks"]]
    assert not any("graded again" in note for note in result["notes"])
    # not vacuous: the core's ForceController fails its checks, and the stand-in's grade is lower
    with_core = submission.with_core_lab(handed_in)
    assert grade.core_parts_failed(with_core, EXTENSIONS, when_short=True)[0] == {"ForceController"}
    stand_ins = substitutes_for.for_parts({"ForceController"}, EXTENSIONS)
    with Sandbox(with_core.modules_for(EXTENSIONS.criterion("multi_contact").loads), stand_ins) as sandbox:
        on_stand_in, _ = run_criterion("multi_contact", 25.0, grade.checks_of("multi_contact", EXTENSIONS), sandbox)
    assert on_stand_in.score < on_own_base, on_stand_in.score


def test_an_override_and_the_stand_in_calling_each_other_endlessly_are_stopped_with_a_message():
    endless = PROBE.replace(
        "        self.readings += 1\n",
        "        self.readings += 1\n"
        "        tip = self.ee_body_id\n"
        "        self.compute_torques(self.data.xpos[tip], self.data.xquat[tip], np.zeros(6))\n",
    )
    stand_in = substitutes_for.for_parts({"ForceController"}, EXTENSIONS)
    with Sandbox({"force_estimation": [endless]}, stand_in) as sandbox:
        request = {"op": "call", "function": "probe", "items": [{"args": []}]}
        error = sandbox.request(request, timeout=30.0)["results"][0].get("error", "")
        assert "called each other more than" in error, error
        answer = sandbox.request({"op": "call", "function": "probe", "items": [{"args": []}]}, timeout=30.0)
        assert "error" in answer["results"][0]  # the same process answers the next request
