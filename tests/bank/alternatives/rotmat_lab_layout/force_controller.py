"""Hybrid force control in the lab text's layout: clipping in the run loop, rotation-matrix orientation error."""

import mujoco
import numpy as np
from impedance_controller import compute_jacobian, orientation_error, sensor_wrench_world

AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


class ForceController:
    """Force along S_f (guarded approach, then PI with damping and a clamped integral), pose along S_p."""

    def __init__(self, model, data, ee_body_id, sensor_id):
        self.model = model
        self.data = data
        self.ee_body_id = ee_body_id
        self.sensor_id = sensor_id
        self.S_f = np.diag([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        self.S_p = np.eye(6) - self.S_f
        self.K_p = np.diag([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])
        self.D_p = np.diag([100.0, 100.0, 100.0, 10.0, 10.0, 10.0])
        self.K_f = 0.5
        self.K_i = 10.0
        self.D_f = 150.0
        self.force_integral = np.zeros(6)
        self.integral_limit = 10.0
        self.contact_threshold = 0.5
        self.approach_speed = (0.02, 0.10)
        self.approach_gain = 2.0
        self.approach_lead = 0.02
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = model.key("home").qpos.copy()
        self.in_contact = False
        self._approach_point = None

    def get_measured_force(self):
        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)

    def set_force_axis(self, axis="z"):
        self.S_f = np.zeros((6, 6))
        self.S_f[AXIS_INDEX[axis], AXIS_INDEX[axis]] = 1.0
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self.in_contact = False
        self._approach_point = None

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002):
        """Joint torques (nu,) of the hybrid law; not clipped (run_force_control clips)."""
        model, data = self.model, self.data
        x_des = np.asarray(x_des, dtype=float)
        F_des = np.asarray(F_des, dtype=float)
        J = compute_jacobian(model, data, self.ee_body_id)
        twist = J @ data.qvel
        F_measured = self.get_measured_force()

        push = self.S_f @ F_des
        push_size = np.linalg.norm(push)
        direction = push[:3] / push_size if push_size > 0 else np.zeros(3)
        pressed = float(direction @ F_measured[:3])  # [N] along the push direction
        on_level = max(self.contact_threshold, 0.3 * push_size)
        if not self.in_contact and pressed > on_level:
            self.in_contact = True
            self._approach_point = None
        elif self.in_contact and pressed < 0.3 * on_level:
            self.in_contact = False
            self.force_integral = np.zeros(6)

        if self.in_contact:
            error = self.S_f @ (F_des - F_measured)
            self.force_integral = self.force_integral + error * dt
            if self.K_i > 0:
                bound = self.integral_limit / self.K_i
                self.force_integral = np.clip(self.force_integral, -bound, bound)
            F_force = self.S_f @ (F_des + self.K_f * error + self.K_i * self.force_integral - self.D_f * twist)
        else:
            F_force = self._guarded_approach(x_des, F_des, twist, dt)

        pose_error = np.concatenate(
            [x_des - data.xpos[self.ee_body_id], orientation_error(quat_des, data.xquat[self.ee_body_id])]
        )
        F_pose = self.S_p @ (self.K_p @ pose_error - self.D_p @ twist)
        nv = model.nv
        N = np.eye(nv) - np.linalg.pinv(J) @ J
        posture = self.K_null @ (self.q_null - data.qpos[:nv]) - self.D_null @ data.qvel
        return J.T @ (F_pose + F_force) + N @ posture + data.qfrc_bias

    def _guarded_approach(self, x_des, F_des, xdot, dt):
        push = (self.S_f @ F_des)[:3]
        size = np.linalg.norm(push)
        if size == 0:
            return np.zeros(6)
        direction = push / size
        tip = self.data.xpos[self.ee_body_id].copy()
        if self._approach_point is None:
            self._approach_point = tip
        left = float((x_des - self._approach_point) @ direction)
        slow, fast = self.approach_speed
        speed = float(np.clip(self.approach_gain * max(left, 0.0), slow, fast))
        self._approach_point = self._approach_point + direction * speed * dt
        ahead = float((self._approach_point - tip) @ direction)
        if ahead > self.approach_lead:
            self._approach_point = self._approach_point - direction * (ahead - self.approach_lead)
        wrench = np.zeros(6)
        wrench[:3] = self.K_p[:3, :3] @ (self._approach_point - tip) + self.D_f * (direction * speed - xdot[:3])
        return self.S_f @ wrench


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002):
    """The lab text's loop, clipping to each actuator's ctrlrange (not +-100) before applying."""
    model, data = controller.model, controller.data
    low, high = model.actuator_ctrlrange.T
    history = {"time": [], "z": [], "force_z": [], "force_des": []}
    for _ in range(int(round(duration / dt))):
        tau = np.clip(controller.compute_torques(x_des, quat_des, F_des, dt), low, high)
        data.ctrl[: len(tau)] = tau
        mujoco.mj_step(model, data)
        history["time"].append(data.time)
        history["z"].append(data.xpos[controller.ee_body_id][2])
        history["force_z"].append(controller.get_measured_force()[2])
        history["force_des"].append(F_des[2])
    return {key: np.array(values) for key, values in history.items()}
