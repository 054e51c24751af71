"""Hybrid force control with an admittance-style guarded approach and a velocity feed-forward keyword."""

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
        self.approach_speed = (0.02, 0.10)
        self.approach_gain = 2.0
        self.admittance_damping = 100.0  # [N·s/m] virtual damper: the set-point moves at (push - pressed) / B
        self.K_null = 10.0 * np.eye(model.nv)
        self.D_null = 5.0 * np.eye(model.nv)
        self.q_null = model.key("home").qpos.copy()
        self.tau_min, self.tau_max = model.actuator_ctrlrange.T.copy()
        self.in_contact = False
        self._approach_point = None

    def get_measured_force(self):
        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)

    def set_force_axis(self, axis="z"):
        i = {"x": 0, "y": 1, "z": 2}[axis]
        self.S_f = np.zeros((6, 6))
        self.S_f[i, i] = 1.0
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self.in_contact = False
        self._approach_point = None

    def _orientation_error(self, quat_des):
        return orientation_error(quat_des, self.data.xquat[self.ee_body_id])

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002, *, xdot_des=None, clip=True):
        """``xdot_des`` (6,) [m/s, rad/s]: the set-point's twist, fed forward along the pose axes."""
        data, ee = self.data, self.ee_body_id
        x_des = np.asarray(x_des, dtype=float)
        F_des = np.asarray(F_des, dtype=float)
        xdot_des = np.zeros(6) if xdot_des is None else np.asarray(xdot_des, dtype=float)
        J = compute_jacobian(self.model, data, ee)
        xdot = J @ data.qvel
        F_meas = self.get_measured_force()
        target = np.linalg.norm(self.S_f @ F_des)
        on = max(self.contact_threshold, 0.3 * target)
        now = np.linalg.norm(self.S_f @ F_meas)
        if self.in_contact and now < 0.3 * on:
            self.in_contact = False
            self._approach_point = None
        elif not self.in_contact and now > on:
            self.in_contact = True
        if self.in_contact:
            e_f = self.S_f @ (F_des - F_meas)
            self.force_integral += e_f * dt
            limit = self.integral_limit / self.K_i if self.K_i else 0.0
            np.clip(self.force_integral, -limit, limit, out=self.force_integral)
            F_f = self.S_f @ (F_des + self.K_f * e_f + self.K_i * self.force_integral - self.D_f * xdot)
        else:
            F_f = self._guarded_approach(x_des, F_des, xdot, dt, F_meas)
        e_p = np.r_[x_des - data.xpos[ee], self._orientation_error(quat_des)]
        F_p = self.S_p @ (self.K_p @ e_p + self.D_p @ (xdot_des - xdot))
        nv = self.model.nv
        N = np.eye(nv) - np.linalg.pinv(J) @ J
        tau = J.T @ (F_p + F_f) + N @ (self.K_null @ (self.q_null - data.qpos[:nv]) - self.D_null @ data.qvel)
        tau = tau + data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max) if clip else tau

    def _guarded_approach(self, x_des, F_des, xdot, dt, F_meas=None):
        """Admittance-style: the set-point moves at (push - pressed) / B, capped by the distance rule."""
        push = (self.S_f @ F_des)[:3]
        if not push.any():
            return np.zeros(6)
        u = push / np.linalg.norm(push)
        tip = self.data.xpos[self.ee_body_id].copy()
        if self._approach_point is None:
            self._approach_point = tip
        pressed = 0.0 if F_meas is None else max(0.0, float(F_meas[:3] @ u))
        v_admittance = max(0.0, (np.linalg.norm(push) - pressed) / self.admittance_damping)
        left = float((x_des - self._approach_point) @ u)
        v_cap = self.approach_gain * max(left, 0.0)
        v = float(np.clip(min(v_admittance, max(v_cap, self.approach_speed[0])), *self.approach_speed))
        self._approach_point = self._approach_point + u * v * dt
        lead = float((self._approach_point - tip) @ u)
        if lead > 0.02:
            self._approach_point -= u * (lead - 0.02)
        W = np.zeros(6)
        W[:3] = self.K_p[:3, :3] @ (self._approach_point - tip) + self.D_f * (u * v - xdot[:3])
        return self.S_f @ W


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002, *, record_torques=False, **kwargs):
    """The lab's loop; extra keywords go to compute_torques, ``record_torques`` adds a ``torque`` column."""
    model, data = controller.model, controller.data
    keys = ("time", "z", "force_z", "force_des") + (("torque",) if record_torques else ())
    history = {key: [] for key in keys}
    for _ in range(int(round(duration / dt))):
        tau = controller.compute_torques(x_des, quat_des, F_des, dt, **kwargs)
        data.ctrl[:] = tau
        mujoco.mj_step(model, data)
        history["time"].append(data.time)
        history["z"].append(data.xpos[controller.ee_body_id, 2])
        history["force_z"].append(controller.get_measured_force()[2])
        history["force_des"].append(F_des[2])
        if record_torques:
            history["torque"].append(np.array(tau))
    return {key: np.array(value) for key, value in history.items()}
