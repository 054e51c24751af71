"""Surface following that feeds the path's velocity forward through an extra compute_torques keyword."""

import mujoco
import numpy as np


def surface_following(
    controller,
    x_path,
    quat_des,
    F_normal,
    dt=0.002,
    time_per_point=0.1,
    settle_time=3.0,
    *,
    velocity_feedforward=True,
    steady_band=0.1,
):
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tip")
    z_contact = data.geom_xpos[table][2] + model.geom_size[table][2] + model.geom_size[tip][0]
    F_des = np.array([0.0, 0.0, -F_normal, 0.0, 0.0, 0.0])
    path = np.asarray(x_path, dtype=float)
    history = {"time": [], "x": [], "y": [], "z": [], "force_z": []}

    def advance(xy, vxy):
        xdot_des = np.array([vxy[0], vxy[1], 0.0, 0.0, 0.0, 0.0]) if velocity_feedforward else None
        data.ctrl[:] = controller.compute_torques(np.r_[xy, z_contact], quat_des, F_des, dt, xdot_des=xdot_des)
        mujoco.mj_step(model, data)
        fz = float(controller.get_measured_force()[2])
        history["time"].append(data.time)
        for key, value in zip("xyz", data.xpos[ee]):
            history[key].append(value)
        history["force_z"].append(fz)
        return fz

    steady = 0
    for _ in range(int(round(settle_time / dt))):
        fz = advance(path[0], np.zeros(2))
        steady = steady + 1 if abs(fz + F_normal) <= steady_band * F_normal else 0
        if steady * dt >= 0.3:
            break
    n = int(round(time_per_point / dt))
    for p, q in zip(path[:-1], path[1:]):
        velocity = (q - p) / time_per_point
        for k in range(1, n + 1):
            advance(p + (q - p) * (k / n), velocity)
    return {k: np.array(v) for k, v in history.items()}
