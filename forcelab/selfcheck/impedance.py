"""Public self-checks of notebook 03: ``orientation_error``, ``ImpedanceController``, ``run_impedance_control``.

The controller checks are static: the arm is put in a known state (at rest,
or moving with a known joint velocity), the controller is asked for one
torque vector, and the torque is read back as the force it makes at the tip.
With J the tip Jacobian and M the joint inertia, the task-space force a
torque produces (beyond gravity compensation) is

    F = Lambda J M^-1 (tau - qfrc_bias),   Lambda = (J M^-1 J^T)^-1,

which is also the force the arm would push with if the tip were held still.
J comes from finite differences (``forcelab.selfcheck.jacobian``), so a bug in
the student's Jacobian does not hide a bug in the controller.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from forcelab import experiments, scene, sim
from forcelab.selfcheck._common import Report, as_float_array, stop_if_not_implemented
from forcelab.selfcheck.jacobian import OTHER_POSTURE, finite_difference_jacobian, posture

START_OFFSET = (0.05,) * 7  # [rad] a start posture that is not the home keyframe
ANGLE_TOLERANCE = 0.02  # [-] relative: a small-angle approximation of the rotation vector passes
_ATOL = 1e-6


# ---------------------------------------------------------------------------------------------- helpers


def _quat_about_world(axis, angle: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of a rotation by ``angle`` [rad] about the world ``axis``."""
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, np.asarray(axis, dtype=float) / np.linalg.norm(axis), float(angle))
    return quat


def _turned(quat_cur, axis, angle) -> np.ndarray:
    """``quat_cur`` turned further by ``angle`` about the world ``axis``."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, _quat_about_world(axis, angle), np.asarray(quat_cur, dtype=float))
    return out


def _fmt(vector, digits: int = 3) -> str:
    return "(" + ", ".join(f"{v:+.{digits}f}" for v in np.asarray(vector, dtype=float)) + ")"


def _task_force(model, data, tau) -> np.ndarray:
    """(6,) [N, N·m] the tip wrench that ``tau`` (nu,) makes beyond gravity compensation (see module docstring)."""
    J = finite_difference_jacobian(model, data, model.body(scene.EE_BODY).id)
    J_Minv = np.zeros_like(J)
    mujoco.mj_solveM(model, data, J_Minv, J)
    Lambda = np.linalg.inv(J_Minv @ J.T)
    return Lambda @ (J_Minv @ (np.asarray(tau, dtype=float) - data.qfrc_bias))


@functools.lru_cache(maxsize=1)
def _nullspace_offset() -> tuple[float, ...]:
    return tuple(experiments.nullspace_offset(0.3))


def _controller(ImpedanceController, qpos_offset=None, qvel=None):
    model, data = posture(qpos_offset)
    if qvel is not None:
        data.qvel[:] = qvel
        mujoco.mj_forward(model, data)
    ee = model.body(scene.EE_BODY).id
    return ImpedanceController(model, data, ee), model, data, ee


def _torques(controller, x_des, quat_des) -> np.ndarray:
    tau = controller.compute_torques(np.asarray(x_des, dtype=float), np.asarray(quat_des, dtype=float))
    return as_float_array(tau, (controller.model.nu,), "compute_torques(...)")


def _orientation(orientation_error, quat_des, quat_cur) -> np.ndarray:
    value = orientation_error(np.array(quat_des, dtype=float), np.array(quat_cur, dtype=float))
    return as_float_array(value, (3,), "orientation_error(...)")


def _angle_close(returned, expected) -> bool:
    scale = max(np.linalg.norm(expected), 1e-3)
    return bool(np.linalg.norm(returned - expected) <= ANGLE_TOLERANCE * scale + 1e-9)


# ---------------------------------------------------------------------------------------------- orientation_error


def _check_orientation_zero(orientation_error):
    model, data = posture(OTHER_POSTURE)
    quat = data.xquat[model.body(scene.EE_BODY).id].copy()
    for quat_des, what in ((quat, "q"), (-quat, "-q")):
        error = _orientation(orientation_error, quat_des, quat)
        if np.linalg.norm(error) > _ATOL:
            hint = ""
            if what == "-q":
                hint = ": q and -q are the same orientation (the double cover); take the short way, w >= 0"
            return (
                False,
                f"desired = {what}, current = q should give a zero error; you returned {_fmt(error)} rad{hint}",
            )
    return True, ""


def _check_orientation_world_z(orientation_error):
    model, data = posture()
    quat_cur = data.xquat[model.body(scene.EE_BODY).id].copy()
    angle = 0.3  # [rad]
    error = _orientation(orientation_error, _turned(quat_cur, (0, 0, 1), angle), quat_cur)
    expected = np.array([0.0, 0.0, angle])
    if _angle_close(error, expected):
        return True, ""
    hint = ""
    if _angle_close(error, -expected):
        hint = (
            ": the sign is flipped (at home the tip's z axis points down, so body axes flip it too): the error must "
            "turn the current orientation into the desired one, in world axes, q_err = q_des * conj(q_cur)"
        )
    return False, (
        f"desired = the home orientation turned by +{angle} rad about world z: expected {_fmt(expected)} rad, "
        f"you returned {_fmt(error)} rad{hint}"
    )


def _check_orientation_tilted(orientation_error):
    """A rotation about a tilted world axis, from a generic orientation: world axes, not body axes."""
    model, data = posture(OTHER_POSTURE)
    ee = model.body(scene.EE_BODY).id
    quat_cur = data.xquat[ee].copy()
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    angle = 0.2  # [rad]
    error = _orientation(orientation_error, _turned(quat_cur, axis, angle), quat_cur)
    expected = angle * axis
    if _angle_close(error, expected):
        return True, ""
    R = data.xmat[ee].reshape(3, 3)
    hint = ""
    if _angle_close(error, R.T @ expected):
        hint = ": that is the error in the tip's own axes; the controller's J^T F needs world axes"
    elif _angle_close(error, -expected):
        hint = ": the sign is flipped"
    elif _angle_close(error, expected[[1, 2, 0]]) or _angle_close(error, 2 * expected):
        hint = ": MuJoCo quaternions are [w, x, y, z], w first"
    return False, (
        f"a {angle} rad turn about the world axis {_fmt(axis, 2)}: expected {_fmt(expected)} rad, "
        f"you returned {_fmt(error)} rad{hint}"
    )


def _check_orientation_double_cover(orientation_error):
    model, data = posture(OTHER_POSTURE)
    quat_cur = data.xquat[model.body(scene.EE_BODY).id].copy()
    quat_des = _turned(quat_cur, (0.0, 1.0, 0.0), 0.4)
    reference = _orientation(orientation_error, quat_des, quat_cur)
    for quat_des_sign, quat_cur_sign, what in ((-1, 1, "-q_des"), (1, -1, "-q_cur")):
        error = _orientation(orientation_error, quat_des_sign * quat_des, quat_cur_sign * quat_cur)
        if np.linalg.norm(error - reference) > 1e-6:
            return False, (
                f"q and -q are the same orientation, but with {what} you returned {_fmt(error)} rad instead of "
                f"{_fmt(reference)} rad: negate q_err when its w < 0 (the short way round)"
            )
    return True, ""


def _check_orientation_half_turn(orientation_error):
    quat_cur = np.array([1.0, 0.0, 0.0, 0.0])
    quat_des = np.array([0.0, 0.0, 0.0, 1.0])  # half a turn about z: q_err has w = 0 exactly
    error = _orientation(orientation_error, quat_des, quat_cur)
    along_z = abs(error[2]) > 0.99 * np.linalg.norm(error)
    if np.linalg.norm(error) > 1.0 and along_z:
        return True, ""
    hint = ""
    if np.linalg.norm(error) < 1e-9:
        hint = ": the error vanished at w = 0 (np.sign(0) is 0): test w < 0, not the sign of w"
    return False, (
        "a half turn about z (q_err = [0, 0, 0, 1]) is an error of pi rad about z; "
        f"you returned {_fmt(error)} rad{hint}"
    )


def _orientation_checks(report: Report, orientation_error) -> None:
    fn = orientation_error
    report.run("orientation_error: zero when the orientations agree (also for -q)", lambda: _check_orientation_zero(fn))
    report.run("orientation_error: +0.3 rad about world z at home", lambda: _check_orientation_world_z(fn))
    report.run("orientation_error: world axes, tilted axis, wrist turned", lambda: _check_orientation_tilted(fn))
    report.run("orientation_error: q and -q give the same error", lambda: _check_orientation_double_cover(fn))
    report.run("orientation_error: a half turn (w = 0) is not zero", lambda: _check_orientation_half_turn(fn))


def check_orientation_error(orientation_error) -> None:
    """Public checks of ``orientation_error(quat_des, quat_cur) -> (3,)``; raises SelfCheckFailed on failure."""
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    stop_if_not_implemented(lambda: orientation_error(quat, quat), "orientation_error")
    report = Report("Self-checks of orientation_error")
    _orientation_checks(report, orientation_error)
    report.finish()


# ---------------------------------------------------------------------------------------------- ImpedanceController


def _check_jacobian_in_use(compute_jacobian):
    model, data = posture(OTHER_POSTURE)
    ee = model.body(scene.EE_BODY).id
    J = as_float_array(compute_jacobian(model, data, ee), (6, model.nv), "compute_jacobian(...)")
    if np.max(np.abs(J - finite_difference_jacobian(model, data, ee))) > 1e-5:
        return False, "compute_jacobian is wrong: fix it in 02_jacobian.ipynb, save, and re-run this notebook"
    return True, ""


def _check_attributes(ImpedanceController):
    controller, model, _, _ = _controller(ImpedanceController)
    nv = model.nv
    for name, shape in (("K", (6, 6)), ("D", (6, 6)), ("K_null", (nv, nv)), ("q_null", (nv,))):
        if not hasattr(controller, name):
            return False, f"the controller has no attribute {name}"
        as_float_array(getattr(controller, name), shape, f"controller.{name}")
    return True, ""


def _check_q_null(ImpedanceController):
    controller, model, data, _ = _controller(ImpedanceController, START_OFFSET)
    q_home = model.key(scene.HOME_KEY).qpos
    q_null = as_float_array(controller.q_null, (model.nv,), "controller.q_null")
    if np.allclose(q_null, q_home, atol=1e-9):
        return True, ""
    if np.allclose(q_null, 0.0):
        low, high = model.jnt_range[3]
        hint = (
            f"it is all zeros: joint4 only moves in [{low:.2f}, {high:.2f}] rad, so a zero posture pulls the elbow "
            "against its limit; use the 'home' keyframe of the model"
        )
    elif np.allclose(q_null, data.qpos, atol=1e-9):
        hint = "it is the posture the arm started in (here home + 0.05 rad); use the 'home' keyframe of the model"
    else:
        hint = "use the 'home' keyframe of the model"
    return False, f"q_null should be the home posture {_fmt(q_home, 2)} rad: {hint}"


def _check_set_impedance(ImpedanceController):
    controller, _, _, _ = _controller(ImpedanceController)
    controller.set_impedance(300.0, 30.0, 60.0, 6.0)
    K = as_float_array(controller.K, (6, 6), "controller.K")
    D = as_float_array(controller.D, (6, 6), "controller.D")
    if not np.allclose(K, np.diag([300.0] * 3 + [30.0] * 3)):
        return (
            False,
            f"set_impedance(300, 30, 60, 6) should give K = diag(300, 300, 300, 30, 30, 30); got diag {np.diag(K)}",
        )
    if not np.allclose(D, np.diag([60.0] * 3 + [6.0] * 3)):
        return False, f"set_impedance(300, 30, 60, 6) should give D = diag(60, 60, 60, 6, 6, 6); got diag {np.diag(D)}"
    return True, ""


def _pose_error(controller, x_des, quat_des) -> np.ndarray:
    value = controller.compute_pose_error(np.asarray(x_des, dtype=float), np.asarray(quat_des, dtype=float))
    return as_float_array(value, (6,), "compute_pose_error(...)")


def _check_pose_error_zero(ImpedanceController):
    for offset, where in ((None, "home"), (OTHER_POSTURE, "another posture")):
        controller, _, data, ee = _controller(ImpedanceController, offset)
        error = _pose_error(controller, data.xpos[ee].copy(), data.xquat[ee].copy())
        if np.linalg.norm(error) > _ATOL:
            return False, f"at {where}, desired = current pose should give a zero error; you returned {_fmt(error, 4)}"
    return True, ""


def _check_pose_error_sign(ImpedanceController):
    controller, _, data, ee = _controller(ImpedanceController)
    error = _pose_error(controller, data.xpos[ee] + np.array([0.0, 0.0, 0.01]), data.xquat[ee].copy())
    expected = np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0])
    if np.linalg.norm(error - expected) < 1e-6:
        return True, ""
    hint = ": e = x_des - x (the way the spring must pull)" if np.linalg.norm(error + expected) < 1e-6 else ""
    return False, (
        f"desired 1 cm above the tip should give e = {_fmt(expected)} [m, rad]; you returned {_fmt(error)}{hint}"
    )


def _check_pose_error_orientation(ImpedanceController):
    controller, _, data, ee = _controller(ImpedanceController)
    angle = 0.1  # [rad]
    error = _pose_error(controller, data.xpos[ee].copy(), _turned(data.xquat[ee], (0, 0, 1), angle))
    expected = np.array([0.0, 0.0, 0.0, 0.0, 0.0, angle])
    if np.linalg.norm(error[:3]) < 1e-6 and _angle_close(error[3:], expected[3:]):
        return True, ""
    return False, (
        f"desired = the current orientation turned by {angle} rad about world z: expected e = {_fmt(expected)}; "
        f"you returned {_fmt(error)} (rows 3-5 should be orientation_error(quat_des, quat_cur))"
    )


def _check_velocity_error(ImpedanceController):
    controller, _, _, _ = _controller(ImpedanceController)
    xdot_des = np.array([0.1, -0.2, 0.3, 0.4, -0.5, 0.6])
    error = as_float_array(controller.compute_velocity_error(xdot_des), (6,), "compute_velocity_error(...)")
    if np.linalg.norm(error - xdot_des) > 1e-9:
        return (
            False,
            f"at rest, compute_velocity_error(xdot_des) should be xdot_des {_fmt(xdot_des)}; got {_fmt(error)}",
        )
    qvel = np.array([0.2, -0.1, 0.3, 0.2, -0.4, 0.3, 0.5])  # [rad/s]
    controller, model, data, ee = _controller(ImpedanceController, OTHER_POSTURE, qvel=qvel)
    twist = finite_difference_jacobian(model, data, ee) @ qvel
    error = as_float_array(controller.compute_velocity_error(np.zeros(6)), (6,), "compute_velocity_error(...)")
    if np.linalg.norm(error + twist) > 1e-5:
        hint = ": the sign is flipped (xdot_des - xdot)" if np.linalg.norm(error - twist) < 1e-5 else ""
        return False, (
            f"with the tip moving at {_fmt(twist)} [m/s, rad/s] and xdot_des = 0 the velocity error should be "
            f"{_fmt(-twist)}; you returned {_fmt(error)}{hint}"
        )
    return True, ""


def _check_torques_shape(ImpedanceController):
    controller, _, data, ee = _controller(ImpedanceController, OTHER_POSTURE)
    _torques(controller, data.xpos[ee] + np.array([0.01, -0.02, 0.01]), _turned(data.xquat[ee], (1, 0, 0), 0.1))
    return True, ""


def _check_gravity_compensation(ImpedanceController):
    controller, _, data, ee = _controller(ImpedanceController)
    tau = _torques(controller, data.xpos[ee].copy(), data.xquat[ee].copy())
    bias = data.qfrc_bias
    if np.max(np.abs(tau - bias)) < 1e-3:
        return True, ""
    if np.max(np.abs(tau)) < 1e-3:
        hint = ": that is no torque at all, and the arm falls; add gravity compensation (data.qfrc_bias)"
    elif np.max(np.abs(tau - 2 * bias)) < 1e-3:
        hint = ": gravity is compensated twice"
    else:
        hint = ": here the spring, the damper and the posture term (q = q_null = home) must all be zero"
    return False, (
        f"at rest, on target, at the home posture the controller should only cancel gravity, "
        f"tau = qfrc_bias = {_fmt(bias, 2)} N·m; you returned {_fmt(tau, 2)} N·m{hint}"
    )


def _check_spring(ImpedanceController):
    controller, model, data, ee = _controller(ImpedanceController)
    k_z = float(np.asarray(controller.K, dtype=float)[2, 2])
    tau = _torques(controller, data.xpos[ee] + np.array([0.0, 0.0, 0.01]), data.xquat[ee].copy())
    force = _task_force(model, data, tau)
    expected = np.array([0.0, 0.0, k_z * 0.01])
    if np.linalg.norm(force[:3] - expected) < 0.05 * k_z * 0.01 + 0.05 and np.linalg.norm(force[3:]) < 0.05:
        return True, ""
    hint = ""
    if force[2] < 0:
        hint = ": it pushes the tip away from the set-point, check the sign of the pose error or of J^T F"
    return False, (
        f"with the set-point 1 cm above the tip, your torques push the tip with {_fmt(force[:3], 2)} N; "
        f"the spring should pull it up with K_z x 1 cm = {_fmt(expected, 2)} N{hint}"
    )


def _check_damper(ImpedanceController):
    model, data = posture()
    ee = model.body(scene.EE_BODY).id
    J = finite_difference_jacobian(model, data, ee)
    v_tip = np.array([0.0, 0.0, -0.05, 0.0, 0.0, 0.0])  # [m/s] the tip moving down
    controller, model, data, ee = _controller(ImpedanceController, qvel=np.linalg.pinv(J) @ v_tip)
    d_z = float(np.asarray(controller.D, dtype=float)[2, 2])
    tau = _torques(controller, data.xpos[ee].copy(), data.xquat[ee].copy())
    force = _task_force(model, data, tau)
    expected = d_z * 0.05  # [N] up
    if force[2] > 0 and abs(force[2] - expected) < 0.15 * expected + 0.05:
        return True, ""
    return False, (
        f"with the tip moving down at 5 cm/s, on target, the damper should push it up with D_z x 5 cm/s = "
        f"{expected:.2f} N; your torques push with f_z = {force[2]:+.2f} N"
        + (": the damping has the wrong sign" if force[2] < 0 else "")
    )


def _check_nullspace(ImpedanceController):
    controller, model, data, ee = _controller(ImpedanceController, _nullspace_offset())
    tau = _torques(controller, data.xpos[ee].copy(), data.xquat[ee].copy())
    q_null = np.asarray(controller.q_null, dtype=float)
    restoring = float(np.dot(tau - data.qfrc_bias, q_null - data.qpos))
    if restoring <= 0:
        return False, (
            "with the elbow swung 0.3 rad away from q_null (tip on target) the posture torque should pull it back; "
            "yours does not (add N^T K_null (q_null - q))"
        )
    force = _task_force(model, data, tau)
    if np.linalg.norm(force[:3]) < 0.5 and np.linalg.norm(force[3:]) < 0.05:
        return True, ""
    return False, (
        f"with the elbow swung 0.3 rad away from q_null (tip on target) your posture torque also pushes the tip, "
        f"as a force of {_fmt(force[:3], 2)} N would: project it with the dynamically consistent "
        "N^T = I - J^T Lambda J M^-1 (the kinematic I - pinv(J) J still accelerates the tip)"
    )


def _check_limits(ImpedanceController):
    controller, model, data, ee = _controller(ImpedanceController)
    tau = _torques(controller, data.xpos[ee] + np.array([0.5, 0.3, -0.4]), _turned(data.xquat[ee], (1, 1, 0), 1.0))
    low, high = model.actuator_ctrlrange.T
    over = np.maximum(tau - high, low - tau)
    if np.any(over > 1e-9):
        j = int(np.argmax(over))
        return False, (
            f"with a far set-point, joint{j + 1} asks for {tau[j]:+.1f} N·m; its motor gives {low[j]:g} to "
            f"{high[j]:g} N·m (model.actuator_ctrlrange): clip each joint to its own range"
        )
    if np.max(np.abs(tau[:4])) < min(high[:4]) * 0.5:
        return False, (
            f"with a far set-point, joints 1-4 ask for at most {np.max(np.abs(tau[:4])):.1f} N·m although their "
            f"motors give {high[0]:g} N·m: clip each joint to its own range, not to one number"
        )
    return True, ""


def _controller_checks(report: Report, ImpedanceController) -> None:
    cls = ImpedanceController
    compute_jacobian = getattr(getattr(cls, "compute_torques", None), "__globals__", {}).get("compute_jacobian")
    if compute_jacobian is not None:
        report.run("compute_jacobian (notebook 02) is right", lambda: _check_jacobian_in_use(compute_jacobian))
    report.run("controller: K, D (6, 6), K_null (nv, nv), q_null (nv,)", lambda: _check_attributes(cls))
    report.run("controller: q_null is the home keyframe", lambda: _check_q_null(cls))
    report.run("set_impedance sets diagonal K and D", lambda: _check_set_impedance(cls))
    report.run("pose error is zero at the current pose", lambda: _check_pose_error_zero(cls))
    report.run("pose error: desired 1 cm above reads +1 cm in z", lambda: _check_pose_error_sign(cls))
    report.run("pose error: 0.1 rad about world z", lambda: _check_pose_error_orientation(cls))
    report.run("velocity error = xdot_des - J qdot", lambda: _check_velocity_error(cls))
    report.run("torques: shape (nu,), finite", lambda: _check_torques_shape(cls))
    report.run("torques at rest on target = gravity compensation", lambda: _check_gravity_compensation(cls))
    report.run("spring: 1 cm below the set-point pulls up with K x 1 cm", lambda: _check_spring(cls))
    report.run("damper: opposes the tip's velocity", lambda: _check_damper(cls))
    report.run("posture torque pulls the elbow back, not the tip", lambda: _check_nullspace(cls))
    report.run("torques within each motor's ctrlrange", lambda: _check_limits(cls))


def check_controller(ImpedanceController) -> None:
    """Public checks of the ``ImpedanceController`` class; raises SelfCheckFailed on failure."""
    stop_if_not_implemented(lambda: _controller(ImpedanceController), "ImpedanceController.__init__")
    report = Report("Self-checks of ImpedanceController")
    _controller_checks(report, ImpedanceController)
    report.finish()


# ---------------------------------------------------------------------------------------------- run_impedance_control

_RUN_DT = 0.002  # [s]
_RUN_HOLD = 0.05  # [s] per waypoint
_RUN_LIFT = 0.01  # [m] the second waypoint is this far above home


def _run(run_impedance_control, ImpedanceController):
    controller, model, data, ee = _controller(ImpedanceController)
    x_home, quat_home = data.xpos[ee].copy(), data.xquat[ee].copy()
    waypoints = [x_home.copy(), x_home + np.array([0.0, 0.0, _RUN_LIFT])]
    with sim.recording(model, data, sim.Recorder(model, data), max_steps=1000) as recorder:
        history = run_impedance_control(controller, waypoints, quat_home, duration_per_point=_RUN_HOLD, dt=_RUN_DT)
    return history, recorder.trace(), model, data, waypoints


def _probe_run(run_impedance_control, ImpedanceController):
    """One step of run_impedance_control, to see whether it exists at all."""
    controller, _, data, ee = _controller(ImpedanceController)
    run_impedance_control(
        controller, [data.xpos[ee].copy()], data.xquat[ee].copy(), duration_per_point=_RUN_DT, dt=_RUN_DT
    )


def _check_run(run_impedance_control, ImpedanceController):
    history, trace, model, data, waypoints = _run(run_impedance_control, ImpedanceController)
    if not isinstance(history, dict):
        return False, f"run_impedance_control should return a dict, not {type(history).__name__}"
    missing = [key for key in ("time", "x", "x_des", "force", "torque") if key not in history]
    if missing:
        return False, f"the history has no {', '.join(missing)}"
    steps = len(trace)
    expected_steps = 2 * int(round(_RUN_HOLD / _RUN_DT))
    if steps == 0:
        return False, "no simulation step was seen: step with mujoco.mj_step(model, data), once per dt"
    if steps != expected_steps:
        return False, (
            f"2 waypoints held {_RUN_HOLD} s each at dt = {_RUN_DT} s should be {expected_steps} mj_step calls; "
            f"you made {steps}"
        )
    shapes = {"time": (steps,), "x": (steps, 3), "x_des": (steps, 3), "force": (steps, 3), "torque": (steps, model.nu)}
    arrays = {key: as_float_array(history[key], shape, f"history[{key!r}]") for key, shape in shapes.items()}
    if not np.allclose(np.diff(arrays["time"]), _RUN_DT):
        return False, "history['time'] should grow by dt at every step (one row per mj_step)"
    half = steps // 2
    # x_des is the set-point sent at each step: the waypoint itself, or a glide that reaches it within its slot
    reached = np.allclose(arrays["x_des"][half - 1], waypoints[0]) and np.allclose(arrays["x_des"][-1], waypoints[1])
    between = np.all(
        np.linalg.norm(arrays["x_des"] - waypoints[0], axis=1) <= np.linalg.norm(waypoints[1] - waypoints[0]) + 1e-9
    )
    if not (reached and between):
        return False, (
            "history['x_des'] should be the set-point at each step: each waypoint, or a glide that "
            "reaches it by the end of its slot"
        )
    if np.max(np.abs(arrays["x"] - trace.tip_pos)) > 2e-3:
        return False, "history['x'] should be the tip (end_effector origin) position at each step"
    if arrays["x"][-1, 2] - arrays["x"][half, 2] < 1e-4:
        return False, "the tip did not move towards the second waypoint (1 cm up): are the torques applied (data.ctrl)?"
    force_hold = arrays["force"][: half - 1]
    if np.max(np.abs(force_hold)) > 0.2:
        worst = force_hold[np.argmax(np.max(np.abs(force_hold), axis=1))]
        return False, (
            "holding still in free air the probe pushes on nothing, "
            f"but history['force'] reads up to {_fmt(worst, 2)} N: "
            "record the force the probe applies on its environment, world axes, weight removed (sensor_wrench_world)"
        )
    low, high = model.actuator_ctrlrange.T
    if np.any(arrays["torque"] > high + 1e-9) or np.any(arrays["torque"] < low - 1e-9):
        return False, "history['torque'] exceeds the motors' ctrlrange: record the clipped torques you applied"
    if np.max(np.abs(arrays["torque"] - trace.ctrl_requested)) > 1e-6:
        return False, "history['torque'] should be the torques written into data.ctrl at each step"
    return True, ""


def check_run_impedance_control(run_impedance_control, ImpedanceController) -> None:
    """Public checks of ``run_impedance_control`` (with your controller); raises SelfCheckFailed on failure."""
    stop_if_not_implemented(lambda: _probe_run(run_impedance_control, ImpedanceController), "run_impedance_control")
    report = Report("Self-checks of run_impedance_control")
    report.run(
        "history: one row per step, right keys, shapes and values",
        lambda: _check_run(run_impedance_control, ImpedanceController),
    )
    report.finish()


# ---------------------------------------------------------------------------------------------- all


def run_all(ImpedanceController, orientation_error=None, run_impedance_control=None) -> None:
    """All public checks of notebook 03; raises SelfCheckFailed if any fails.

    ``orientation_error`` and ``run_impedance_control`` default to the
    functions of those names where ``ImpedanceController`` was defined (the
    notebook, or the module built from it).
    """
    namespace = getattr(getattr(ImpedanceController, "compute_torques", None), "__globals__", {})
    orientation_error = orientation_error or namespace.get("orientation_error")
    run_impedance_control = run_impedance_control or namespace.get("run_impedance_control")
    if orientation_error is not None:
        quat = np.array([1.0, 0.0, 0.0, 0.0])
        stop_if_not_implemented(lambda: orientation_error(quat, quat), "orientation_error")
    stop_if_not_implemented(lambda: _controller(ImpedanceController), "ImpedanceController.__init__")
    report = Report("Public self-checks of the impedance controller (the grader runs more)")
    if orientation_error is not None:
        _orientation_checks(report, orientation_error)
    _controller_checks(report, ImpedanceController)
    if run_impedance_control is not None:
        report.run(
            "run_impedance_control: history of the run",
            lambda: _check_run(run_impedance_control, ImpedanceController),
        )
    report.finish()
