"""Public self-checks of ``ForceController`` and ``run_force_control`` (notebook 04).

Every check builds a fresh scene and compares what the student's code says
with MuJoCo's ground truth (the contact force from ``mj_contactForce``, the
actuator limits in the model). They look for the usual mistakes: a raw
sensor reading (site frame, wrong sign, the probe's weight in it), the wrong
force axis, torques outside the actuator range, an integral that winds up in
free air or does nothing in contact. Each takes a fraction of a second.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import experiments, metrics, scene, sim, tasks
from forcelab.selfcheck._common import Report, as_float_array

DT = experiments.DT  # [s]
PRESS = 8.0  # [N] how hard the lab's own holder presses for the sensor check
LATERAL_LOAD = (0.0, 5.0, 0.0)  # [N] external push on the tip, world axes
FORCE_TARGET = 10.0  # [N] set-point of the closed-loop checks
GAP = 0.002  # [m] the closed-loop checks raise the table to this far below the tip
UNMODELLED_LOAD = 3.0  # [N] upward pull at the tip the controller does not know about
FREE_AIR_TABLE_Z = 0.05  # [m] table top for the free-air check: far below anything the tip reaches


def _controller(ForceController, variant=None, episode: sim.Episode | None = None):
    """(model, data, controller) on a fresh scene, force axis z, as the experiments build it."""
    model, data = sim.start(episode or sim.Episode(variant=scene.SceneVariant.from_dict(variant)))
    ids = scene.ids(model)
    controller = ForceController(model, data, ids["ee_body"], ids["force_sensor"])
    controller.set_force_axis("z")
    return model, data, controller


def _wrench(controller) -> np.ndarray:
    return as_float_array(np.asarray(controller.get_measured_force(), dtype=float).reshape(-1), (6,), "the wrench")


def _fmt(vector) -> str:
    return "[" + ", ".join(f"{v:+.2f}" for v in np.asarray(vector, dtype=float)) + "]"


# ---------------------------------------------------------------- the sensor


def _check_wrench_shape(ForceController):
    _, _, controller = _controller(ForceController)
    raw = np.asarray(controller.get_measured_force())
    if raw.shape != (6,):
        return False, f"returned shape {raw.shape}, expected (6,): [f_x, f_y, f_z] [N] then [t_x, t_y, t_z] [N·m]"
    _wrench(controller)
    return True, ""


def _check_free_air(ForceController):
    model, _, controller = _controller(ForceController)
    f_world = _wrench(controller)[:3]
    weight = float(model.body_subtreemass[model.body(scene.PROBE_BODY).id] * -model.opt.gravity[2])  # [N]
    if np.linalg.norm(f_world) < 0.5:
        return True, ""
    message = f"the arm is still in free air, so the tip pushes on nothing, yet f = {_fmt(f_world)} N (world axes)"
    if abs(abs(f_world[2]) - weight) < 0.5 or abs(abs(f_world[2]) - 2 * weight) < 0.5:
        message += (
            f"; |f_z| is (a multiple of) the probe's weight m·g = {weight:.2f} N: the sensor carries the probe, "
            "so take its weight out of the reading (and rotate the reading into world axes first)"
        )
    return False, message


def _sensor_run(ForceController, **kwargs):
    result = experiments.SensorReading(**kwargs).run(experiments.Lab(ForceController=ForceController))
    measured = np.asarray(result.returned["measured"], dtype=float)
    if measured.ndim != 2 or measured.shape[1] < 3:
        raise ValueError(f"get_measured_force() gave readings of shape {measured.shape[1:]}, expected (6,)")
    if measured.shape[1] != 6:
        raise ValueError(f"get_measured_force() gave readings of shape {measured.shape[1:]}, expected (6,)")
    last = measured[-int(round(0.1 / DT)) :].mean(axis=0)
    f_true = np.array([result.figures["f_true_" + axis] for axis in "xyz"])
    t_true = np.array([result.figures["t_true_" + axis] for axis in "xyz"])
    return last[:3], f_true, last[3:], t_true


def _check_press(ForceController):
    f_measured, f_true, _, _ = _sensor_run(ForceController, press=PRESS)
    if f_measured[2] > 0 > f_true[2]:
        return False, (
            f"the tip pushes DOWN on the table with {-f_true[2]:.1f} N, so f_z should be about {f_true[2]:+.1f} N, "
            f"but it reads {f_measured[2]:+.1f} N: the sign is flipped. Return the force the tip applies ON the "
            "table (the sensor gives the force the arm applies on the probe)"
        )
    error = np.abs(f_measured - f_true)
    if error.max() > 1.0:
        return False, (
            f"pressing on the table: measured f = {_fmt(f_measured)} N, the contact force is {_fmt(f_true)} N "
            "(world axes, force of the tip on the table)"
        )
    return True, ""


def _check_lateral(ForceController):
    f_measured, f_true, t_measured, t_true = _sensor_run(ForceController, tip_force=LATERAL_LOAD, duration=0.5)
    error = np.abs(f_measured - f_true)
    if error.max() <= 1.0:
        if np.abs(t_measured - t_true).max() <= 0.05:
            return True, ""
        return False, (
            f"the sideways push acts through the tip centre, so the torque about the tip is about {_fmt(t_true)} "
            f"N·m, but the wrench's torque part reads {_fmt(t_measured)} N·m: take the torque about the tip centre "
            "(the end_effector origin), not about the sensor site"
        )
    message = (
        f"an external {np.linalg.norm(LATERAL_LOAD):.0f} N push along world +y holds the tip; the tip pushes back, "
        f"so f should be about {_fmt(f_true)} N, but it reads {_fmt(f_measured)} N"
    )
    if np.abs(f_measured + f_true).max() < 1.0:
        message += (
            ": every component has the wrong sign. Return the force the tip applies ON its surroundings "
            "(the sensor gives the force the arm applies on the probe)"
        )
    elif abs(f_measured[1] + f_true[1]) < 1.0:
        message += ": f_y has the wrong sign. Rotate the reading from the sensor frame into world axes"
    return False, message


# ---------------------------------------------------------------- selection matrices


def _check_axis(ForceController, axis: str):
    _, _, controller = _controller(ForceController)
    index = "xyz".index(axis)
    controller.force_integral = np.full(6, 0.1)  # as if the controller had been pressing
    controller.set_force_axis(axis)
    S_f = as_float_array(controller.S_f, (6, 6), "S_f")
    S_p = as_float_array(controller.S_p, (6, 6), "S_p")
    expected = np.zeros((6, 6))
    expected[index, index] = 1.0
    if not np.allclose(S_f, expected):
        ones = [f"[{i},{i}]" for i in range(6) if abs(S_f[i, i]) > 0.5]
        return False, (
            f"after set_force_axis({axis!r}), S_f should select world {axis} only (a 1 at [{index},{index}], "
            f"0 elsewhere); yours has ones at {', '.join(ones) or 'no diagonal entry'}"
        )
    if not np.allclose(S_p, np.eye(6) - S_f):
        return False, "S_p must be I - S_f: every direction is either force- or pose-controlled, never both"
    integral = as_float_array(np.asarray(controller.force_integral).reshape(-1), (6,), "force_integral")
    if np.any(integral != 0.0):
        return False, (
            "set_force_axis must reset force_integral to zeros: an integral from the old axis would "
            "push along the new one"
        )
    return True, ""


# ---------------------------------------------------------------- torques


def _torques(controller, model, x_des, quat_des, F_des) -> np.ndarray:
    tau = np.asarray(controller.compute_torques(x_des, quat_des, F_des, DT), dtype=float)
    if tau.shape != (model.nu,):
        raise ValueError(f"compute_torques returned shape {tau.shape}, expected (nu,) = ({model.nu},) [N·m]")
    return as_float_array(tau, (model.nu,), "the torques")


def _check_torque_shape(ForceController):
    model, data, controller = _controller(ForceController)
    _torques(controller, model, *tasks.step5_setpoint(model, data))
    return True, ""


def _check_torque_limits(ForceController):
    model, data, controller = _controller(ForceController)
    x_des, quat_des, _ = tasks.step5_setpoint(model, data)
    far = x_des + np.array([0.3, -0.3, 0.3])  # [m] a target the arm cannot reach gently: large torques
    tau = _torques(controller, model, far, quat_des, np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0]))
    lo, hi = model.actuator_ctrlrange.T
    excess = np.maximum(tau - hi, lo - tau)
    if excess.max() <= 1e-9:
        return True, ""
    joint = int(np.argmax(excess))
    return False, (
        f"asked joint{joint + 1} for {tau[joint]:+.1f} N·m, its actuator range is [{lo[joint]:g}, {hi[joint]:g}] N·m "
        "(model.actuator_ctrlrange): clip every joint to its own range"
    )


def _task_wrench(model, data, ee_body_id, tau_delta) -> np.ndarray:
    """The task-space wrench (6,) whose J^T image is ``tau_delta`` (least squares)."""
    jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, jac_rot, ee_body_id)
    J = np.vstack([jac_pos, jac_rot])
    return np.linalg.lstsq(J.T, tau_delta, rcond=None)[0]


def _check_pose_terms(ForceController):
    """A small position offset along x and a small tilt about x must each pull the tip back the right way."""
    model, data, controller = _controller(ForceController)
    x_des, quat_des, F_des = tasks.step5_setpoint(model, data)
    x_here = data.xpos[model.body(scene.EE_BODY).id].copy()
    ee = model.body(scene.EE_BODY).id

    def wrench_change(x_target, quat_target):
        controller.set_force_axis("z")
        base = _torques(controller, model, x_here, quat_des, F_des)
        controller.set_force_axis("z")
        moved = _torques(controller, model, x_target, quat_target, F_des)
        return _task_wrench(model, data, ee, moved - base)

    dF = wrench_change(x_here + np.array([0.005, 0.0, 0.0]), quat_des)  # 5 mm along +x
    if not dF[0] > 0:
        return False, (
            f"with x_des 5 mm further along world +x, the commanded force along x changes by {dF[0]:+.2f} N: "
            "it should pull the tip towards x_des (x is pose-controlled)"
        )
    tilt = np.zeros(4)
    mujoco.mju_mulQuat(tilt, np.array([np.cos(0.01), np.sin(0.01), 0.0, 0.0]), quat_des)  # 0.02 rad about world x
    dF = wrench_change(x_here, tilt)
    if abs(dF[3]) < 1e-6:
        return False, (
            "a desired orientation tilted 0.02 rad about world x changes no torque: the orientation must be "
            "held during force control (compute the orientation error, do not zero it)"
        )
    if dF[3] < 0:
        return False, (
            f"for a desired orientation tilted +0.02 rad about world x, the commanded torque about x is {dF[3]:+.3f} "
            "N·m: it turns the tip away from quat_des. Check the order in the orientation error (desired vs current)"
        )
    return True, ""


# ---------------------------------------------------------------- the integral


def _check_free_air_integral(ForceController):
    """0.3 s with the table far away: the integral term must not keep growing."""
    model, data, controller = _controller(ForceController, variant={"table_top_z": FREE_AIR_TABLE_Z})
    x_home, quat_home = tasks.home_pose(model, data)
    x_des = np.array([x_home[0], x_home[1], scene.contact_height(model, data)])
    F_des = np.array([0.0, 0.0, -FORCE_TARGET, 0.0, 0.0, 0.0])
    steps = int(round(0.3 / DT))
    integral_term = []  # [N] |K_i * integral|
    for _ in range(steps):
        data.ctrl[:] = _torques(controller, model, x_des, quat_home, F_des)
        mujoco.mj_step(model, data)
        if scene.tip_contact_force(model, data)[1]:
            break
        integral = as_float_array(np.asarray(controller.force_integral).reshape(-1), (6,), "force_integral")
        integral_term.append(float(np.linalg.norm(float(controller.K_i) * integral)))
    if len(integral_term) < steps // 2:
        drop = x_home[2] - scene.contact_height(model, data)  # [m] from home down to the far table
        return False, (
            f"the tip fell {drop * 100:.0f} cm onto a table far below in {len(integral_term) * DT:.2f} s: "
            "is there damping along the force axis?"
        )
    at_two_thirds, at_end = integral_term[2 * len(integral_term) // 3], integral_term[-1]
    if at_end <= at_two_thirds * 1.01 + 1e-9:
        return True, ""
    return False, (
        f"in free air the integral term |K_i·∫e dt| grew from {at_two_thirds:.2f} N to {at_end:.2f} N in "
        f"{(len(integral_term) - 2 * len(integral_term) // 3) * DT:.2f} s and was still growing: without contact "
        "the force error never closes, so the integral winds up. Integrate only in contact, and clamp it"
    )


def _press_run(ForceController, overrides=None, seconds: float = 1.0):
    """Press on a table 2 mm below the tip under an unmodelled upward load; the ground-truth trace."""
    nominal_model, nominal_data = scene.make_scene()
    x_home, _ = tasks.home_pose(nominal_model, nominal_data)
    variant = scene.SceneVariant(table_top_z=float(x_home[2] - scene.tip_radius(nominal_model) - GAP))
    bias = tasks.tip_load_as_joint_torque(variant, np.array([0.0, 0.0, UNMODELLED_LOAD]))
    episode = sim.Episode(variant=variant, joint_torque_bias=tuple(bias))

    def drive(model, data):
        ids = scene.ids(model)
        controller = ForceController(model, data, ids["ee_body"], ids["force_sensor"])
        controller.set_force_axis("z")
        for name, value in (overrides or {}).items():
            setattr(controller, name, value)
        x_des, quat_des, F_des = tasks.step5_setpoint(model, data, FORCE_TARGET)
        for _ in range(int(round(seconds / DT))):
            data.ctrl[:] = _torques(controller, model, x_des, quat_des, F_des)
            mujoco.mj_step(model, data)

    return sim.record_run(episode, drive, max_steps=int(round(seconds / DT)) + 1).trace


def _check_integral_action(ForceController):
    with_integral = _press_run(ForceController)
    if metrics.first_contact_index(with_integral) is None:
        return False, f"the tip never touched the table {GAP * 1e3:.0f} mm below it in 1 s (pushing with F_des z < 0)"
    without_integral = _press_run(ForceController, overrides={"K_i": 0.0})
    force_with, _ = metrics.steady_normal_force(with_integral, 0.1)
    force_without, _ = metrics.steady_normal_force(without_integral, 0.1)
    error_with, error_without = abs(force_with - FORCE_TARGET), abs(force_without - FORCE_TARGET)
    if error_with <= max(0.5, 0.5 * error_without):
        return True, ""
    if abs(error_with - error_without) < 0.05:
        hint = "setting K_i = 0 changes nothing: is force_integral accumulated (+=) in contact, and is K_i used?"
    else:
        hint = "the integral should take the unmodelled load up and bring the error near zero"
    return False, (
        f"target {FORCE_TARGET:g} N under an unmodelled {UNMODELLED_LOAD:g} N upward pull: after 1 s the tip "
        f"pushes with {force_with:.2f} N (with K_i = 0: {force_without:.2f} N); {hint}"
    )


# ---------------------------------------------------------------- run_force_control


def _check_run_function(ForceController, run_force_control):
    nominal_model, nominal_data = scene.make_scene()
    x_home, _ = tasks.home_pose(nominal_model, nominal_data)
    variant = scene.SceneVariant(table_top_z=float(x_home[2] - scene.tip_radius(nominal_model) - GAP))
    duration = 0.5  # [s]
    returned = {}

    def drive(model, data):
        ids = scene.ids(model)
        controller = ForceController(model, data, ids["ee_body"], ids["force_sensor"])
        controller.set_force_axis("z")
        x_des, quat_des, F_des = tasks.step5_setpoint(model, data, FORCE_TARGET)
        returned["history"] = run_force_control(controller, x_des, quat_des, F_des, duration=duration, dt=DT)

    trace = sim.record_run(sim.Episode(variant=variant), drive, max_steps=int(round(duration / DT)) + 10).trace
    history = returned["history"]
    if not isinstance(history, dict):
        return False, f"run_force_control returned a {type(history).__name__}, expected a dict of arrays"
    missing = [key for key in ("time", "z", "force_z", "force_des") if key not in history]
    if missing:
        return False, f"the history has no key {', '.join(map(repr, missing))}"
    columns = {key: np.asarray(history[key], dtype=float) for key in ("time", "z", "force_z", "force_des")}
    steps = len(trace)
    for key, column in columns.items():
        if column.shape != (steps,):
            return False, (
                f"history[{key!r}] has shape {column.shape}; {duration} s at dt = {DT} s is {steps} steps, "
                f"so expected ({steps},): one number per step"
            )
        if not np.all(np.isfinite(column)):
            return False, f"history[{key!r}] contains NaN or inf"
    if np.any(np.diff(columns["time"]) <= 0):
        return False, "history['time'] must increase step by step"
    if np.max(np.abs(columns["z"] - trace.tip_pos[:, 2])) > 1e-3:
        return False, "history['z'] should be the tip's world z [m] (data.xpos of the end_effector body) at each step"
    if np.any(columns["force_des"] != -FORCE_TARGET):
        return False, f"history['force_des'] should be F_des[2] = {-FORCE_TARGET:g} N at every step"
    last = slice(-int(round(0.1 / DT)), None)
    measured, true = columns["force_z"][last].mean(), trace.contact_force[last, 2].mean()
    if abs(measured - true) > 1.0:
        return False, (
            f"while pressing, the tip's force on the table along world z is {true:+.1f} N but history['force_z'] "
            f"reads {measured:+.1f} N: record component 2 (z) of get_measured_force()"
        )
    return True, ""


# ---------------------------------------------------------------- groups


def _sensor_checks(ForceController):
    return [
        ("get_measured_force: a (6,) wrench", lambda: _check_wrench_shape(ForceController)),
        ("get_measured_force: about 0 N in free air", lambda: _check_free_air(ForceController)),
        ("get_measured_force: f_z < 0 when pressing down", lambda: _check_press(ForceController)),
        (
            "get_measured_force: world axes, torque about the tip (sideways push)",
            lambda: _check_lateral(ForceController),
        ),
    ]


def _axis_checks(ForceController):
    return [
        ("set_force_axis('x'): S_f, S_p, integral reset", lambda: _check_axis(ForceController, "x")),
        ("set_force_axis('z')", lambda: _check_axis(ForceController, "z")),
    ]


def _torque_checks(ForceController):
    return [
        ("compute_torques: (nu,) finite torques", lambda: _check_torque_shape(ForceController)),
        ("compute_torques: within actuator_ctrlrange", lambda: _check_torque_limits(ForceController)),
        ("compute_torques: holds position and orientation", lambda: _check_pose_terms(ForceController)),
    ]


def _integral_checks(ForceController):
    return [
        ("integral: no windup in free air (0.3 s)", lambda: _check_free_air_integral(ForceController)),
        ("integral: takes up an unmodelled load in contact", lambda: _check_integral_action(ForceController)),
    ]


def _run(title: str, checks) -> None:
    report = Report(title)
    for name, check in checks:
        report.run(name, check)
    report.finish()


def check_measured_force(ForceController) -> None:
    """The sensor reading: shape, free air, pressing, world axes."""
    _run("Self-checks of ForceController.get_measured_force", _sensor_checks(ForceController))


def check_force_axis(ForceController) -> None:
    """``set_force_axis``: the selection matrices and the integral reset."""
    _run("Self-checks of ForceController.set_force_axis", _axis_checks(ForceController))


def check_compute_torques(ForceController) -> None:
    """``compute_torques``: shape, actuator limits, the pose terms, and the integral (closed loop, ~1.3 s simulated)."""
    _run(
        "Self-checks of ForceController.compute_torques",
        _torque_checks(ForceController) + _integral_checks(ForceController),
    )


def check_run_force_control(ForceController, run_force_control) -> None:
    """``run_force_control``: the history it returns (0.5 s simulated)."""
    _run(
        "Self-checks of run_force_control",
        [
            (
                "run_force_control: history of time, z, force_z, force_des",
                lambda: _check_run_function(ForceController, run_force_control),
            )
        ],
    )


def run_all(ForceController, run_force_control=None) -> None:
    """All public checks of the force controller (and of ``run_force_control`` if given); raises SelfCheckFailed."""
    checks = (
        _sensor_checks(ForceController)
        + _axis_checks(ForceController)
        + _torque_checks(ForceController)
        + _integral_checks(ForceController)
    )
    if run_force_control is not None:
        checks.append(
            (
                "run_force_control: history of time, z, force_z, force_des",
                lambda: _check_run_function(ForceController, run_force_control),
            )
        )
    _run("Self-checks of the force controller", checks)
