"""Public self-checks of notebook 10 (multi-point contact): shapes, frames, signs and a quick press.

The grader runs more (CoP targets, tilted and moved tables, long presses); these tell a student quickly
whether the contact forces are in world axes, the CoP has the right sign and the controller keeps four feet down.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import estimation_contact, experiments, scene
from forcelab.selfcheck._common import Report, as_float_array, stop_if_not_implemented

CONTACT_TOLERANCE = 0.01  # [-] of the largest contact force
COP_TOLERANCE = 5e-4  # [m]


def _pressed():
    """The flat tool held pressed on the level table by the lab's holder (about 16 N)."""
    model, data = scene.make_scene({"asset": scene.FLAT_TOOL_ASSET})
    x_hold, quat_hold, _ = estimation_contact.flat_tool_setpoint(model, data)
    x_hold[2] -= 16.0 / experiments.HOLD_STIFFNESS
    for _ in range(400):
        data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
        mujoco.mj_step(model, data)
    return model, data


def _check_contact_forces(contact_forces, contact_points) -> tuple[bool, str]:
    model, data = _pressed()
    true_forces, true_points, _ = scene.tool_contacts(model, data)
    forces = np.asarray(contact_forces(model, data), dtype=float)
    points = np.asarray(contact_points(model, data), dtype=float)
    if forces.ndim != 2 or forces.shape[1] != 3 or points.shape != forces.shape:
        return False, f"contact_forces gave shape {forces.shape}, contact_points {points.shape}: expected (n, 3) both"
    if len(forces) != len(true_forces):
        return False, f"{len(forces)} contacts, MuJoCo has {len(true_forces)} foot-table contacts here"
    if forces[:, 2].sum() > 0:
        return False, "the feet push down on the table: each force on the table has z < 0 (yours sum to z > 0)"
    scale = np.abs(true_forces).max()
    error = float(np.abs(forces.sum(axis=0) - true_forces.sum(axis=0)).max() / scale)
    if error > CONTACT_TOLERANCE:
        return False, (
            f"the sum of your contact forces {np.round(forces.sum(axis=0), 2)} N differs from MuJoCo's "
            f"{np.round(true_forces.sum(axis=0), 2)} N (world axes; mj_contactForce is in the contact frame)"
        )
    as_float_array(points, forces.shape, "contact_points(...)")
    return True, f"{len(forces)} contacts, world axes, their sum within {error:.2%} of MuJoCo's"


def _check_cop(center_of_pressure) -> tuple[bool, str]:
    expected = np.array([0.01, 0.005])  # [m] 20 N down at this CoP, 5 mm below the tool centre
    wrench = estimation_contact.wrench_with_cop((0.0, 0.0, -20.0), expected, -0.005)
    cop = as_float_array(center_of_pressure(wrench, -0.005), (2,), "center_of_pressure(...)")
    if np.abs(cop - expected).max() > COP_TOLERANCE:
        return False, (
            f"20 N down with a torque {wrench[3:5]} N·m about the tool centre: you found the CoP at "
            f"{np.round(cop * 1e3, 2)} mm; a force f at p gives t = p x f"
        )
    return True, "the CoP of a test wrench is where t = p x f puts it"


def _check_press(MultiContactController, run_multi_contact) -> tuple[bool, str]:
    model, data = scene.make_scene({"asset": scene.FLAT_TOOL_ASSET})
    ids = scene.ids(model)
    controller = MultiContactController(model, data, ids["ee_body"], ids["force_sensor"])
    x_des, quat_des, F_des = estimation_contact.flat_tool_setpoint(model, data)
    history = run_multi_contact(controller, x_des, quat_des, F_des, duration=0.02)
    shapes = {"time": (10,), "force_z": (10,), "cop": (10, 2), "n_contacts": (10,), "foot_forces": (10, 4)}
    for key, shape in shapes.items():
        if key not in history:
            return False, f"the history has no '{key}' (keys: {sorted(history)})"
        if np.asarray(history[key]).shape != shape:
            return False, f"history['{key}'] has shape {np.asarray(history[key]).shape}, expected {shape}"
    return True, "run_multi_contact records time, force_z, cop, n_contacts, foot_forces once per step"


def run_all(contact_forces, contact_points=None, center_of_pressure=None, MultiContactController=None,
            run_multi_contact=None) -> None:  # fmt: skip
    """All public checks of notebook 10 that the given functions allow; raises SelfCheckFailed if any fails."""
    stop_if_not_implemented(lambda: contact_forces(*_pressed()), "contact_forces")
    report = Report("Public self-checks of multi-point contact (the grader runs more)")
    if contact_points is not None:
        report.run(
            "contact_forces, contact_points: world axes", lambda: _check_contact_forces(contact_forces, contact_points)
        )
    if center_of_pressure is not None:
        report.run("center_of_pressure: a test wrench", lambda: _check_cop(center_of_pressure))
    if MultiContactController is not None and run_multi_contact is not None:
        report.run(
            "MultiContactController + run_multi_contact: history",
            lambda: _check_press(MultiContactController, run_multi_contact),
        )
    report.finish()
