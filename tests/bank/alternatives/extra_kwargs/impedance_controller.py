"""Impedance control with extra keyword arguments on every function a student might extend.

Written from the lab text and the notebooks' docstrings. Differences from the
reference: the orientation error is the lab text's small-angle form 2 vec(q_err)
(magnitude 2 sin(angle/2)), with the short way chosen by w >= 0 (not
np.sign, which is 0 at w = 0); ``compute_torques`` and ``run_impedance_control``
take extra keyword arguments (a posture override, a velocity feed-forward along
the trajectory, a step callback) whose defaults give the lab's behaviour.
"""

import mujoco
import numpy as np


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    site = model.sensor_objid[sensor_id]
    (torque_sensor,) = [
        i
        for i in range(model.nsensor)
        if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TORQUE and model.sensor_objid[i] == site
    ]
    R = data.site_xmat[site].reshape(3, 3)
    body = model.site_bodyid[site]
    m = model.body_subtreemass[body]
    g = model.opt.gravity
    s_f = data.sensordata[model.sensor_adr[sensor_id] :][:3]
    s_t = data.sensordata[model.sensor_adr[torque_sensor] :][:3]
    f_env = R @ s_f + m * g
    lever_com = data.subtree_com[body] - data.site_xpos[site]
    lever_tip = data.xpos[ee_body_id] - data.site_xpos[site]
    t_env = R @ s_t + np.cross(lever_com, m * g) - np.cross(lever_tip, f_env)
    return np.r_[f_env, t_env]


def compute_jacobian(model, data, body_id):
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacp, jacr, body_id)
    return np.concatenate([jacp, jacr], axis=0)


def quat_multiply(a, b):
    w1, v1 = a[0], np.asarray(a[1:])
    w2, v2 = b[0], np.asarray(b[1:])
    return np.r_[w1 * w2 - v1 @ v2, w1 * v2 + w2 * v1 + np.cross(v1, v2)]


def orientation_error(quat_des, quat_cur):
    """Small-angle error 2 vec(q_des q_cur*), short way round (w >= 0); magnitude 2 sin(angle / 2)."""
    quat_cur = np.asarray(quat_cur, dtype=float)
    q_err = quat_multiply(np.asarray(quat_des, dtype=float), np.r_[quat_cur[0], -quat_cur[1:]])
    return 2.0 * q_err[1:] * (1.0 if q_err[0] >= 0 else -1.0)


class ImpedanceController:
    def __init__(self, model, data, ee_body_id, **options):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.K = np.diag([500.0, 500.0, 500.0, 50.0, 50.0, 50.0])
        self.D = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])
        self.M = np.eye(6)
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.q_null = options.get("q_null", model.key_qpos[home].copy())
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori, **unused):
        self.K = np.diag([K_pos, K_pos, K_pos, K_ori, K_ori, K_ori]).astype(float)
        self.D = np.diag([D_pos, D_pos, D_pos, D_ori, D_ori, D_ori]).astype(float)

    def compute_pose_error(self, x_des, quat_des):
        ee = self.ee_body_id
        return np.r_[
            np.asarray(x_des, dtype=float) - self.data.xpos[ee], orientation_error(quat_des, self.data.xquat[ee])
        ]

    def compute_velocity_error(self, xdot_des):
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        return np.asarray(xdot_des, dtype=float) - J @ self.data.qvel

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None, *, q_posture=None, clip=True):
        xdot_des = np.zeros(6) if xdot_des is None else np.asarray(xdot_des, dtype=float)
        F_ext = np.zeros(6) if F_ext is None else np.asarray(F_ext, dtype=float)
        q_posture = self.q_null if q_posture is None else np.asarray(q_posture, dtype=float)
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        F = self.K @ self.compute_pose_error(x_des, quat_des) + self.D @ self.compute_velocity_error(xdot_des) + F_ext
        J_pinv = np.linalg.pinv(J)
        nv = self.model.nv
        tau_posture = self.K_null @ (q_posture - self.data.qpos[:nv]) - self.D_null @ self.data.qvel
        tau = J.T @ F + (np.eye(nv) - J.T @ J_pinv.T) @ tau_posture + self.data.qfrc_bias
        if clip:
            tau = np.clip(tau, self.tau_min, self.tau_max)
        return tau


def run_impedance_control(
    controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002, *, on_step=None, record_force=True
):
    """The lab's loop; ``on_step(history)`` is called after every step, ``record_force`` fills the force column."""
    model, data = controller.model, controller.data
    sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "ee_force")
    history = {"time": [], "x": [], "x_des": [], "force": [], "torque": []}
    for target in x_trajectory:
        target = np.asarray(target, dtype=float)
        for _ in range(int(round(duration_per_point / dt))):
            tau = controller.compute_torques(target, quat_fixed, xdot_des=None, F_ext=None, clip=True)
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
            history["time"].append(data.time)
            history["x"].append(data.xpos[controller.ee_body_id].copy())
            history["x_des"].append(target)
            force = sensor_wrench_world(model, data, sensor, controller.ee_body_id)[:3] if record_force else np.zeros(3)
            history["force"].append(force)
            history["torque"].append(tau)
            if on_step is not None:
                on_step(history)
    return {k: np.asarray(v) for k, v in history.items()}
