"""A second solution of notebook 09, written apart from the reference: the observer is updated inside
get_measured_force once per time step, its integral is trapezoidal and leaves out the joint damping, and the
tip wrench comes from a damped least-squares inverse."""

import mujoco
import numpy as np
from force_controller import ForceController

from forcelab import motors, scene

DAMPING_LS = 1e-4  # [-] damped least squares: (J Jt + lambda^2 I)^-1


class MomentumObserver:
    """r (nv,) [N·m]: first-order estimate of the external joint torque, r' = K_O (tau_ext - r)."""

    def __init__(self, model, data, K_O=50.0):
        self.model, self.data, self.K_O = model, data, float(K_O)
        nv = model.nv
        self.r = np.zeros(nv)
        self._sum = np.zeros(nv)  # [N·m·s]
        self._p0 = None
        self._M_before = None
        self._beta_before = None

    def _inertia(self):
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M

    def update(self, tau_motor, dt):
        M = self._inertia()
        v = self.data.qvel.copy()
        if self._p0 is None:
            self._p0 = M @ v
            self._M_before = M
            return self.r.copy()
        coriolis_transpose_minus_gravity = (M - self._M_before) / dt @ v - self.data.qfrc_bias
        beta = np.asarray(tau_motor, dtype=float) + coriolis_transpose_minus_gravity + self.r
        if self._beta_before is None:
            self._beta_before = beta
        self._sum += 0.5 * (beta + self._beta_before) * dt
        self._beta_before = beta
        self._M_before = M
        self.r = self.K_O * (M @ v - self._p0 - self._sum)
        return self.r.copy()

    def estimate_wrench(self, ee_body_id):
        jp, jr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jacBody(self.model, self.data, jp, jr, ee_body_id)
        J = np.vstack([jp, jr])
        on_robot = np.linalg.solve(J @ J.T + DAMPING_LS**2 * np.eye(6), J @ self.r)
        return -on_robot  # what the tip applies on the environment


class SensorlessForceController(ForceController):
    """ForceController that measures with the observer instead of the wrist sensor."""

    def __init__(self, model, data, ee_body_id, sensor_id, K_O=50.0, noise_seed=0, **unused):
        super().__init__(model, data, ee_body_id, sensor_id)
        self.observer = MomentumObserver(model, data, K_O)
        self.drives = motors.CurrentSensor(model, motors.MotorModel(seed=noise_seed))
        self._updated_at = None
        self._wrench = np.zeros(6)

    def get_measured_force(self):
        if self._updated_at != self.data.time:  # once per simulation step, whoever asks first
            self._updated_at = self.data.time
            self.observer.update(self.drives.read_torques(self.data), self.model.opt.timestep)
            self._wrench = self.observer.estimate_wrench(self.ee_body_id)
        return self._wrench.copy()


def run_sensorless_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002, **unused):
    model, data = controller.model, controller.data
    rows = []
    for _ in range(int(round(duration / dt))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        rows.append((data.time, data.xpos[controller.ee_body_id][2], scene.tip_contact_force(model, data)[0][2],
                     controller.get_measured_force()[2], F_des[2]))  # fmt: skip
    columns = np.array(rows).T
    return dict(zip(("time", "z", "force_z", "force_estimate", "force_des"), columns))
