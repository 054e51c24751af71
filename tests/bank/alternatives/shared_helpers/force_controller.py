"""Hybrid force control that reuses the impedance module's helpers; a velocity-servo guarded approach."""

import mujoco
import numpy as np
from impedance_controller import (
    clip_to_actuators,
    compute_jacobian,
    posture_torque,
    sensor_wrench_world,
    tip_pose_error,
)


class ForceController:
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
        self.integral_limit = 10.0  # [N]
        self.contact_threshold = 0.5  # [N]
        self.approach_speed = (0.02, 0.10)  # [m/s]
        self.approach_gain = 2.0  # [1/s]
        self.approach_damping = 400.0  # [N·s/m] the velocity servo's gain before contact
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = np.array(model.key_qpos[model.key("home").id])
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()
        self.in_contact = False

    def get_measured_force(self):
        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)

    def set_force_axis(self, axis="z"):
        index = "xyz".index(axis)
        self.S_f = np.zeros((6, 6))
        self.S_f[index, index] = 1.0
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self.in_contact = False

    def _orientation_error(self, quat_des):
        return tip_pose_error(self.model, self.data, self.ee_body_id, self.data.xpos[self.ee_body_id], quat_des)[3:]

    def _update_contact(self, F_measured, F_des):
        selected = np.linalg.norm(self.S_f @ F_measured)
        level = max(self.contact_threshold, 0.3 * np.linalg.norm(self.S_f @ F_des))
        if self.in_contact and selected < 0.3 * level:
            self.in_contact = False
        elif not self.in_contact and selected > level:
            self.in_contact = True
            self.force_integral = np.zeros(6)

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002):
        model, data, ee = self.model, self.data, self.ee_body_id
        F_des = np.asarray(F_des, dtype=float)
        J = compute_jacobian(model, data, ee)
        twist = J @ data.qvel
        F_measured = self.get_measured_force()
        self._update_contact(F_measured, F_des)
        if self.in_contact:
            error = self.S_f @ (F_des - F_measured)
            bound = self.integral_limit / self.K_i if self.K_i > 0 else 0.0
            self.force_integral = np.clip(self.force_integral + error * dt, -bound, bound)
            force_part = F_des + self.K_f * error + self.K_i * self.force_integral - self.D_f * twist
        else:
            force_part = self._guarded_approach(x_des, F_des, twist, dt)
        pose_part = self.K_p @ tip_pose_error(model, data, ee, x_des, quat_des) - self.D_p @ twist
        wrench = self.S_p @ pose_part + self.S_f @ force_part
        tau = J.T @ wrench + posture_torque(model, data, J, self.q_null, self.K_null, self.D_null)
        return clip_to_actuators(model, tau + data.qfrc_bias)

    def _guarded_approach(self, x_des, F_des, xdot, dt):
        """A velocity servo along the push direction: fast far from x_des, slow near it, never stopping."""
        push = (self.S_f @ F_des)[:3]
        if not np.any(push):
            return np.zeros(6)
        direction = push / np.linalg.norm(push)
        left = float((np.asarray(x_des, dtype=float) - self.data.xpos[self.ee_body_id]) @ direction)
        speed = min(max(self.approach_gain * left, self.approach_speed[0]), self.approach_speed[1])
        wrench = np.zeros(6)
        wrench[:3] = self.approach_damping * (speed * direction - xdot[:3])
        return wrench


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002):
    model, data = controller.model, controller.data
    steps = int(round(duration / dt))
    out = {"time": np.zeros(steps), "z": np.zeros(steps), "force_z": np.zeros(steps), "force_des": np.zeros(steps)}
    for k in range(steps):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        out["time"][k] = data.time
        out["z"][k] = data.xpos[controller.ee_body_id][2]
        out["force_z"][k] = controller.get_measured_force()[2]
        out["force_des"][k] = F_des[2]
    return out
