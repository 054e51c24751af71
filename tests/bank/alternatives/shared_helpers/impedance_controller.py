"""Impedance control built from module-level helpers that the force controller imports too.

Written from the lab text and the notebooks' docstrings. Structure that differs
from the reference: the pose error, the velocity error and the posture torque
are plain functions of (model, data, ...) shared with ``force_controller.py``;
the orientation error is the exact quaternion logarithm; the posture term
uses the dynamically consistent projector built with ``mj_solveM``.
"""

import math

import mujoco
import numpy as np

FORCE_SENSOR_NAME = "ee_force"
HOME_KEY_NAME = "home"


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    site = int(model.sensor_objid[sensor_id])
    body = int(model.site_bodyid[site])
    torque_sensor = [
        i
        for i in range(model.nsensor)
        if int(model.sensor_objid[i]) == site and model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TORQUE
    ][0]

    def reading(i):
        adr = model.sensor_adr[i]
        return np.array(data.sensordata[adr : adr + 3])

    rotation = data.site_xmat[site].reshape(3, 3)
    mg = model.body_subtreemass[body] * np.array(model.opt.gravity)
    force = rotation @ reading(sensor_id) + mg
    torque_site = rotation @ reading(torque_sensor) + np.cross(data.subtree_com[body] - data.site_xpos[site], mg)
    torque_tip = torque_site - np.cross(data.xpos[ee_body_id] - data.site_xpos[site], force)
    return np.hstack([force, torque_tip])


def compute_jacobian(model, data, body_id):
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacBody(model, data, jac[:3], jac[3:], body_id)
    return jac


def orientation_error(quat_des, quat_cur):
    """Rotation vector (3,) [rad], world axes, from quat_cur to quat_des, the short way (norm <= pi)."""
    conj = np.zeros(4)
    mujoco.mju_negQuat(conj, np.asarray(quat_cur, dtype=float))
    q_err = np.zeros(4)
    mujoco.mju_mulQuat(q_err, np.asarray(quat_des, dtype=float), conj)
    if q_err[0] < 0:
        q_err = -q_err
    s = np.linalg.norm(q_err[1:])
    if s < 1e-12:
        return 2.0 * q_err[1:]
    return q_err[1:] / s * (2.0 * math.atan2(s, q_err[0]))


def tip_pose_error(model, data, body_id, x_des, quat_des):
    """(6,) [m, rad] desired minus current pose of the body origin, world axes."""
    return np.hstack(
        [np.asarray(x_des, dtype=float) - data.xpos[body_id], orientation_error(quat_des, data.xquat[body_id])]
    )


def tip_velocity_error(model, data, body_id, xdot_des=None, jacobian=None):
    """(6,) [m/s, rad/s] xdot_des minus J qdot."""
    J = compute_jacobian(model, data, body_id) if jacobian is None else jacobian
    desired = np.zeros(6) if xdot_des is None else np.asarray(xdot_des, dtype=float)
    return desired - J @ data.qvel


def posture_torque(model, data, jacobian, q_null, K_null, D_null):
    """(nv,) [N·m] joint-space spring-damper towards q_null, projected by the dynamically consistent N^T."""
    nv = model.nv
    J_Minv = np.zeros_like(jacobian)
    mujoco.mj_solveM(model, data, J_Minv, jacobian)  # J M^-1 (M symmetric)
    Lambda = np.linalg.pinv(J_Minv @ jacobian.T)
    N_T = np.eye(nv) - jacobian.T @ Lambda @ J_Minv
    tau0 = K_null @ (q_null - data.qpos[:nv]) - D_null @ data.qvel
    return N_T @ tau0


def clip_to_actuators(model, tau):
    low, high = model.actuator_ctrlrange.T
    return np.minimum(np.maximum(tau, low), high)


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
        self.q_null = np.array(model.key_qpos[model.key(HOME_KEY_NAME).id])
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
        self.K = np.diag(np.repeat([float(K_pos), float(K_ori)], 3))
        self.D = np.diag(np.repeat([float(D_pos), float(D_ori)], 3))

    def compute_pose_error(self, x_des, quat_des):
        return tip_pose_error(self.model, self.data, self.ee_body_id, x_des, quat_des)

    def compute_velocity_error(self, xdot_des):
        return tip_velocity_error(self.model, self.data, self.ee_body_id, xdot_des)

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        model, data = self.model, self.data
        J = compute_jacobian(model, data, self.ee_body_id)
        wrench = self.K @ tip_pose_error(model, data, self.ee_body_id, x_des, quat_des)
        wrench = wrench + self.D @ tip_velocity_error(model, data, self.ee_body_id, xdot_des, J)
        if F_ext is not None:
            wrench = wrench + np.asarray(F_ext, dtype=float)
        tau = J.T @ wrench + posture_torque(model, data, J, self.q_null, self.K_null, self.D_null)
        return clip_to_actuators(model, tau + data.qfrc_bias)


def run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    model, data = controller.model, controller.data
    sensor = model.sensor(FORCE_SENSOR_NAME).id
    steps = int(round(duration_per_point / dt))
    rows = []
    for waypoint in x_trajectory:
        waypoint = np.array(waypoint, dtype=float)
        for _ in range(steps):
            tau = controller.compute_torques(waypoint, quat_fixed)
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
            force = sensor_wrench_world(model, data, sensor, controller.ee_body_id)[:3]
            rows.append((data.time, data.xpos[controller.ee_body_id].copy(), waypoint, force, np.array(tau)))
    time, x, x_des, force, torque = (np.array(column) for column in zip(*rows))
    return {"time": time, "x": x, "x_des": x_des, "force": force, "torque": torque}
