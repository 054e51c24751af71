"""Hybrid force control whose approach is a force-threshold switch: descend at a set speed until pressed."""

import mujoco
import numpy as np
from impedance_controller import compute_jacobian, orientation_error, sensor_wrench_world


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
        self.integral_limit = 10.0
        self.contact_threshold = 0.5
        self.fast_speed = 0.08  # [m/s] far from the expected surface
        self.slow_speed = 0.025  # [m/s] within slow_zone of it, and beyond it
        self.slow_zone = 0.015  # [m]
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = model.keyframe("home").qpos.copy()
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()
        self.in_contact = False
        self._descent_point = None

    def get_measured_force(self):
        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)

    def set_force_axis(self, axis="z"):
        k = ("x", "y", "z").index(axis)
        self.S_f = np.diag(np.eye(6)[k])
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self.in_contact = False
        self._descent_point = None

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002):
        model, data = self.model, self.data
        tip = data.xpos[self.ee_body_id]
        J = compute_jacobian(model, data, self.ee_body_id)
        xdot = J @ data.qvel
        F_des = np.asarray(F_des, dtype=float)
        F_meas = self.get_measured_force()
        wanted = self.S_f @ F_des
        size = np.linalg.norm(wanted)
        threshold = max(self.contact_threshold, 0.3 * size)
        felt = np.linalg.norm(self.S_f @ F_meas)
        was = self.in_contact
        self.in_contact = felt > (0.3 * threshold if was else threshold)
        if self.in_contact and not was:
            self.force_integral[:] = 0.0
        if self.in_contact:
            error = self.S_f @ (F_des - F_meas)
            if self.K_i > 0:
                cap = self.integral_limit / self.K_i
                self.force_integral = np.clip(self.force_integral + error * dt, -cap, cap)
            command = wanted + self.K_f * error + self.K_i * self.force_integral - self.S_f @ (self.D_f * xdot)
        else:
            command = self._guarded_approach(np.asarray(x_des, dtype=float), F_des, xdot, dt)
        error_pose = np.concatenate(
            [np.asarray(x_des, dtype=float) - tip, orientation_error(quat_des, data.xquat[self.ee_body_id])]
        )
        command = command + self.S_p @ (self.K_p @ error_pose - self.D_p @ xdot)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        M_inv = np.linalg.inv(M)
        Lambda = np.linalg.inv(J @ M_inv @ J.T)
        N_T = np.eye(model.nv) - J.T @ Lambda @ J @ M_inv
        posture = self.K_null @ (self.q_null - data.qpos) - self.D_null @ data.qvel
        tau = J.T @ command + N_T @ posture + data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)

    def _guarded_approach(self, x_des, F_des, xdot, dt):
        """Descend fast until slow_zone before x_des, then slowly until the force threshold switches to PI."""
        push = (self.S_f @ F_des)[:3]
        if not np.any(push):
            return np.zeros(6)
        down = push / np.linalg.norm(push)
        tip = self.data.xpos[self.ee_body_id].copy()
        if self._descent_point is None:
            self._descent_point = tip
        remaining = float((x_des - self._descent_point) @ down)
        speed = self.fast_speed if remaining > self.slow_zone else self.slow_speed
        self._descent_point = self._descent_point + down * speed * dt
        lead = float((self._descent_point - tip) @ down)
        if lead > 0.01:
            self._descent_point = self._descent_point - down * (lead - 0.01)
        out = np.zeros(6)
        out[:3] = self.K_p[:3, :3] @ (self._descent_point - tip) + self.D_f * (speed * down - xdot[:3])
        return self.S_f @ out


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002):
    model, data = controller.model, controller.data
    n = int(round(duration / dt))
    time, z, force_z = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        time[i], z[i] = data.time, data.xpos[controller.ee_body_id][2]
        force_z[i] = controller.get_measured_force()[2]
    return {"time": time, "z": z, "force_z": force_z, "force_des": np.full(n, float(F_des[2]))}
