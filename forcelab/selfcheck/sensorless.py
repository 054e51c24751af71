"""Public self-checks of notebook 09 (sensorless force estimation): shapes, signs and quick physics.

The grader runs more (the time constant, noise, the arm in motion, regulation with the sensor off); these
tell a student quickly whether the observer's interface, its sign and its static estimate are right.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import estimation_contact, motors, scene
from forcelab.selfcheck._common import Report, as_float_array, stop_if_not_implemented

PUSH = (0.0, 0.0, -5.0)  # [N] a hand pushing the tip down (the tip applies +5 N upward on it)
STATIC_TOLERANCE = 0.25  # [N] the grader's
K_O = 50.0  # [1/s]


def _observer(MomentumObserver):
    model, data = scene.make_scene({"sensors_off": True})
    return MomentumObserver(model, data, K_O)


def _check_at_rest(MomentumObserver) -> tuple[bool, str]:
    """At rest, nothing touching, exact currents: r stays 0 (the model explains every torque)."""
    observer = _observer(MomentumObserver)
    model, data = observer.model, observer.data
    exact = motors.current_sensor(model, motors.MotorModel(torque_noise=0.0, current_resolution=0.0))
    for _ in range(50):
        r = as_float_array(observer.update(exact.read_torques(data), 0.002), (model.nv,), "update(...)")
        data.ctrl[:] = data.qfrc_bias
        mujoco.mj_step(model, data)
    wrench = as_float_array(observer.estimate_wrench(model.body(scene.EE_BODY).id), (6,), "estimate_wrench(...)")
    if np.abs(r).max() > 0.05 or np.abs(wrench[:3]).max() > 0.1:
        return False, (
            f"held still with nothing touching, r = {np.round(r, 3)} N·m and the tip force "
            f"{np.round(wrench[:3], 3)} N: both should stay ~0 (is gravity, qfrc_bias, in the integral?)"
        )
    return True, "at rest with nothing touching, r stays ~0"


def _check_hand_push(MomentumObserver) -> tuple[bool, str]:
    """A hand pushes the held tip down with 5 N: after 1 s the estimate reads +5 N (the tip's force on the hand)."""
    experiment = estimation_contact.ObserverRun(motion="hold", push=PUSH, duration=1.0, K_O=K_O)
    figures = experiment.run(estimation_contact.EstimationContactLab(MomentumObserver=MomentumObserver)).figures
    if not figures.get("returned"):
        return False, "estimate_wrench did not return 6 numbers at every step"
    if figures["estimate_z"] * figures["truth_z"] < 0:
        return False, (
            f"a hand pushed the tip down with 5 N and you estimated f_z = {figures['estimate_z']:.2f} N: the wrench is "
            "what the tip applies ON its environment (+5 N up on the hand), i.e. -pinv(Jᵀ) r"
        )
    if figures["static_error"] > STATIC_TOLERANCE:
        return False, (
            f"a hand pushed the tip down with 5 N: your estimate is off by {figures['static_error']:.2f} N "
            f"(±{STATIC_TOLERANCE:g} N; the sensor is off here, as in the grader)"
        )
    return True, f"a 5 N hand push (sensor off) is estimated within {figures['static_error']:.3f} N"


def _check_controller(SensorlessForceController, run_sensorless_force_control) -> tuple[bool, str]:
    model, data = scene.make_scene({"sensors_off": True})
    ids = scene.ids(model)
    controller = SensorlessForceController(model, data, ids["ee_body"], ids["force_sensor"])
    x0, q0 = data.xpos[ids["ee_body"]].copy(), data.xquat[ids["ee_body"]].copy()
    history = run_sensorless_force_control(controller, x0, q0, np.array([0, 0, -10.0, 0, 0, 0]), duration=0.02)
    for key in ("time", "z", "force_z", "force_estimate", "force_des"):
        if key not in history:
            return False, f"the history has no '{key}' (keys: {sorted(history)})"
        if np.asarray(history[key]).shape != (10,):
            return False, f"history['{key}'] has shape {np.asarray(history[key]).shape}, expected (10,)"
    return True, "run_sensorless_force_control records time, z, force_z, force_estimate, force_des once per step"


def run_all(MomentumObserver, SensorlessForceController=None, run_sensorless_force_control=None) -> None:
    """All public checks of notebook 09; raises SelfCheckFailed if any fails."""
    stop_if_not_implemented(lambda: _observer(MomentumObserver).update(np.zeros(7), 0.002), "MomentumObserver")
    report = Report("Public self-checks of the momentum observer (the grader runs more)")
    report.run("update: at rest, nothing touching", lambda: _check_at_rest(MomentumObserver))
    report.run("estimate_wrench: a hand's 5 N push, sensor off", lambda: _check_hand_push(MomentumObserver))
    if SensorlessForceController is not None and run_sensorless_force_control is not None:
        report.run(
            "SensorlessForceController + run_sensorless_force_control: history",
            lambda: _check_controller(SensorlessForceController, run_sensorless_force_control),
        )
    report.finish()
