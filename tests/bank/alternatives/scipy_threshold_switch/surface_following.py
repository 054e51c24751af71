"""Surface following with a set-point that moves along the path's arc length (np.interp), not per segment."""

import mujoco
import numpy as np


def surface_following(controller, x_path, quat_des, F_normal, dt=0.002, time_per_point=0.1, settle_time=3.0):
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    table = model.geom("table")
    z_surface = data.geom_xpos[table.id][2] + table.size[2] + model.geom("tip").size[0]
    F_des = np.array([0.0, 0.0, -abs(F_normal), 0.0, 0.0, 0.0])
    path = np.asarray(x_path, dtype=float)[:, :2]
    t_path = np.arange(len(path)) * time_per_point  # [s] when the set-point passes each waypoint
    records = []

    def step(xy):
        data.ctrl[:] = controller.compute_torques(np.array([xy[0], xy[1], z_surface]), quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        f_z = controller.get_measured_force()[2]
        records.append((data.time, *data.xpos[ee], f_z))
        return f_z

    settled_steps = 0
    for _ in range(int(settle_time / dt)):
        f_z = step(path[0])
        settled_steps = settled_steps + 1 if abs(f_z + abs(F_normal)) < 0.1 * abs(F_normal) else 0
        if settled_steps * dt >= 0.3:
            break
    for k in range(1, int(round(t_path[-1] / dt)) + 1):
        t = k * dt
        step(np.array([np.interp(t, t_path, path[:, 0]), np.interp(t, t_path, path[:, 1])]))
    time, x, y, z, force_z = (np.array(column) for column in zip(*records))
    return {"time": time, "x": x, "y": y, "z": z, "force_z": force_z}
