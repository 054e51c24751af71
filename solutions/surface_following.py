"""Surface following: slide the tip along an XY path while pressing with a set normal force (Step 6)."""

import mujoco
import numpy as np


def surface_following(controller, x_path, quat_des, F_normal, dt=0.002, time_per_point=0.1, settle_time=3.0):
    """Follow ``x_path`` ((N, 2) [m], world XY) on the table, pressing with ``F_normal`` [N] (> 0 pushes).

    First the tip approaches above the path's first point until it has pressed
    steadily for 0.3 s (at most ``settle_time`` [s]); then the XY set-point moves
    along the path, ``time_per_point`` [s] per segment, interpolated so that it
    does not jump. The z set-point is the contact height read from the model.
    Returns arrays ``time`` [s], ``x``, ``y``, ``z`` [m] of the tip, and ``force_z``
    [N], the measured force along world z (negative while pushing down).
    """
    model, data = controller.model, controller.data
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    z_contact = data.geom_xpos[table][2] + model.geom_size[table][2] + model.geom_size[tip][0]
    F_des = np.array([0.0, 0.0, -float(F_normal), 0.0, 0.0, 0.0])
    path_xy = np.asarray(x_path, dtype=float)[:, :2]
    history = {"time": [], "x": [], "y": [], "z": [], "force_z": []}

    def step(xy):
        x_des = np.array([xy[0], xy[1], z_contact])
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        p_tip = data.xpos[controller.ee_body_id]
        force_z = controller.get_measured_force()[2]
        for key, value in zip(history, (data.time, p_tip[0], p_tip[1], p_tip[2], force_z)):
            history[key].append(value)
        return force_z

    pressed_steps, needed_steps = 0, int(round(0.3 / dt))
    for _ in range(int(round(settle_time / dt))):
        pressed_steps = pressed_steps + 1 if -step(path_xy[0]) > 0.8 * F_normal else 0
        if pressed_steps >= needed_steps:
            break
    steps_per_point = max(1, int(round(time_per_point / dt)))
    for start, end in zip(path_xy[:-1], path_xy[1:]):
        for k in range(1, steps_per_point + 1):
            step(start + (end - start) * k / steps_per_point)
    return {key: np.array(values) for key, values in history.items()}
