"""Impedance control in the lab text's layout, written from the lab text and the notebooks' docstrings.

Differences from the reference's structure (all allowed by the lab):
* the orientation error is the rotation-matrix form of Siciliano et al.,
  e_o = 1/2 sum_i n_i x n_d,i (magnitude sin(angle), world axes);
* ``compute_torques`` does not clip: like the lab text, the run loop clips
  each joint to its actuator's ctrlrange before writing ``data.ctrl``;
* the posture term uses the lab text's projector N = I - pinv(J) J.
"""

import mujoco
import numpy as np


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    """(6,) [N, N·m] wrench the probe applies on its environment, world axes, torque about the tip centre."""
    site_id = model.sensor_objid[sensor_id]
    body_id = model.site_bodyid[site_id]
    torque_id = None
    for i in range(model.nsensor):
        if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TORQUE and model.sensor_objid[i] == site_id:
            torque_id = i
    f_adr = model.sensor_adr[sensor_id]
    t_adr = model.sensor_adr[torque_id]
    R_site = data.site_xmat[site_id].reshape(3, 3)
    p_site = data.site_xpos[site_id]
    weight = model.body_subtreemass[body_id] * model.opt.gravity  # [N]
    f_env = R_site @ data.sensordata[f_adr : f_adr + 3] + weight
    t_about_site = R_site @ data.sensordata[t_adr : t_adr + 3] + np.cross(data.subtree_com[body_id] - p_site, weight)
    t_env = t_about_site - np.cross(data.xpos[ee_body_id] - p_site, f_env)
    return np.concatenate([f_env, t_env])


def compute_jacobian(model, data, body_id):
    """(6, nv): linear rows then angular rows, world axes, at the body origin."""
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jacp, jacr, body_id)
    return np.vstack([jacp, jacr])


def orientation_error(quat_des, quat_cur):
    """(3,) [rad] world axes: 1/2 sum of n_i x n_d,i over the three body axes (magnitude sin(angle))."""
    R_cur = np.zeros(9)
    R_des = np.zeros(9)
    mujoco.mju_quat2Mat(R_cur, np.asarray(quat_cur, dtype=float))
    mujoco.mju_quat2Mat(R_des, np.asarray(quat_des, dtype=float))
    R_cur = R_cur.reshape(3, 3)
    R_des = R_des.reshape(3, 3)
    return 0.5 * sum(np.cross(R_cur[:, i], R_des[:, i]) for i in range(3))


class ImpedanceController:
    """tau = J^T (K e + D e_dot + F_ext) + N (posture) + qfrc_bias; not clipped here (the run loop clips)."""

    def __init__(self, model, data, ee_body_id):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.K = np.diag([500.0, 500.0, 500.0, 50.0, 50.0, 50.0])
        self.D = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])
        self.M = np.eye(6)
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = model.key("home").qpos.copy()
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
        self.K = np.diag([K_pos] * 3 + [K_ori] * 3).astype(float)
        self.D = np.diag([D_pos] * 3 + [D_ori] * 3).astype(float)

    def compute_pose_error(self, x_des, quat_des):
        x_cur = self.data.xpos[self.ee_body_id]
        quat_cur = self.data.xquat[self.ee_body_id]
        return np.concatenate([np.asarray(x_des, dtype=float) - x_cur, orientation_error(quat_des, quat_cur)])

    def compute_velocity_error(self, xdot_des):
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        return np.asarray(xdot_des, dtype=float) - J @ self.data.qvel

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        if xdot_des is None:
            xdot_des = np.zeros(6)
        if F_ext is None:
            F_ext = np.zeros(6)
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        wrench = self.K @ self.compute_pose_error(x_des, quat_des) + self.D @ self.compute_velocity_error(xdot_des)
        tau = J.T @ (wrench + np.asarray(F_ext, dtype=float))
        nv = self.model.nv
        N = np.eye(nv) - np.linalg.pinv(J) @ J
        posture = self.K_null @ (self.q_null - self.data.qpos[:nv]) - self.D_null @ self.data.qvel
        return tau + N @ posture + self.data.qfrc_bias


def run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    """The lab text's loop, clipping each joint to its own ctrlrange (not +-100) before it is applied."""
    model, data = controller.model, controller.data
    force_sensor = model.sensor("ee_force").id
    low, high = model.actuator_ctrlrange.T
    history = {"time": [], "x": [], "x_des": [], "force": [], "torque": []}
    steps_per_waypoint = int(round(duration_per_point / dt))
    for x_des in x_trajectory:
        x_des = np.asarray(x_des, dtype=float)
        for _ in range(steps_per_waypoint):
            tau = controller.compute_torques(x_des, quat_fixed)
            tau = np.clip(tau, low, high)
            data.ctrl[: len(tau)] = tau
            mujoco.mj_step(model, data)
            history["time"].append(data.time)
            history["x"].append(data.xpos[controller.ee_body_id].copy())
            history["x_des"].append(x_des.copy())
            history["force"].append(sensor_wrench_world(model, data, force_sensor, controller.ee_body_id)[:3])
            history["torque"].append(tau.copy())
    return {key: np.array(values) for key, values in history.items()}
