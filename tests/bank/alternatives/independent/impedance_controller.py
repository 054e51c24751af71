"""Cartesian impedance control of the arm's tool tip (Lab 07-02, Steps 2-4).

An independent solution. Conventions used throughout:

* every vector is in WORLD axes and SI units unless its name says otherwise
  (``_site`` = sensor-site axes);
* the controlled point is the origin of the ``end_effector`` body, which is
  the centre of the probe's spherical tip;
* a 6-vector "twist" or "wrench" is [linear (m, m/s or N); angular (rad,
  rad/s or N·m)];
* quaternions are MuJoCo's [w, x, y, z].

Design (what differs from the lab text's sketch):

* Jacobian from ``mj_jac`` at the body's world origin (the same thing as
  ``mj_jacBody``, asked for explicitly at the point we control);
* orientation error from ``mju_subQuat`` (an exact log map that already takes
  the short way round), rotated from the current tip frame into world axes;
* the posture term is projected with the DYNAMICALLY CONSISTENT nullspace
  ``N^T = I - J^T Jbar^T``, ``Jbar = M^-1 J^T Lambda``, so it cannot
  accelerate the tip at all (not only statically), and it has its own damping;
* joint torques are turned into actuator commands through each actuator's
  transmission (joint, gear) and clipped to that actuator's ``ctrlrange``;
* ``run_impedance_control`` does not jump between waypoints: it moves the
  set-point along a minimum-jerk segment during the first part of each
  waypoint's time slot, then holds the waypoint for the rest of it.
"""

from __future__ import annotations

import mujoco
import numpy as np

HOME_KEY = "home"  # keyframe whose posture the nullspace term returns to

# ---------------------------------------------------------------------------
# Default gains (diagonal). Units: N/m, N·m/rad, N·s/m, N·m·s/rad.
# ---------------------------------------------------------------------------
DEFAULT_K_POS = 800.0  # [N/m]
DEFAULT_K_ORI = 60.0  # [N·m/rad]
DEFAULT_D_POS = 140.0  # [N·s/m]   about critical for the ~6 kg mean apparent tip mass at home
DEFAULT_D_ORI = 6.0  # [N·m·s/rad]
DEFAULT_K_NULL = 15.0  # [N·m/rad]  posture spring, nullspace only
DEFAULT_D_NULL = 3.0  # [N·m·s/rad] posture damping, nullspace only
LAMBDA_EIG_FLOOR = 1e-4  # [-] floor on the eigenvalues of J M^-1 J^T (singularity guard)

MOVE_FRACTION = 0.6  # run_impedance_control: share of each waypoint's slot spent moving to it
MOVE_TIME_MAX = 0.6  # [s] ... but never longer than this


# ---------------------------------------------------------------------------
# Kinematics
# ---------------------------------------------------------------------------
def compute_jacobian(model, data, body_id):
    """Geometric Jacobian (6, nv) of the origin of body ``body_id``: rows [linear; angular], world axes.

    ``J @ data.qvel`` is [v (m/s); omega (rad/s)] of the body's frame origin
    (needs ``mj_forward`` or ``mj_step`` on ``data`` first).
    """
    jac_lin = np.zeros((3, model.nv))
    jac_ang = np.zeros((3, model.nv))
    point_world = np.array(data.xpos[body_id], dtype=float)
    mujoco.mj_jac(model, data, jac_lin, jac_ang, point_world, int(body_id))
    return np.vstack([jac_lin, jac_ang])


def orientation_error(quat_des, quat_cur):
    """(3,) [rad] rotation vector, WORLD axes, that turns ``quat_cur`` into ``quat_des`` the short way round.

    ``mju_subQuat(res, qa, qb)`` gives ``res`` with ``qb * quat(res) = qa``, in
    qb's own (tip) frame; it wraps the angle into [-pi, pi]. Rotating by the
    current orientation expresses it in world axes.
    """
    quat_des = np.asarray(quat_des, dtype=float)
    quat_cur = np.asarray(quat_cur, dtype=float)
    quat_des = quat_des / np.linalg.norm(quat_des)
    quat_cur = quat_cur / np.linalg.norm(quat_cur)
    rotvec_tip = np.zeros(3)
    mujoco.mju_subQuat(rotvec_tip, quat_des, quat_cur)
    rotvec_world = np.zeros(3)
    mujoco.mju_rotVecQuat(rotvec_world, rotvec_tip, quat_cur)
    return rotvec_world


def pose_error(model, data, body_id, x_des, quat_des):
    """(6,) desired minus current pose of body ``body_id``: [position (m); rotation vector (rad)], world axes."""
    position_error = np.asarray(x_des, dtype=float).reshape(3) - data.xpos[body_id]
    return np.concatenate([position_error, orientation_error(quat_des, data.xquat[body_id])])


# ---------------------------------------------------------------------------
# Model look-ups shared with force_controller.py
# ---------------------------------------------------------------------------
def home_posture(model):
    """(nq,) [rad] the ``home`` keyframe's joint positions (``qpos0`` if the model has no such key)."""
    key_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, HOME_KEY)
    if key_id >= 0:
        return np.array(model.key_qpos[key_id], dtype=float)
    return np.array(model.qpos0, dtype=float)


def _dof_qpos_addresses(model):
    """(nv,) index into qpos of each dof's coordinate (hinge and slide joints: one each)."""
    return np.array([model.jnt_qposadr[model.dof_jntid[dof]] for dof in range(model.nv)], dtype=int)


def joint_posture_error(model, data, q_target):
    """(nv,) [rad] ``q_target - q`` per dof (the arm only has hinge joints)."""
    adr = _dof_qpos_addresses(model)
    return np.asarray(q_target, dtype=float)[adr] - data.qpos[adr]


def nullspace_projector_T(model, data, J):
    """(nv, nv) dynamically consistent projector ``N^T = I - J^T Jbar^T`` for torques.

    ``Jbar = M^-1 J^T Lambda`` with ``Lambda = (J M^-1 J^T)^-1`` (the tip's
    operational-space inertia, eigenvalues floored near singularities).
    A torque ``N^T tau0`` produces no tip acceleration.
    """
    J_Minv = np.zeros_like(J)  # rows: (M^-1 J^T)^T = J M^-1 since M is symmetric
    mujoco.mj_solveM(model, data, J_Minv, np.ascontiguousarray(J))
    lambda_inv = J_Minv @ J.T
    lambda_inv = 0.5 * (lambda_inv + lambda_inv.T)
    eigval, eigvec = np.linalg.eigh(lambda_inv)
    floor = LAMBDA_EIG_FLOOR * max(float(eigval.max()), 1e-12)
    Lambda = (eigvec / np.maximum(eigval, floor)) @ eigvec.T
    Jbar_T = Lambda @ J_Minv  # (6, nv)
    return np.eye(model.nv) - J.T @ Jbar_T


def actuator_commands(model, tau_joint):
    """(nu,) actuator commands that apply the joint torques ``tau_joint`` (nv,) [N·m] (no limits applied).

    Each actuator drives one joint through a gear ratio.
    """
    ctrl = np.zeros(model.nu)
    for act in range(model.nu):
        joint = model.actuator_trnid[act, 0]
        gear = model.actuator_gear[act, 0] or 1.0
        ctrl[act] = tau_joint[model.jnt_dofadr[joint]] / gear
    return ctrl


def torques_to_ctrl(model, tau_joint):
    """(nu,) actuator commands for ``tau_joint`` (nv,) [N·m], each clipped to its actuator's ``ctrlrange``.

    (87 N·m at the shoulder and elbow, 12 N·m at the wrist on the shipped arm.)
    """
    ctrl = actuator_commands(model, tau_joint)
    lo, hi = model.actuator_ctrlrange.T
    limited = model.actuator_ctrllimited.astype(bool)
    return np.where(limited, np.clip(ctrl, lo, hi), ctrl)


def find_force_sensor(model):
    """Id of the first ``force`` sensor of the model, or -1."""
    for sensor_id in range(model.nsensor):
        if model.sensor_type[sensor_id] == mujoco.mjtSensor.mjSENS_FORCE:
            return sensor_id
    return -1


class ToolWrench:
    """The wrench the tool below a force/torque sensor applies on its environment, from the sensor.

    MuJoCo's ``force``/``torque`` sensors give the wrench the parent exerts on
    the site's body, in site axes, about the site. Newton-Euler for the tool
    (every body of the subtree below the sensor) gives what the tool exerts on
    the rest of the world::

        f_env       = R f_site - sum_i m_i (a_i - g)
        t_env(site) = R t_site - sum_i [(c_i - p) x m_i (a_i - g) + I_i alpha_i + w_i x I_i w_i]

    where ``a_i - g`` is what ``mj_objectAcceleration`` returns at each body's
    centre of mass ``c_i`` (an accelerometer reading: +9.81 up at rest), so the
    probe's weight AND its inertia are removed. The torque is then moved from
    the site ``p`` to the end-effector origin ``o``: ``t(o) = t(p) + (p - o) x f``.
    """

    def __init__(self, model, force_sensor_id, ee_body_id):
        self.model = model
        self.force_sensor_id = int(force_sensor_id)
        self.ee_body_id = int(ee_body_id)
        if model.sensor_objtype[self.force_sensor_id] != mujoco.mjtObj.mjOBJ_SITE:
            raise ValueError("the force sensor must be attached to a site")
        self.site_id = int(model.sensor_objid[self.force_sensor_id])
        self.sensor_body = int(model.site_bodyid[self.site_id])
        self.torque_sensor_id = -1  # the torque sensor on the same site, if there is one
        for sensor_id in range(model.nsensor):
            if (
                model.sensor_type[sensor_id] == mujoco.mjtSensor.mjSENS_TORQUE
                and model.sensor_objid[sensor_id] == self.site_id
            ):
                self.torque_sensor_id = sensor_id
                break
        # the tool: the sensor's body and every body below it
        self.tool_bodies = [b for b in range(model.nbody) if self._below(b, self.sensor_body)]
        self.tool_mass = float(model.body_subtreemass[self.sensor_body])  # [kg]

    def _below(self, body, ancestor):
        while True:
            if body == ancestor:
                return True
            if body == 0:
                return False
            body = int(self.model.body_parentid[body])

    def _reading(self, data, sensor_id):
        adr, dim = self.model.sensor_adr[sensor_id], self.model.sensor_dim[sensor_id]
        return np.array(data.sensordata[adr : adr + dim], dtype=float)

    def wrench(self, data):
        """(6,) [N, N·m] force and torque (about the end-effector origin) the tool applies on the world, world axes."""
        model = self.model
        R_site = data.site_xmat[self.site_id].reshape(3, 3)
        p_site = data.site_xpos[self.site_id]
        f_env = R_site @ self._reading(data, self.force_sensor_id)
        t_env_site = R_site @ self._reading(data, self.torque_sensor_id) if self.torque_sensor_id >= 0 else np.zeros(3)
        acc = np.zeros(6)  # [alpha (rad/s^2); a - g (m/s^2)] at the body's COM, world axes
        vel = np.zeros(6)  # [omega (rad/s); v (m/s)]
        for body in self.tool_bodies:
            mass = model.body_mass[body]
            mujoco.mj_objectAcceleration(model, data, mujoco.mjtObj.mjOBJ_BODY, body, acc, 0)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
            f_inertial = mass * acc[3:]  # m (a - g) [N]
            R_inertia = data.ximat[body].reshape(3, 3)
            I_world = R_inertia @ np.diag(model.body_inertia[body]) @ R_inertia.T  # [kg·m^2] about the COM
            omega = vel[:3]
            f_env -= f_inertial
            t_env_site -= np.cross(data.xipos[body] - p_site, f_inertial)
            t_env_site -= I_world @ acc[:3] + np.cross(omega, I_world @ omega)
        t_env_tip = t_env_site + np.cross(p_site - data.xpos[self.ee_body_id], f_env)
        return np.concatenate([f_env, t_env_tip])


# ---------------------------------------------------------------------------
# Step 3: the impedance controller
# ---------------------------------------------------------------------------
def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    """(6,) [N, N·m] the wrench the probe applies on its environment, world axes, torque about the tip centre."""
    return ToolWrench(model, sensor_id, ee_body_id).wrench(data)


class ImpedanceController:
    """Cartesian impedance at the tip with gravity compensation and a nullspace posture spring.

    Joint torques (nv,)::

        tau = J^T (K e + D (xdot_des - J qdot) + F_ext) + N^T (K_null (q_null - q) - D_null qdot) + qfrc_bias

    ``e`` is the 6D pose error (world axes). With the tip held still under an
    external wrench ``F`` the static equilibrium is exactly ``K e = -F``
    (the dynamically consistent projector removes every task-space
    component of the posture torque), so the tip's stiffness is ``K``.
    The apparent inertia is the arm's own (``M`` is kept as the identity
    placeholder of the lab's API; the law does not reshape inertia).
    """

    def __init__(self, model, data, ee_body_id):
        self.model = model
        self.data = data
        self.ee_body_id = int(ee_body_id)
        self.K = np.eye(6)  # [N/m | N·m/rad]
        self.D = np.eye(6)  # [N·s/m | N·m·s/rad]
        self.set_impedance(DEFAULT_K_POS, DEFAULT_K_ORI, DEFAULT_D_POS, DEFAULT_D_ORI)
        self.M = np.eye(6)  # desired inertia: not used by this law (natural inertia), kept for the API
        self.K_null = DEFAULT_K_NULL * np.eye(model.nv)  # [N·m/rad]
        self.D_null = DEFAULT_D_NULL * np.eye(model.nv)  # [N·m·s/rad]
        self.q_null = home_posture(model)  # (nq,) [rad]
        self._force_sensor = find_force_sensor(model)
        self._wrench = ToolWrench(model, self._force_sensor, self.ee_body_id) if self._force_sensor >= 0 else None

    def set_impedance(self, K_pos, K_ori, D_pos, D_ori):
        """Diagonal stiffness [N/m, N·m/rad] and damping [N·s/m, N·m·s/rad]; scalars or 3-vectors."""

        def three(value):
            return np.broadcast_to(np.asarray(value, dtype=float), (3,))

        self.K = np.diag(np.concatenate([three(K_pos), three(K_ori)]))
        self.D = np.diag(np.concatenate([three(D_pos), three(D_ori)]))

    def compute_pose_error(self, x_des, quat_des):
        """(6,) desired minus current: [position (m); rotation vector (rad)], world axes."""
        return pose_error(self.model, self.data, self.ee_body_id, x_des, quat_des)

    def compute_velocity_error(self, xdot_des):
        """(6,) [m/s; rad/s] ``xdot_des - J qdot`` (world axes)."""
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        return np.asarray(xdot_des, dtype=float).reshape(6) - J @ self.data.qvel

    def posture_torque(self, J):
        """(nv,) [N·m] posture spring-damper toward ``q_null``, projected into the task's nullspace."""
        tau_posture = (
            self.K_null @ joint_posture_error(self.model, self.data, self.q_null) - self.D_null @ self.data.qvel
        )
        return nullspace_projector_T(self.model, self.data, J) @ tau_posture

    def joint_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        """(nv,) [N·m] the law above, before the actuator limits."""
        xdot_des = np.zeros(6) if xdot_des is None else np.asarray(xdot_des, dtype=float).reshape(6)
        F_ext = np.zeros(6) if F_ext is None else np.asarray(F_ext, dtype=float).reshape(6)
        J = compute_jacobian(self.model, self.data, self.ee_body_id)
        e_pose = self.compute_pose_error(x_des, quat_des)
        e_vel = xdot_des - J @ self.data.qvel
        wrench_cmd = self.K @ e_pose + self.D @ e_vel + F_ext  # [N; N·m] at the tip
        return J.T @ wrench_cmd + self.posture_torque(J) + self.data.qfrc_bias

    def compute_torques(self, x_des, quat_des, xdot_des=None, F_ext=None):
        """(nu,) [N·m] actuator torques, each clipped to its actuator's ``ctrlrange``."""
        return torques_to_ctrl(self.model, self.joint_torques(x_des, quat_des, xdot_des, F_ext))

    def measured_tip_force(self):
        """(3,) [N] force the tip applies on the environment (world axes), from the wrist sensor."""
        if self._wrench is None:
            return np.zeros(3)
        return self._wrench.wrench(self.data)[:3]


# ---------------------------------------------------------------------------
# Step 4: compliant motion along waypoints
# ---------------------------------------------------------------------------
def _min_jerk(s):
    """Minimum-jerk blend 0 -> 1 for s in [0, 1], and its derivative d/ds."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def run_impedance_control(controller, x_trajectory, quat_fixed, duration_per_point=1.0, dt=0.002):
    """Visit each waypoint (3,) [m] for ``duration_per_point`` [s] under impedance control.

    In each waypoint's slot the set-point glides from the previous waypoint
    (the tip's start position for the first) along a minimum-jerk segment of
    ``min(MOVE_FRACTION * slot, MOVE_TIME_MAX)`` seconds, with its velocity
    fed forward, then rests on the waypoint. One row per ``mj_step``:

    * ``time`` (N,) [s] simulation time after the step,
    * ``x`` (N, 3) [m] tip position, ``x_des`` (N, 3) [m] set-point in use,
    * ``force`` (N, 3) [N] force the tip applies on the environment (world, from the wrist sensor),
    * ``torque`` (N, nu) [N·m] actuator torques applied.
    """
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    steps_per_point = max(1, int(round(duration_per_point / dt)))
    move_time = max(dt, min(MOVE_FRACTION * duration_per_point, MOVE_TIME_MAX))  # [s]
    history = {"time": [], "x": [], "x_des": [], "force": [], "torque": []}
    x_from = data.xpos[ee].copy()
    for waypoint in x_trajectory:
        x_to = np.asarray(waypoint, dtype=float).reshape(3)
        for step in range(steps_per_point):
            blend, rate = _min_jerk(step * dt / move_time)
            x_set = x_from + blend * (x_to - x_from)
            xdot_set = np.zeros(6)
            xdot_set[:3] = rate / move_time * (x_to - x_from) if step * dt < move_time else 0.0
            tau = controller.compute_torques(x_set, quat_fixed, xdot_set)
            data.ctrl[:] = tau
            mujoco.mj_step(model, data)
            history["time"].append(data.time)
            history["x"].append(data.xpos[ee].copy())
            history["x_des"].append(x_set.copy())
            history["force"].append(controller.measured_tip_force())
            history["torque"].append(np.array(tau))
        x_from = x_to
    return {key: np.array(value) for key, value in history.items()}
