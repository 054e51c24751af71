"""Reading the wrist sensor, the Jacobian and Cartesian impedance control (Steps 1-4)."""

import mujoco
import numpy as np


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    """The wrench (6,) the probe applies on its environment, world axes.

    Returns [f_env (3,) [N], t_env (3,) [N·m] about the ``ee_body_id`` origin].
    ``sensor_id`` is the ``force`` sensor; its ``torque`` twin on the same site
    is looked up in the model. The raw sensors give the force and torque the
    parent (link7) exerts on the probe, in the site frame, with the probe's
    own weight in them:

        f_env  = R s_f + m g
        t_site = R s_t + (c - p_site) x (m g)
        t_env  = t_site - (p_tip - p_site) x f_env
    """
    site = model.sensor_objid[sensor_id]
    probe = model.site_bodyid[site]
    R_site_world = data.site_xmat[site].reshape(3, 3)
    p_site_world = data.site_xpos[site]
    weight_world = model.body_subtreemass[probe] * model.opt.gravity  # [N]

    adr = model.sensor_adr[sensor_id]
    f_env_world = R_site_world @ data.sensordata[adr : adr + 3] + weight_world
    t_site_world = np.zeros(3)
    for i in range(model.nsensor):
        if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TORQUE and model.sensor_objid[i] == site:
            adr = model.sensor_adr[i]
            c_probe_world = data.subtree_com[probe]
            t_site_world = R_site_world @ data.sensordata[adr : adr + 3] + np.cross(
                c_probe_world - p_site_world, weight_world
            )
    p_tip_world = data.xpos[ee_body_id]
    t_tip_world = t_site_world - np.cross(p_tip_world - p_site_world, f_env_world)
    return np.concatenate([f_env_world, t_tip_world])


def compute_jacobian(model, data, body_id):
    """Geometric Jacobian (6, nv) of the body's origin: rows 0-2 linear [m/rad], rows 3-5 angular [-], world axes."""
    jac_pos = np.zeros((3, model.nv))
    jac_rot = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, jac_rot, body_id)
    return np.vstack([jac_pos, jac_rot])


def orientation_error(quat_des, quat_cur):
    """Rotation vector (3,) [rad], world axes, that turns ``quat_cur`` into ``quat_des`` (MuJoCo [w, x, y, z]).

    q_err = q_des * conj(q_cur) is the rotation from current to desired, seen
    in world axes. q and -q are the same rotation: take the short way (w >= 0).
    """
    quat_cur_conj = np.zeros(4)
    quat_err = np.zeros(4)
    mujoco.mju_negQuat(quat_cur_conj, np.asarray(quat_cur, dtype=float))
    mujoco.mju_mulQuat(quat_err, np.asarray(quat_des, dtype=float), quat_cur_conj)
    if quat_err[0] < 0.0:
        quat_err = -quat_err
    sin_half_angle = np.linalg.norm(quat_err[1:])
    if sin_half_angle < 1e-12:
        return 2.0 * quat_err[1:]
    angle = 2.0 * np.arctan2(sin_half_angle, quat_err[0])
    return quat_err[1:] / sin_half_angle * angle


class ImpedanceController:
    """Cartesian impedance control of the ``ee_body_id`` origin (the probe tip).

    tau = J^T (K e + D e_dot + F_ext) + N tau_posture + qfrc_bias, clipped to
    the actuators' ``ctrlrange``. N is the dynamically consistent nullspace
    projector, so the posture term does not move the tip.
    """

    def __init__(self, model, data, ee_body_id):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.K = np.diag([500.0, 500.0, 500.0, 50.0, 50.0, 50.0])  # [N/m], [N·m/rad]
        self.D = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])  # [N·s/m], [N·m·s/rad]
        self.M = np.eye(6)  # desired inertia: kept at the arm's own (no inertia shaping without F/T feedback)
        self.K_null = 10.0 * np.eye(model.nv)  # [N·m/rad] posture stiffness
        self.D_null = 5.0 * np.eye(model.nv)  # [N·m·s/rad] posture damping
        home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.q_null = model.key_qpos[home].copy() if home >= 0 else data.qpos.copy()  # [rad]
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()  # [N·m]

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
        """Diagonal stiffness [N/m, N·m/rad] and damping [N·s/m, N·m·s/rad]."""
        self.K = np.diag([K_pos] * 3 + [K_ori] * 3).astype(float)
        self.D = np.diag([D_pos] * 3 + [D_ori] * 3).astype(float)

    def compute_pose_error(self, x_des, quat_des):
        """[x_des - x (3,) [m], orientation error (3,) [rad]], world axes."""
        x_cur = self.data.xpos[self.ee_body_id]
        quat_cur = self.data.xquat[self.ee_body_id]
        return np.concatenate([np.asarray(x_des, dtype=float) - x_cur, orientation_error(quat_des, quat_cur)])

    def compute_velocity_error(self, xdot_des):
        """xdot_des (6,) minus the tip's twist J qdot (6,): [m/s], [rad/s], world axes."""
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        return np.asarray(xdot_des, dtype=float) - J @ self.data.qvel

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        """Joint torques (nu,) [N·m] for the impedance law, within the actuator limits."""
        model, data = self.model, self.data
        xdot_des = np.zeros(6) if xdot_des is None else xdot_des
        F_ext = np.zeros(6) if F_ext is None else np.asarray(F_ext, dtype=float)
        J = compute_jacobian(model, data, self.ee_body_id)
        F_task = (
            self.K @ self.compute_pose_error(x_des, quat_des) + self.D @ self.compute_velocity_error(xdot_des) + F_ext
        )

        # Posture in the nullspace: N^T = I - J^T Lambda J M^-1 removes every torque that would accelerate the tip.
        J_Minv = np.zeros_like(J)
        mujoco.mj_solveM(model, data, J_Minv, J)  # rows of J M^-1 (M is symmetric)
        Lambda = np.linalg.inv(J_Minv @ J.T)  # task-space inertia (6, 6)
        tau_posture = self.K_null @ (self.q_null - data.qpos) - self.D_null @ data.qvel
        tau_null = tau_posture - J.T @ (Lambda @ (J_Minv @ tau_posture))

        tau = J.T @ F_task + tau_null + data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)


def run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    """Hold each waypoint of ``x_trajectory`` for ``duration_per_point`` [s] under impedance control.

    Returns a dict of arrays, one row per step: ``time`` (N,) [s], ``x`` and
    ``x_des`` (N, 3) [m], ``force`` (N, 3) [N] the force the probe applies on
    its environment (world), ``torque`` (N, nu) [N·m] the commanded torques.
    """
    model, data = controller.model, controller.data
    sensor_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "ee_force")
    steps_per_point = int(round(duration_per_point / dt))
    history = {"time": [], "x": [], "x_des": [], "force": [], "torque": []}
    for x_des in x_trajectory:
        x_des = np.asarray(x_des, dtype=float)
        for _ in range(steps_per_point):
            tau = controller.compute_torques(x_des, quat_fixed)
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
            history["time"].append(data.time)
            history["x"].append(data.xpos[controller.ee_body_id].copy())
            history["x_des"].append(x_des.copy())
            history["force"].append(sensor_wrench_world(model, data, sensor_id, controller.ee_body_id)[:3])
            history["torque"].append(tau.copy())
    return {key: np.array(values) for key, values in history.items()}
