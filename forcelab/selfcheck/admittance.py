"""Public self-checks of notebook 07 (admittance control): shapes, signs and a one-step physics check.

The grader runs more (static stiffness, the step response against the virtual model, joint friction,
stiff contact); these tell a student quickly whether the interface and the signs are right.
"""

from __future__ import annotations

import numpy as np

from forcelab import scene
from forcelab.selfcheck._common import Report, stop_if_not_implemented

PROBE_FORCE = 2.0  # [N] the test wrench F_des along world x
DT = 0.002  # [s]
RELATIVE_TOLERANCE = 0.02  # [-] on one step's virtual acceleration F / M


def _controller(AdmittanceController):
    model, data = scene.make_scene()
    ids = scene.ids(model)
    return AdmittanceController(model, data, ids["ee_body"], ids["force_sensor"])


def _check_interface(AdmittanceController) -> tuple[bool, str]:
    controller = _controller(AdmittanceController)
    controller.set_admittance((2.0, 0.02), (400.0, 40.0))
    problems = []
    for name in ("M_a", "D_a", "K_a"):
        value = np.asarray(getattr(controller, name, None), dtype=float)
        if value.shape != (6, 6):
            problems.append(f"{name} has shape {value.shape}, expected (6, 6)")
    if problems:
        return False, "; ".join(problems)
    expected_D = 2.0 * np.sqrt(np.array([2.0 * 400.0] * 3 + [0.02 * 40.0] * 3))
    if not np.allclose(np.diag(controller.D_a), expected_D, rtol=1e-6):
        return False, f"D_a diagonal {np.diag(controller.D_a)}, expected critical damping 2 sqrt(M K) = {expected_D}"
    return True, "M_a, D_a, K_a are (6, 6); D defaults to critical damping"


def _check_reset(AdmittanceController) -> tuple[bool, str]:
    controller = _controller(AdmittanceController)
    data, ee = controller.data, controller.ee_body_id
    controller.reset()
    for name, expected in (("x_c", data.xpos[ee]), ("xdot_c", np.zeros(6))):
        value = np.asarray(getattr(controller, name), dtype=float)
        if value.shape != expected.shape or not np.allclose(value, expected, atol=1e-9):
            return False, f"after reset() {name} = {value}, expected {expected}"
    quat = np.asarray(controller.quat_c, dtype=float)
    if quat.shape != (4,) or abs(abs(quat @ data.xquat[ee]) - 1.0) > 1e-9:
        return False, f"after reset() quat_c = {quat}, expected the tip's {data.xquat[ee]}"
    return True, "reset() puts the compliant frame at the tip, at rest"


def _check_one_step(AdmittanceController) -> tuple[bool, str]:
    """In free air the sensor reads ~0, so F_des alone drives x_c: xdot_c after one step = F/M dt, along +x."""
    controller = _controller(AdmittanceController)
    controller.set_admittance((2.0, 0.02), (0.0, 40.0), (0.0, 2.0))
    controller.reset()
    model, data = controller.model, controller.data
    x_des, quat_des = data.xpos[controller.ee_body_id].copy(), data.xquat[controller.ee_body_id].copy()
    F_des = np.array([PROBE_FORCE, 0.0, 0.0, 0.0, 0.0, 0.0])
    tau = np.asarray(controller.compute_torques(x_des, quat_des, F_des, DT), dtype=float)
    if tau.shape != (model.nu,):
        return False, f"compute_torques returned shape {tau.shape}, expected ({model.nu},)"
    lo, hi = model.actuator_ctrlrange.T
    if not np.all(np.isfinite(tau)) or np.any(tau < lo - 1e-9) or np.any(tau > hi + 1e-9):
        return False, "compute_torques returned torques outside the actuators' ctrlrange (or NaN)"
    expected = PROBE_FORCE / 2.0 * DT  # [m/s]
    speed = float(np.asarray(controller.xdot_c, dtype=float)[0])
    if speed * expected < 0:
        return False, (
            f"F_des = +{PROBE_FORCE:g} N along x moved the compliant frame towards -x (xdot_c[0] = {speed:.3g} m/s): "
            "the admittance's input is F_des - F_meas, F_meas the wrench the tip applies ON the environment"
        )
    if abs(speed - expected) > RELATIVE_TOLERANCE * expected + 1e-4 * expected:
        return False, (
            f"after one step xdot_c[0] = {speed:.4g} m/s, expected F/M dt = {expected:.4g} m/s "
            "(M_a xddot_c = F_des - F_meas - D_a xdot_c - K_a (x_c - x_des), semi-implicit Euler)"
        )
    return True, f"one step from rest with F_des = {PROBE_FORCE:g} N: xdot_c = F/M dt"


def _check_run(run_admittance_control, AdmittanceController) -> tuple[bool, str]:
    controller = _controller(AdmittanceController)
    data = controller.data
    x0, q0 = data.xpos[controller.ee_body_id].copy(), data.xquat[controller.ee_body_id].copy()
    history = run_admittance_control(controller, [x0], q0, duration_per_point=0.02, dt=DT)
    expected = {"time": (10,), "x": (10, 3), "x_c": (10, 3), "force": (10, 3)}
    for key, shape in expected.items():
        if key not in history:
            return False, f"the history has no '{key}' (keys: {sorted(history)})"
        if np.asarray(history[key]).shape != shape:
            return False, f"history['{key}'] has shape {np.asarray(history[key]).shape}, expected {shape}"
    return True, "run_admittance_control records time, x, x_c, force once per step"


def run_all(AdmittanceController, run_admittance_control=None) -> None:
    """All public checks of notebook 07; raises SelfCheckFailed if any fails."""
    namespace = getattr(getattr(AdmittanceController, "compute_torques", None), "__globals__", {})
    run_admittance_control = run_admittance_control or namespace.get("run_admittance_control")
    stop_if_not_implemented(lambda: _controller(AdmittanceController), "AdmittanceController.__init__")
    report = Report("Public self-checks of the admittance controller (the grader runs more)")
    report.run("set_admittance: shapes, critical damping", lambda: _check_interface(AdmittanceController))
    report.run("reset: the compliant frame at the tip", lambda: _check_reset(AdmittanceController))
    report.run("compute_torques: one step of the virtual dynamics", lambda: _check_one_step(AdmittanceController))
    if run_admittance_control is not None:
        report.run(
            "run_admittance_control: history of the run",
            lambda: _check_run(run_admittance_control, AdmittanceController),
        )
    report.finish()
