"""force_estimation.py: the reference for notebook 09 (sensorless force estimation)."""
import mujoco
import numpy as np
from force_controller import ForceController
from impedance_controller import compute_jacobian

from forcelab import motors, scene


class MomentumObserver:
    """Generalized-momentum observer of the external joint torque (De Luca & Mattone 2005).

    r = K_O [p(t) - p(0) - ∫ (τ + Cᵀq̇ - g + r) dt],  p = M(q) q̇,

    so that ṙ = K_O (τ_ext - r): r (nv,) [N·m] follows the external joint
    torque through a first-order filter of time constant 1 / K_O. τ is the
    torque the motors applied plus the modelled passive torques (the joints'
    viscous damping, ``qfrc_passive``); Cᵀq̇ - g = Ṁq̇ - (Cq̇ + g) with Ṁ by a
    finite difference of M and Cq̇ + g = ``qfrc_bias``. No acceleration, no
    wrist sensor, no contact force is used.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, K_O: float = 50.0):
        self.model = model
        self.data = data
        self.K_O = float(K_O)  # [1/s] observer gain: the estimate's bandwidth
        self.reset()

    def reset(self) -> None:
        """Start again: r = 0, and p(0) is taken at the next update."""
        nv = self.model.nv
        self.r = np.zeros(nv)  # [N·m] estimated external joint torque
        self.integral = np.zeros(nv)  # [N·m·s] ∫ (τ + Cᵀq̇ - g + r) dt
        self.p_start = None  # [kg·m²/s] p(0) = M q̇ at the first update
        self._M_previous = None

    def mass_matrix(self) -> np.ndarray:
        """(nv, nv) joint-space inertia M(q) [kg·m²], armature included."""
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)  # MuJoCo 4: (model, data, dst)
        return M

    def update(self, tau_motor: np.ndarray, dt: float) -> np.ndarray:
        """One observer step; returns r (nv,) [N·m], the estimated external joint torque (on the robot).

        tau_motor (nu,) [N·m]: the joint torques the motors applied during the
        last step (from the motor currents); dt [s]: time since the last update.
        """
        data = self.data
        M = self.mass_matrix()
        qdot = data.qvel
        p = M @ qdot
        if self.p_start is None:
            self.p_start = p.copy()
            self._M_previous = M
            return self.r.copy()
        M_dot = (M - self._M_previous) / dt
        self._M_previous = M
        tau = np.asarray(tau_motor, dtype=float) + data.qfrc_passive  # [N·m] applied + modelled passive
        tau_model = tau + M_dot @ qdot - data.qfrc_bias  # τ + Cᵀq̇ - g
        self.integral += (tau_model + self.r) * dt
        self.r = self.K_O * (p - self.p_start - self.integral)
        return self.r.copy()

    def estimate_wrench(self, ee_body_id: int) -> np.ndarray:
        """(6,) the wrench the tip applies on the environment, world axes, torque about the body's origin.

        The environment's wrench on the robot, F_robot, gives r = Jᵀ F_robot:
        F_robot = pinv(Jᵀ) r, and the tip applies -F_robot (as ``get_measured_force``
        reports it: pushing down on the table reads f_z < 0). The tool's weight is
        in the model (M, qfrc_bias), so nothing needs removing.
        """
        J = compute_jacobian(self.model, self.data, ee_body_id)
        return -np.linalg.pinv(J.T) @ self.r


class SensorlessForceController(ForceController):
    """The hybrid force controller of notebook 04, its measured force from the momentum observer.

    ``get_measured_force`` returns the observer's estimate of the tip wrench;
    the wrist sensor is never read. ``compute_torques`` first reads the motor
    currents of the last step and updates the observer.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        ee_body_id: int,
        sensor_id: int,
        K_O: float = 50.0,
        current_sensor: motors.CurrentSensor | None = None,
    ):
        super().__init__(model, data, ee_body_id, sensor_id)
        self.observer = MomentumObserver(model, data, K_O)
        self.current_sensor = current_sensor if current_sensor is not None else motors.current_sensor(model)
        self.force_estimate = np.zeros(6)  # [N, N·m] world, the tip's wrench on the environment

    def get_measured_force(self) -> np.ndarray:
        """(6,) the latest observer estimate of the wrench the tip applies on the environment, world axes."""
        return self.force_estimate.copy()

    def compute_torques(
        self, x_des: np.ndarray, quat_des: np.ndarray, F_des: np.ndarray, dt: float = 0.002
    ) -> np.ndarray:
        """Update the observer from the motor currents, then the hybrid law of ``ForceController``."""
        tau_motor = self.current_sensor.read_torques(self.data)
        self.observer.update(tau_motor, dt)
        self.force_estimate = self.observer.estimate_wrench(self.ee_body_id)
        return super().compute_torques(x_des, quat_des, F_des, dt)


def run_sensorless_force_control(
    controller: SensorlessForceController,
    x_des: np.ndarray,
    quat_des: np.ndarray,
    F_des: np.ndarray,
    duration: float = 3.0,
    dt: float = 0.002,
) -> dict[str, np.ndarray]:
    """Run the sensorless controller for ``duration`` [s]; one row per ``mj_step``, every array (steps,).

    ``time`` [s]; ``z`` [m] the tip's world z; ``force_z`` [N] MuJoCo's contact
    force the tip applies on the table, z (the ground truth, < 0 pushing down);
    ``force_estimate`` [N] the observer's estimate of it; ``force_des`` [N] F_des[2].
    """
    model, data = controller.model, controller.data
    history = {"time": [], "z": [], "force_z": [], "force_estimate": [], "force_des": []}
    for _ in range(int(round(duration / dt))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        history["time"].append(data.time)
        history["z"].append(data.xpos[controller.ee_body_id][2])
        history["force_z"].append(scene.tip_contact_force(model, data)[0][2])
        history["force_estimate"].append(controller.get_measured_force()[2])
        history["force_des"].append(F_des[2])
    return {key: np.array(values) for key, values in history.items()}
