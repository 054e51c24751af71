"""A second solution of notebook 10, written apart from the reference: contacts found by the tool's body,
the CoP by a linear solve, and a standalone controller (no ForceController) that drops the tilt stiffness in
contact and runs PI on the CoP itself, in metres."""

import mujoco
import numpy as np
from impedance_controller import compute_jacobian, orientation_error, sensor_wrench_world

FOOT_RADIUS_GUESS = 0.005  # [m] replaced by the model's foot radius when found


def _tool_contacts(model, data):
    ee = model.body("end_effector").id
    for i in range(data.ncon):
        contact = data.contact[i]
        body1, body2 = model.geom_bodyid[contact.geom1], model.geom_bodyid[contact.geom2]
        if ee == body1:
            yield i, contact, 1.0  # mj_contactForce is geom1's force on geom2: the tool's on the table
        elif ee == body2:
            yield i, contact, -1.0


def contact_forces(model, data):
    out, local = [], np.zeros(6)
    for i, contact, sign in _tool_contacts(model, data):
        mujoco.mj_contactForce(model, data, i, local)
        rows = contact.frame.reshape(3, 3)  # normal, tangent 1, tangent 2 (world)
        out.append(sign * (local[0] * rows[0] + local[1] * rows[1] + local[2] * rows[2]))
    return np.array(out).reshape(-1, 3)


def contact_points(model, data):
    return np.array([c.pos for _, c, _ in _tool_contacts(model, data)]).reshape(-1, 3)


def center_of_pressure(wrench, surface_z):
    f, t = np.asarray(wrench[:3], float), np.asarray(wrench[3:6], float)
    # t = p x f with p = (px, py, surface_z): the x and y rows are linear in (px, py)
    A = np.array([[0.0, f[2]], [-f[2], 0.0]])
    b = np.array([t[0] + surface_z * f[1], t[1] - surface_z * f[0]])
    if abs(f[2]) < 1e-9:
        return np.zeros(2)
    return np.linalg.solve(A, b)


class MultiContactController:
    def __init__(self, model, data, ee_body_id, sensor_id, **unused):
        self.model, self.data, self.ee, self.sensor = model, data, ee_body_id, sensor_id
        self.K_lin, self.D_lin = np.array([800.0, 800.0, 800.0]), np.array([80.0, 80.0, 120.0])
        self.K_rot, self.D_rot = np.array([60.0, 60.0, 60.0]), np.array([6.0, 6.0, 6.0])
        self.D_tilt_contact = 5.0  # [N·m·s/rad]
        self.K_force, self.Ki_force, self.D_force = 0.4, 12.0, 150.0
        self.K_cop, self.Ki_cop = 0.3, 10.0  # [-], [1/s] of the CoP loop (as torque: f_z times metres)
        self.descent_speed = 0.03  # [m/s] set-point speed towards the surface before contact
        self.touching = False
        self.force_sum = 0.0
        self.cop_sum = np.zeros(2)
        self.z_set = None
        feet = [g for g in range(model.ngeom) if model.geom_bodyid[g] == ee_body_id and model.geom_type[g] == 2]
        self.radius = float(model.geom_size[feet[0]][0]) if feet else FOOT_RADIUS_GUESS
        self.q_rest = data.qpos.copy()
        self.lo, self.hi = model.actuator_ctrlrange.T

    def compute_torques(self, x_des, quat_des, F_des, cop_des=None, dt=0.002):
        m, d = self.model, self.data
        cop_des = np.zeros(2) if cop_des is None else np.asarray(cop_des, float)
        J = compute_jacobian(m, d, self.ee)
        twist = J @ d.qvel
        wrench = sensor_wrench_world(m, d, self.sensor, self.ee)
        push = -float(F_des[2])  # [N] > 0
        if -wrench[2] > max(1.0, 0.3 * push):
            self.touching = True
        elif -wrench[2] < 0.3:
            self.touching = False
        x = d.xpos[self.ee]
        rot_err = orientation_error(quat_des, d.xquat[self.ee])
        command = np.zeros(6)
        command[:2] = self.K_lin[:2] * (x_des[:2] - x[:2]) - self.D_lin[:2] * twist[:2]
        command[5] = self.K_rot[2] * rot_err[2] - self.D_rot[2] * twist[5]
        if self.touching:
            self.z_set = None
            error = -push - wrench[2]
            self.force_sum = float(np.clip(self.force_sum + error * dt, -1.0, 1.0))
            command[2] = -push + self.K_force * error + self.Ki_force * self.force_sum - self.D_force * twist[2]
            cop = center_of_pressure(wrench, -self.radius)
            cop_error = cop_des - cop
            self.cop_sum = np.clip(self.cop_sum + cop_error * dt, -0.002, 0.002)
            shift = cop_des + self.K_cop * cop_error + self.Ki_cop * self.cop_sum  # [m] where to put the CoP
            f = wrench[:3]
            command[3] = shift[1] * f[2] + self.radius * f[1] - self.D_tilt_contact * twist[3]
            command[4] = -self.radius * f[0] - shift[0] * f[2] - self.D_tilt_contact * twist[4]
        else:
            self.force_sum, self.cop_sum = 0.0, np.zeros(2)
            if self.z_set is None:
                self.z_set = x[2]
            self.z_set = max(x_des[2] - 0.02, self.z_set - self.descent_speed * dt)
            command[2] = self.K_lin[2] * (self.z_set - x[2]) - self.D_lin[2] * twist[2]
            command[3:5] = self.K_rot[:2] * rot_err[:2] - self.D_rot[:2] * twist[3:5]
        N = np.eye(m.nv) - np.linalg.pinv(J) @ J
        tau = J.T @ command + N @ (10.0 * (self.q_rest - d.qpos) - 5.0 * d.qvel) + d.qfrc_bias
        return np.clip(tau, self.lo, self.hi)


def run_multi_contact(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002, cop_des=None):
    m, d = controller.model, controller.data
    feet = [m.geom(f"foot{k}").id for k in range(1, 5)]
    out = {"time": [], "force_z": [], "cop": [], "n_contacts": [], "foot_forces": []}
    for _ in range(int(round(duration / dt))):
        d.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, cop_des, dt)
        mujoco.mj_step(m, d)
        wrench = sensor_wrench_world(m, d, controller.sensor, controller.ee)
        per_foot = np.zeros(4)
        for (_, contact, _), force in zip(_tool_contacts(m, d), contact_forces(m, d)):
            tool_geom = contact.geom1 if m.geom_bodyid[contact.geom1] == controller.ee else contact.geom2
            per_foot[feet.index(tool_geom)] += -force[2]
        out["time"].append(d.time)
        out["force_z"].append(wrench[2])
        out["cop"].append(center_of_pressure(wrench, -controller.radius))
        out["n_contacts"].append(int(np.count_nonzero(per_foot > 0)))
        out["foot_forces"].append(per_foot)
    return {k: np.array(v) for k, v in out.items()}
