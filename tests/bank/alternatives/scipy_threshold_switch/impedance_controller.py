"""Impedance control with SciPy's rotations and mj_jac at the tip point.

Written from the lab text and the notebooks' docstrings. Differences from the
reference: the orientation error is ``(R_des R_cur^-1).as_rotvec()`` from
``scipy.spatial.transform`` (scalar-last quaternions, converted here); the
Jacobian comes from ``mj_jac`` at the body's world position; the posture
term is projected with the dynamically consistent N^T, Lambda from the
explicit mass matrix (``mj_fullM``).
"""

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation


def _scalar_last(quat_wxyz):
    w, x, y, z = np.asarray(quat_wxyz, dtype=float)
    return np.array([x, y, z, w])


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    site_id = model.sensor_objid[sensor_id]
    body_id = model.site_bodyid[site_id]
    torque_ids = np.flatnonzero((model.sensor_type == mujoco.mjtSensor.mjSENS_TORQUE) & (model.sensor_objid == site_id))
    adr_f = model.sensor_adr[sensor_id]
    adr_t = model.sensor_adr[torque_ids[0]]
    rotation = Rotation.from_matrix(data.site_xmat[site_id].reshape(3, 3))
    weight = model.body_subtreemass[body_id] * model.opt.gravity
    force = rotation.apply(data.sensordata[adr_f : adr_f + 3]) + weight
    p_site = data.site_xpos[site_id]
    torque_at_site = rotation.apply(data.sensordata[adr_t : adr_t + 3]) + np.cross(
        data.subtree_com[body_id] - p_site, weight
    )
    return np.concatenate([force, torque_at_site + np.cross(force, data.xpos[ee_body_id] - p_site)])


def compute_jacobian(model, data, body_id):
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, jacr, data.xpos[body_id], body_id)
    return np.vstack((jacp, jacr))


def orientation_error(quat_des, quat_cur):
    r_des = Rotation.from_quat(_scalar_last(quat_des))
    r_cur = Rotation.from_quat(_scalar_last(quat_cur))
    return (r_des * r_cur.inv()).as_rotvec()


def _mass_matrix(model, data):
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)  # MuJoCo >= 3.11 signature
    return M


class ImpedanceController:
    def __init__(self, model, data, ee_body_id):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.K = np.diag([500.0, 500.0, 500.0, 50.0, 50.0, 50.0])
        self.D = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])
        self.M = np.eye(6)
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = model.keyframe("home").qpos.copy()
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
        self.K = np.diag(np.array([K_pos, K_pos, K_pos, K_ori, K_ori, K_ori], dtype=float))
        self.D = np.diag(np.array([D_pos, D_pos, D_pos, D_ori, D_ori, D_ori], dtype=float))

    def compute_pose_error(self, x_des, quat_des):
        body = self.ee_body_id
        return np.concatenate(
            [np.asarray(x_des, dtype=float) - self.data.xpos[body], orientation_error(quat_des, self.data.xquat[body])]
        )

    def compute_velocity_error(self, xdot_des):
        return (
            np.asarray(xdot_des, dtype=float)
            - compute_jacobian(self.model, self.data, self.ee_body_id) @ self.data.qvel
        )

    def _nullspace_torque(self, J):
        M = _mass_matrix(self.model, self.data)
        M_inv = np.linalg.inv(M)
        Lambda = np.linalg.inv(J @ M_inv @ J.T)
        J_bar = M_inv @ J.T @ Lambda
        nv = self.model.nv
        tau0 = self.K_null @ (self.q_null - self.data.qpos[:nv]) - self.D_null @ self.data.qvel
        return (np.eye(nv) - J.T @ J_bar.T) @ tau0

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        wrench = self.K @ self.compute_pose_error(x_des, quat_des)
        wrench += self.D @ self.compute_velocity_error(np.zeros(6) if xdot_des is None else xdot_des)
        if F_ext is not None:
            wrench += np.asarray(F_ext, dtype=float)
        tau = J.T @ wrench + self._nullspace_torque(J) + self.data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)


def run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    model, data = controller.model, controller.data
    steps = int(round(duration_per_point / dt))
    total = steps * len(x_trajectory)
    history = {
        "time": np.zeros(total),
        "x": np.zeros((total, 3)),
        "x_des": np.zeros((total, 3)),
        "force": np.zeros((total, 3)),
        "torque": np.zeros((total, model.nu)),
    }
    sensor_id = model.sensor("ee_force").id
    row = 0
    for x_des in x_trajectory:
        for _ in range(steps):
            tau = controller.compute_torques(x_des, quat_fixed)
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
            history["time"][row] = data.time
            history["x"][row] = data.xpos[controller.ee_body_id]
            history["x_des"][row] = x_des
            history["force"][row] = sensor_wrench_world(model, data, sensor_id, controller.ee_body_id)[:3]
            history["torque"][row] = tau
            row += 1
    return history
