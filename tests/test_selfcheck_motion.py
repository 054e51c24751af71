"""The public self-checks of notebooks 01-03 pass on the reference code and catch the usual bugs.

Each bug below is one a student (or the lab text) really makes; the test
names the check that must catch it, so a check that stops working is found.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest

import forcelab  # noqa: F401 - first: picks the headless renderer before mujoco is used
from forcelab.selfcheck import impedance, jacobian, sensing
from forcelab.selfcheck._common import SelfCheckFailed

SOLUTIONS = Path(__file__).resolve().parent.parent / "solutions"


def _load_reference():
    spec = importlib.util.spec_from_file_location(
        "reference_impedance_controller", SOLUTIONS / "impedance_controller.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ref = _load_reference()


def failed_checks(run, *args) -> str:
    """Run a self-check entry point that must fail; the SelfCheckFailed message (it lists the failed checks)."""
    with pytest.raises(SelfCheckFailed) as error:
        run(*args)
    return str(error.value)


def passes(run, *args) -> float:
    """Run a self-check entry point that must pass; its wall time [s]."""
    start = time.perf_counter()
    run(*args)
    return time.perf_counter() - start


# ------------------------------------------------------------------------------------------- reference passes


def test_reference_passes_quickly():
    assert passes(sensing.run_all, ref.sensor_wrench_world) < 1.0
    assert passes(jacobian.run_all, ref.compute_jacobian) < 1.0
    assert passes(impedance.check_orientation_error, ref.orientation_error) < 1.0
    assert passes(impedance.check_controller, ref.ImpedanceController) < 1.0
    assert passes(impedance.check_run_impedance_control, ref.run_impedance_control, ref.ImpedanceController) < 1.0
    assert passes(impedance.run_all, ref.ImpedanceController) < 1.0


def test_stubs_stop_with_not_implemented_error():
    """An untouched stub stops the check with NotImplementedError (not a list of failures)."""

    def stub(*args, **kwargs):
        raise NotImplementedError()

    class StubController:
        def __init__(self, model, data, ee_body_id):
            raise NotImplementedError()

    for run, args in (
        (sensing.run_all, (stub,)),
        (jacobian.run_all, (stub,)),
        (impedance.check_orientation_error, (stub,)),
        (impedance.check_controller, (StubController,)),
        (impedance.check_run_impedance_control, (stub, ref.ImpedanceController)),
        (impedance.run_all, (StubController,)),
        (impedance.run_all, (ref.ImpedanceController, stub)),
    ):
        with pytest.raises(NotImplementedError, match="not implemented yet"):
            run(*args)


def test_a_half_written_controller_lists_what_is_missing(capsys):
    class HalfWritten(ref.ImpedanceController):
        def compute_torques(self, *args, **kwargs):
            raise NotImplementedError()

    message = failed_checks(impedance.check_controller, HalfWritten)
    assert "torques at rest on target = gravity compensation" in message
    assert "pose error is zero at the current pose" not in message
    assert "not implemented yet" in message + capsys.readouterr().out


# ------------------------------------------------------------------------------------------- sensor_wrench_world


def _sensor_parts(model, data, sensor_id):
    site = model.sensor_objid[sensor_id]
    probe = model.site_bodyid[site]
    adr = model.sensor_adr[sensor_id]
    R = data.site_xmat[site].reshape(3, 3)
    return site, probe, R, data.sensordata[adr : adr + 3].copy(), data.sensordata[adr + 3 : adr + 6].copy()


def sensor_missing_weight(model, data, sensor_id, ee_body_id):
    wrench = ref.sensor_wrench_world(model, data, sensor_id, ee_body_id)
    _, probe, _, _, _ = _sensor_parts(model, data, sensor_id)
    wrench[:3] -= model.body_subtreemass[probe] * model.opt.gravity
    return wrench


def sensor_in_site_frame(model, data, sensor_id, ee_body_id):
    _, probe, _, s_force, s_torque = _sensor_parts(model, data, sensor_id)
    return np.concatenate([s_force + model.body_subtreemass[probe] * model.opt.gravity, s_torque])


def sensor_sign_flipped(model, data, sensor_id, ee_body_id):
    return -ref.sensor_wrench_world(model, data, sensor_id, ee_body_id)


def sensor_probe_body_mass_only(model, data, sensor_id, ee_body_id):
    wrench = ref.sensor_wrench_world(model, data, sensor_id, ee_body_id)
    _, probe, _, _, _ = _sensor_parts(model, data, sensor_id)
    tip_mass = model.body_subtreemass[probe] - model.body_mass[probe]
    wrench[:3] -= tip_mass * model.opt.gravity
    return wrench


def sensor_torque_about_site(model, data, sensor_id, ee_body_id):
    wrench = ref.sensor_wrench_world(model, data, sensor_id, ee_body_id)
    site = model.sensor_objid[sensor_id]
    wrench[3:] += np.cross(data.xpos[ee_body_id] - data.site_xpos[site], wrench[:3])
    return wrench


def sensor_raw_lab_text(model, data, sensor_id, ee_body_id):
    """The lab text's get_ee_force: the raw force sensor slice, padded to 6."""
    adr, dim = model.sensor_adr[sensor_id], model.sensor_dim[sensor_id]
    wrench = np.zeros(6)
    wrench[:dim] = data.sensordata[adr : adr + dim]
    return wrench


@pytest.mark.parametrize(
    ("bug", "caught_by", "says"),
    [
        (
            sensor_missing_weight,
            "free air reads zero (probe weight removed), at home",
            "did you remove the probe weight",
        ),
        (sensor_missing_weight, "pushing down with 3 N reads f_z = -3 N", "+1.41"),
        (sensor_in_site_frame, "an external push reads its negative, world axes", "sensor frame"),
        (sensor_sign_flipped, "an external push reads its negative", "sign is flipped"),
        (sensor_probe_body_mass_only, "free air reads zero", "subtree"),
        (sensor_torque_about_site, "torque is about the tip", "about the sensor site"),
        (sensor_raw_lab_text, "free air reads zero", "raw reading"),
        (sensor_raw_lab_text, "pressing on the table reads f_z < 0", "f_z"),
    ],
)
def test_sensing_catches(bug, caught_by, says, capsys):
    assert caught_by in failed_checks(sensing.run_all, bug)
    assert says in capsys.readouterr().out


# ------------------------------------------------------------------------------------------- compute_jacobian


def jacobian_rows_swapped(model, data, body_id):
    J = ref.compute_jacobian(model, data, body_id)
    return np.vstack([J[3:], J[:3]])


def jacobian_transposed(model, data, body_id):
    return ref.compute_jacobian(model, data, body_id).T


def jacobian_of_flange(model, data, body_id):
    """The Jacobian of link7's origin (the flange) whatever body is asked for."""
    return ref.compute_jacobian(model, data, model.body("link7").id)


def jacobian_at_centre_of_mass(model, data, body_id):
    jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBodyCom(model, data, jac_pos, jac_rot, body_id)
    return np.vstack([jac_pos, jac_rot])


def jacobian_angular_sign(model, data, body_id):
    J = ref.compute_jacobian(model, data, body_id)
    J[3:] *= -1
    return J


_first_jacobian = {}


def jacobian_computed_once(model, data, body_id):
    key = (id(model), body_id)
    if key not in _first_jacobian:
        _first_jacobian[key] = ref.compute_jacobian(model, data, body_id)
    return _first_jacobian[key]


@pytest.mark.parametrize(
    ("bug", "caught_by", "says"),
    [
        (jacobian_rows_swapped, "rows 0-2: tip velocity per joint velocity, at home", "put the linear rows first"),
        (jacobian_transposed, "shape (6, nv)", "transposed"),
        (jacobian_of_flange, "rows 0-2: tip velocity per joint velocity, at home", "'link7'"),
        (jacobian_at_centre_of_mass, "uses body_id", "centre of mass"),
        (jacobian_angular_sign, "rows 3-5: angular velocity, world axes, at home", "wrong sign"),
        (jacobian_computed_once, "follows the arm when it moves", "did not change"),
    ],
)
def test_jacobian_catches(bug, caught_by, says, capsys):
    _first_jacobian.clear()
    assert caught_by in failed_checks(jacobian.run_all, bug)
    assert says in capsys.readouterr().out


# ------------------------------------------------------------------------------------------- orientation_error


def _quat_mul(a, b):
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out


def _conj(q):
    q = np.array(q, dtype=float)
    q[1:] *= -1
    return q


def orientation_lab_text(quat_des, quat_cur):
    """The lab text's small-angle error with np.sign(w)."""
    quat_err = _quat_mul(quat_des, _conj(quat_cur))
    return 2 * quat_err[1:] * np.sign(quat_err[0])


def orientation_body_axes(quat_des, quat_cur):
    quat_err = _quat_mul(_conj(quat_cur), quat_des)
    if quat_err[0] < 0:
        quat_err = -quat_err
    return 2 * quat_err[1:]


def orientation_no_double_cover(quat_des, quat_cur):
    quat_err = _quat_mul(quat_des, _conj(quat_cur))
    return 2 * quat_err[1:]


def orientation_reversed(quat_des, quat_cur):
    return ref.orientation_error(quat_cur, quat_des)


@pytest.mark.parametrize(
    ("bug", "caught_by", "says"),
    [
        (orientation_lab_text, "a half turn (w = 0) is not zero", "np.sign(0)"),
        (orientation_body_axes, "world axes, tilted axis", "tip's own axes"),
        (orientation_no_double_cover, "q and -q give the same error", "w < 0"),
        (orientation_reversed, "+0.3 rad about world z at home", "sign is flipped"),
    ],
)
def test_orientation_error_catches(bug, caught_by, says, capsys):
    assert caught_by in failed_checks(impedance.check_orientation_error, bug)
    assert says in capsys.readouterr().out


# ------------------------------------------------------------------------------------------- ImpedanceController


class PoseErrorSignFlipped(ref.ImpedanceController):
    def compute_pose_error(self, x_des, quat_des):
        return -super().compute_pose_error(x_des, quat_des)


class ZeroPosture(ref.ImpedanceController):
    def __init__(self, model, data, ee_body_id):
        super().__init__(model, data, ee_body_id)
        self.q_null = np.zeros(model.nv)  # the lab text's q_null


class StartPosture(ref.ImpedanceController):
    def __init__(self, model, data, ee_body_id):
        super().__init__(model, data, ee_body_id)
        self.q_null = data.qpos.copy()


class ClipAt100(ref.ImpedanceController):
    def __init__(self, model, data, ee_body_id):
        super().__init__(model, data, ee_body_id)
        self.tau_min, self.tau_max = -100.0 * np.ones(model.nu), 100.0 * np.ones(model.nu)  # the lab text's clip


class ClipAt12(ref.ImpedanceController):
    def __init__(self, model, data, ee_body_id):
        super().__init__(model, data, ee_body_id)
        self.tau_min, self.tau_max = -12.0 * np.ones(model.nu), 12.0 * np.ones(model.nu)


class NoGravityCompensation(ref.ImpedanceController):
    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        tau = super().compute_torques(x_des, quat_des, xdot_des, F_ext) - self.data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)


class KinematicProjector(ref.ImpedanceController):
    """The lab text's nullspace term N = I - pinv(J) J (not dynamically consistent)."""

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        xdot_des = np.zeros(6) if xdot_des is None else xdot_des
        J = ref.compute_jacobian(self.model, self.data, self.ee_body_id)
        F = self.K @ self.compute_pose_error(x_des, quat_des) + self.D @ self.compute_velocity_error(xdot_des)
        N = np.eye(self.model.nv) - np.linalg.pinv(J) @ J
        tau_null = N @ (self.K_null @ (self.q_null - self.data.qpos) - self.D_null @ self.data.qvel)
        return np.clip(J.T @ F + tau_null + self.data.qfrc_bias, self.tau_min, self.tau_max)


class DampingSignFlipped(ref.ImpedanceController):
    def compute_velocity_error(self, xdot_des):
        return -super().compute_velocity_error(xdot_des)


class NoPosture(ref.ImpedanceController):
    def __init__(self, model, data, ee_body_id):
        super().__init__(model, data, ee_body_id)
        self.K_null = np.zeros((model.nv, model.nv))
        self.D_null = np.zeros((model.nv, model.nv))


@pytest.mark.parametrize(
    ("bug", "caught_by", "says"),
    [
        (PoseErrorSignFlipped, "pose error: desired 1 cm above reads +1 cm in z", "x_des - x"),
        (PoseErrorSignFlipped, "spring: 1 cm below the set-point pulls up", "away from the set-point"),
        (ZeroPosture, "q_null is the home keyframe", "all zeros"),
        (StartPosture, "q_null is the home keyframe", "started in"),
        (ClipAt100, "torques within each motor's ctrlrange", "its own range"),
        (ClipAt12, "torques within each motor's ctrlrange", "not to one number"),
        (NoGravityCompensation, "torques at rest on target = gravity compensation", "qfrc_bias"),
        (KinematicProjector, "posture torque pulls the elbow back, not the tip", "dynamically consistent"),
        (DampingSignFlipped, "damper: opposes the tip's velocity", "wrong sign"),
        (NoPosture, "posture torque pulls the elbow back", "pull it back"),
    ],
)
def test_controller_catches(bug, caught_by, says, capsys):
    assert caught_by in failed_checks(impedance.check_controller, bug)
    assert says in capsys.readouterr().out


def test_controller_checks_do_not_trust_a_wrong_jacobian(capsys):
    """run_all looks up compute_jacobian where the class was defined and says so when it is wrong."""
    namespace = {"np": np, "compute_jacobian": jacobian_rows_swapped}
    exec(  # a class defined in a namespace whose compute_jacobian is wrong, as in a student's kernel
        "class Controller(Base):\n    def compute_torques(self, *args, **kwargs):\n"
        "        return Base.compute_torques(self, *args, **kwargs)\n",
        namespace | {"Base": ref.ImpedanceController},
        namespace,
    )
    assert "compute_jacobian (notebook 02) is right" in failed_checks(
        impedance.check_controller, namespace["Controller"]
    )


# ------------------------------------------------------------------------------------------- run_impedance_control


def run_recording_raw_sensor(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    history = ref.run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point, dt)
    model, data = controller.model, controller.data
    adr = model.sensor_adr[model.sensor("ee_force").id]
    history["force"] = np.tile(data.sensordata[adr : adr + 3], (len(history["time"]), 1))
    return history


def run_without_applying(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    model, data = controller.model, controller.data
    history = {"time": [], "x": [], "x_des": [], "force": [], "torque": []}
    for x_des in x_trajectory:
        for _ in range(int(round(duration_per_point / dt))):
            tau = controller.compute_torques(x_des, quat_fixed)
            mujoco.mj_step(model, data)  # forgot data.ctrl[:] = tau
            history["time"].append(data.time)
            history["x"].append(data.xpos[controller.ee_body_id].copy())
            history["x_des"].append(np.array(x_des))
            history["force"].append(np.zeros(3))
            history["torque"].append(tau)
    return {key: np.array(value) for key, value in history.items()}


def run_one_waypoint_too_few(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    return ref.run_impedance_control(controller, x_trajectory[:-1], quat_fixed, duration_per_point, dt)


@pytest.mark.parametrize(
    ("bug", "says"),
    [
        (run_recording_raw_sensor, "weight removed"),
        (run_without_applying, "data.ctrl"),
        (run_one_waypoint_too_few, "mj_step calls"),
    ],
)
def test_run_impedance_control_catches(bug, says, capsys):
    failed_checks(impedance.check_run_impedance_control, bug, ref.ImpedanceController)
    assert says in capsys.readouterr().out


def test_run_all_finds_the_notebook_functions():
    """run_all(ImpedanceController) also checks orientation_error and run_impedance_control of the same namespace."""
    message = failed_checks(impedance.run_all, ref.ImpedanceController, orientation_lab_text)
    assert "a half turn (w = 0) is not zero" in message
    message = failed_checks(impedance.run_all, ref.ImpedanceController, None, run_without_applying)
    assert "run_impedance_control" in message
