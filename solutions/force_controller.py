"""Hybrid position/force control: PI force regulation along one axis, impedance on the others (Step 5)."""

import mujoco
import numpy as np
from impedance_controller import compute_jacobian, sensor_wrench_world

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


class ForceController:
    """Hybrid control of the probe tip: force along the axes selected by S_f, pose along S_p = I - S_f.

    Along the force axis, before contact the tip makes a guarded approach
    (a set-point that travels towards ``x_des`` fast, then slowly); in contact
    it runs PI force control with damping, the integral clamped so it cannot
    wind up. Torques are clipped to the actuators' ``ctrlrange``.
    """

    def __init__(self, model, data, ee_body_id, sensor_id):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.sensor_id = sensor_id
        self.S_f = np.diag([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # force-controlled directions
        self.S_p = np.eye(6) - self.S_f  # pose-controlled directions
        self.K_p = np.diag([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])  # [N/m], [N·m/rad]
        self.D_p = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])  # [N·s/m], [N·m·s/rad]
        self.K_f = 0.5  # [-] proportional force gain (the loop's discrete pole sits near -K_f: keep it < 1)
        self.K_i = 10.0  # [1/s] integral gain
        self.D_f = 150.0  # [N·s/m] damping along the force axis
        self.force_integral = np.zeros(6)  # [N·s] integral of the force error, in contact only
        self.integral_limit = 10.0  # [N] the most the integral term may add
        self.contact_threshold = 0.5  # [N] smallest force that counts as contact
        self.approach_speed = (0.02, 0.10)  # [m/s] guarded approach: slowest near the surface, fastest far away
        self.approach_gain = 2.0  # [1/s] approach speed per metre left to x_des
        self.approach_lead = 0.02  # [m] how far the approach set-point may run ahead of the tip
        self.K_null = 10.0 * np.eye(model.nv)  # [N·m/rad]
        self.D_null = 5.0 * np.eye(model.nv)  # [N·m·s/rad]
        home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        self.q_null = model.key_qpos[home].copy() if home >= 0 else data.qpos.copy()
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()
        self.in_contact = False
        self._approach_point = None  # (3,) [m] world, while approaching

    def get_measured_force(self):
        """The wrench (6,) the tip applies on the environment, world axes: pushing down reads f_z < 0."""
        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)

    def set_force_axis(self, axis="z"):
        """Force-control world axis ``'x'``, ``'y'`` or ``'z'``; pose-control the rest. Resets the integral."""
        self.S_f = np.zeros((6, 6))
        self.S_f[AXIS_INDEX[axis], AXIS_INDEX[axis]] = 1.0
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self.in_contact = False
        self._approach_point = None

    def _orientation_error(self, quat_des):
        """Rotation vector (3,) [rad], world axes, from the current to the desired orientation."""
        quat_cur = self.data.xquat[self.ee_body_id]
        err_local = np.zeros(3)
        mujoco.mju_subQuat(err_local, np.asarray(quat_des, dtype=float), quat_cur)  # in the current body frame
        return self.data.xmat[self.ee_body_id].reshape(3, 3) @ err_local

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002):
        """Joint torques (nu,) [N·m]. ``F_des`` (6,) is the wrench to apply on the environment [N, N·m]."""
        model, data = self.model, self.data
        x_des = np.asarray(x_des, dtype=float)
        F_des = np.asarray(F_des, dtype=float)
        x_cur = data.xpos[self.ee_body_id]
        J = compute_jacobian(model, data, self.ee_body_id)
        xdot = J @ data.qvel

        pose_error = np.concatenate([x_des - x_cur, self._orientation_error(quat_des)])
        F_motion = self.K_p @ pose_error - self.D_p @ xdot

        F_measured = self.get_measured_force()
        f_target = np.linalg.norm(self.S_f @ F_des)
        f_selected = np.linalg.norm(self.S_f @ F_measured)
        touch_on = max(self.contact_threshold, 0.3 * f_target)
        if f_selected > touch_on:
            self.in_contact = True
        elif f_selected < 0.3 * touch_on:
            self.in_contact = False

        if self.in_contact:
            self._approach_point = None
            F_error = self.S_f @ (F_des - F_measured)
            limit = self.integral_limit / max(self.K_i, 1e-9)
            self.force_integral = np.clip(self.force_integral + F_error * dt, -limit, limit)
            F_force = (
                self.S_f @ F_des + self.K_f * F_error + self.K_i * self.force_integral - self.D_f * (self.S_f @ xdot)
            )
        else:
            F_force = self._guarded_approach(x_des, F_des, xdot, dt)

        N = np.eye(model.nv) - np.linalg.pinv(J) @ J  # posture in the nullspace (pseudo-inverse projector)
        tau_null = N @ (self.K_null @ (self.q_null - data.qpos) - self.D_null @ data.qvel)
        tau = J.T @ (self.S_p @ F_motion + F_force) + tau_null + data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)

    def _guarded_approach(self, x_des, F_des, xdot, dt):
        """Wrench (6,) that moves the tip towards contact along the push direction, slowly near ``x_des``."""
        x_cur = self.data.xpos[self.ee_body_id]
        push = (self.S_f @ F_des)[:3]
        direction = push / max(np.linalg.norm(push), 1e-9)
        if self._approach_point is None:
            self._approach_point = x_cur.copy()
        gap = float(direction @ (x_des - self._approach_point))  # [m] left to the expected surface
        speed = np.clip(self.approach_gain * gap, *self.approach_speed)
        self._approach_point = self._approach_point + speed * dt * direction
        lead = float(direction @ (self._approach_point - x_cur))
        if lead > self.approach_lead:
            self._approach_point = self._approach_point - (lead - self.approach_lead) * direction
        S_f_pos = self.S_f[:3, :3]
        F_approach = np.zeros(6)
        F_approach[:3] = S_f_pos @ (
            self.K_p[:3, :3] @ (self._approach_point - x_cur) + self.D_f * (speed * direction - xdot[:3])
        )
        return F_approach


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002):
    """Run the force controller for ``duration`` [s]; record ``time``, ``z`` [m], ``force_z`` and ``force_des`` [N]."""
    model, data = controller.model, controller.data
    history = {"time": [], "z": [], "force_z": [], "force_des": []}
    for _ in range(int(round(duration / dt))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        history["time"].append(data.time)
        history["z"].append(data.xpos[controller.ee_body_id][2])
        history["force_z"].append(controller.get_measured_force()[2])
        history["force_des"].append(F_des[2])
    return {key: np.array(values) for key, values in history.items()}
