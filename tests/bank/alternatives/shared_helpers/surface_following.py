"""Surface following: approach above the first point, then a set-point interpolated along the path."""

import mujoco
import numpy as np


def contact_height(model, data):
    table, tip = model.geom("table"), model.geom("tip")
    return float(data.geom_xpos[table.id][2] + table.size[2] + tip.size[0])


def surface_following(controller, x_path, quat_des, F_normal, dt=0.002, time_per_point=0.1, settle_time=3.0):
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    path = np.asarray(x_path, dtype=float)
    z = contact_height(model, data)
    F_des = np.array([0.0, 0.0, -F_normal, 0.0, 0.0, 0.0])
    log = {key: [] for key in ("time", "x", "y", "z", "force_z")}

    def go(xy):
        data.ctrl[:] = controller.compute_torques(np.array([xy[0], xy[1], z]), quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        measured = controller.get_measured_force()
        for key, value in zip(("time", "x", "y", "z", "force_z"), (data.time, *data.xpos[ee], measured[2])):
            log[key].append(float(value))
        return measured[2]

    pressed_for = 0.0
    elapsed = 0.0
    while elapsed < settle_time and pressed_for < 0.3:
        force_z = go(path[0])
        elapsed += dt
        pressed_for = pressed_for + dt if abs(-force_z - F_normal) < max(0.1 * F_normal, 0.3) else 0.0
    steps = max(1, int(round(time_per_point / dt)))
    for a, b in zip(path[:-1], path[1:]):
        for s in np.arange(1, steps + 1) / steps:
            go((1.0 - s) * a + s * b)
    return {key: np.array(values) for key, values in log.items()}
