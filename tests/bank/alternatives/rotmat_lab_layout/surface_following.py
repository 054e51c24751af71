"""Surface following in the lab text's layout: its own approach, clipping in the loop."""

import mujoco
import numpy as np


def _contact_height(model, data):
    """[m] world z of the tip centre when the spherical tip rests on the table top."""
    table = model.geom("table").id
    tip = model.geom("tip").id
    return float(data.geom_xpos[table][2] + model.geom_size[table][2] + model.geom_size[tip][0])


def surface_following(controller, x_path, quat_des, F_normal, dt=0.002, time_per_point=0.1, settle_time=3.0):
    """Lower the set-point onto the table above the first point, wait for a steady press, then slide."""
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    low, high = model.actuator_ctrlrange.T
    z_contact = _contact_height(model, data)
    F_des = np.array([0.0, 0.0, -float(F_normal), 0.0, 0.0, 0.0])
    history = {"time": [], "x": [], "y": [], "z": [], "force_z": []}

    def step(x_des):
        tau = np.clip(controller.compute_torques(x_des, quat_des, F_des, dt), low, high)
        data.ctrl[: len(tau)] = tau
        mujoco.mj_step(model, data)
        force_z = controller.get_measured_force()[2]
        history["time"].append(data.time)
        history["x"].append(data.xpos[ee][0])
        history["y"].append(data.xpos[ee][1])
        history["z"].append(data.xpos[ee][2])
        history["force_z"].append(force_z)
        return force_z

    path = np.asarray(x_path, dtype=float)
    # own approach: the z set-point starts at the tip and is lowered at 5 cm/s to the contact height
    z_set = float(data.xpos[ee][2])
    steady_steps, needed = 0, int(round(0.3 / dt))
    for _ in range(int(round(settle_time / dt))):
        z_set = max(z_contact, z_set - 0.05 * dt)
        force_z = step(np.array([path[0, 0], path[0, 1], z_set]))
        steady_steps = steady_steps + 1 if abs(force_z + F_normal) < 0.1 * F_normal + 0.2 else 0
        if steady_steps >= needed:
            break
    per_segment = max(1, int(round(time_per_point / dt)))
    for start, end in zip(path[:-1], path[1:]):
        for k in range(1, per_segment + 1):
            xy = start + (end - start) * k / per_segment
            step(np.array([xy[0], xy[1], z_contact]))
    return {key: np.array(values) for key, values in history.items()}
