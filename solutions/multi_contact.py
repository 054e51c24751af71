"""multi_contact.py: the reference for notebook 10 (multi-point contact, a flat tool on the table)."""
import mujoco
import numpy as np
from force_controller import ForceController

from forcelab import scene


def _table_contacts(model: mujoco.MjModel, data: mujoco.MjData):
    """(index, contact, sign) for every contact that touches the table; sign turns "geom1 on geom2" into "on table"."""
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    for i in range(data.ncon):
        contact = data.contact[i]
        if contact.geom2 == table:
            yield i, contact, 1.0
        elif contact.geom1 == table:
            yield i, contact, -1.0


def contact_forces(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(n, 3) [N] the force each foot in contact applies on the table, world axes, in ``data.contact`` order.

    ``mj_contactForce`` gives the force geom1 exerts on geom2 in the contact
    frame (rows of ``contact.frame``: the normal first, then two tangents);
    frame.T turns it into world axes, and the sign is flipped when the table is
    geom1 (the collider orders a pair by geom type, not by the XML). Pushing
    down on the table: z < 0.
    """
    forces = []
    wrench_contact = np.zeros(6)
    for i, contact, sign in _table_contacts(model, data):
        mujoco.mj_contactForce(model, data, i, wrench_contact)
        forces.append(sign * contact.frame.reshape(3, 3).T @ wrench_contact[:3])
    return np.array(forces).reshape(-1, 3)


def contact_points(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(n, 3) [m] where each foot-table contact acts (MuJoCo's contact position), world, same order as contact_forces."""
    return np.array([contact.pos.copy() for _, contact, _ in _table_contacts(model, data)]).reshape(-1, 3)


def center_of_pressure(wrench: np.ndarray, surface_z: float) -> np.ndarray:
    """(2,) [m] the centre of pressure in world x, y, relative to the point the wrench's torque is about.

    wrench (6,): [f (3,) N, t (3,) N·m], what the tool applies on the
    environment, world axes, t about a reference point (the lab's: the
    ``end_effector`` origin, the tool centre). surface_z [m]: the height of the
    contact plane relative to that point, world z (tool flat on the table:
    minus the foot radius). A force f acting at p = (p_x, p_y, surface_z) gives
    t = p x f, so t_x = p_y f_z - surface_z f_y and t_y = surface_z f_x - p_x f_z.
    """
    f, t = np.asarray(wrench[:3], dtype=float), np.asarray(wrench[3:6], dtype=float)
    if abs(f[2]) < 1e-9:
        return np.zeros(2)
    p_x = (surface_z * f[0] - t[1]) / f[2]
    p_y = (t[0] + surface_z * f[1]) / f[2]
    return np.array([p_x, p_y])


class MultiContactController(ForceController):
    """A flat tool pressed on the table: total normal force and centre of pressure, rotational compliance.

    Before contact: the guarded approach and pose control of ``ForceController``.
    In contact, task axes [x, y, z, rx, ry, rz] (world, at the tool centre):
    x, y and rz stay pose-controlled; z is PI force control (as in notebook 04);
    rx, ry have no stiffness (the tool settles flat on a table that is not
    quite level) and regulate the CoP instead: the CoP measured from the
    sensor's wrench (``center_of_pressure``) is driven to ``cop_des`` by the
    torque about the tool centre that puts it there (t_x = c_y f_z - h f_y,
    t_y = h f_x - c_x f_z, f the measured force, h = -foot radius the contact
    plane's height) plus PI on the CoP error turned into torque the same way.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ee_body_id: int, sensor_id: int):
        super().__init__(model, data, ee_body_id, sensor_id)
        self.set_force_axis("z")
        self.contact_threshold = 1.0  # [N]
        self.K_t = 0.3  # [-] proportional torque gain (below 1: the rotational loop is quasi-rigid too)
        self.K_ti = 10.0  # [1/s] integral gain of the torque loop
        self.D_rot = 5.0  # [N·m·s/rad] rotational damping about x, y in contact (less rocks on two feet when tilted)
        self.torque_integral = np.zeros(2)  # [N·m·s]
        self.torque_integral_limit = 0.5  # [N·m] the most the torque integral may add
        feet = [i for i in range(model.ngeom) if model.geom_bodyid[i] == ee_body_id and model.geom_type[i] == 2]
        self.foot_radius = float(model.geom_size[feet[0]][0]) if feet else 0.0  # [m]
        self.cop_des = np.zeros(2)  # [m] world x, y from the tool centre

    def cop_torque(self, f_world: np.ndarray, cop_des: np.ndarray) -> np.ndarray:
        """(2,) [N·m] torque about world x, y at the tool centre that puts the CoP of force f_world (3,) at cop_des."""
        h = -self.foot_radius
        return np.array([cop_des[1] * f_world[2] - h * f_world[1], h * f_world[0] - cop_des[0] * f_world[2]])

    def compute_torques(
        self,
        x_des: np.ndarray,
        quat_des: np.ndarray,
        F_des: np.ndarray,
        cop_des: np.ndarray | None = None,
        dt: float = 0.002,
    ) -> np.ndarray:
        """Joint torques (nu,) [N·m], clipped to ``ctrlrange``.

        x_des (3,) [m] the tool centre's target (z: where contact is expected);
        quat_des (4,) its orientation; F_des (6,) the wrench to apply on the
        table (only f_z is used: [0, 0, -20, 0, 0, 0] pushes down with 20 N);
        cop_des (2,) [m] the CoP target in world x, y from the tool centre
        (None: the centre); dt [s] the control period.
        """
        model, data = self.model, self.data
        cop_des = np.zeros(2) if cop_des is None else np.asarray(cop_des, dtype=float)
        self.cop_des = cop_des
        x_des = np.asarray(x_des, dtype=float)
        F_des = np.asarray(F_des, dtype=float)
        J = np.zeros((6, model.nv))
        mujoco.mj_jacBody(model, data, J[:3], J[3:], self.ee_body_id)
        xdot = J @ data.qvel
        pose_error = np.concatenate([x_des - data.xpos[self.ee_body_id], self._orientation_error(quat_des)])
        F_motion = self.K_p @ pose_error - self.D_p @ xdot

        F_measured = self.get_measured_force()
        f_normal = abs(F_measured[2])
        touch_on = max(self.contact_threshold, 0.3 * abs(F_des[2]))
        if f_normal > touch_on:
            self.in_contact = True
        elif f_normal < 0.3 * touch_on:
            self.in_contact = False
            self.torque_integral[:] = 0.0

        F_cmd = self.S_p @ F_motion
        if self.in_contact:
            self._approach_point = None
            force_error = F_des[2] - F_measured[2]
            limit = self.integral_limit / max(self.K_i, 1e-9)
            self.force_integral[2] = np.clip(self.force_integral[2] + force_error * dt, -limit, limit)
            F_cmd[2] = F_des[2] + self.K_f * force_error + self.K_i * self.force_integral[2] - self.D_f * xdot[2]
            t_des = self.cop_torque(F_measured[:3], cop_des)
            cop_measured = center_of_pressure(F_measured, -self.foot_radius)  # [m] from the sensor's wrench
            t_error = t_des - self.cop_torque(F_measured[:3], cop_measured)  # the CoP error, as torque [N·m]
            t_limit = self.torque_integral_limit / max(self.K_ti, 1e-9)
            self.torque_integral = np.clip(self.torque_integral + t_error * dt, -t_limit, t_limit)
            F_cmd[3:5] = t_des + self.K_t * t_error + self.K_ti * self.torque_integral - self.D_rot * xdot[3:5]
        else:
            F_cmd += self._guarded_approach(x_des, F_des, xdot, dt)

        N = np.eye(model.nv) - np.linalg.pinv(J) @ J
        tau_null = N @ (self.K_null @ (self.q_null - data.qpos) - self.D_null @ data.qvel)
        tau = J.T @ F_cmd + tau_null + data.qfrc_bias
        return np.clip(tau, self.tau_min, self.tau_max)


def run_multi_contact(
    controller: MultiContactController,
    x_des: np.ndarray,
    quat_des: np.ndarray,
    F_des: np.ndarray,
    duration: float = 3.0,
    dt: float = 0.002,
    cop_des: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Press the flat tool for ``duration`` [s]; one row per ``mj_step``.

    ``time`` (steps,) [s]; ``force_z`` (steps,) [N] the measured (sensor) force
    z, < 0 pushing down; ``cop`` (steps, 2) [m] the CoP from the sensor's wrench,
    world x, y from the tool centre; ``n_contacts`` (steps,) feet touching;
    ``foot_forces`` (steps, 4) [N] each foot's normal force on the table
    (positive, from MuJoCo's contact forces, foot1 ... foot4; 0 off the table).
    """
    model, data = controller.model, controller.data
    feet = [model.geom(name).id for name in scene.FOOT_GEOMS]
    history = {"time": [], "force_z": [], "cop": [], "n_contacts": [], "foot_forces": []}
    for _ in range(int(round(duration / dt))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, cop_des, dt)
        mujoco.mj_step(model, data)
        wrench = controller.get_measured_force()
        forces = contact_forces(model, data)
        touching = [c.geom1 if c.geom2 == model.geom("table").id else c.geom2 for _, c, _ in _table_contacts(model, data)]
        per_foot = np.zeros(4)
        for geom, force in zip(touching, forces):
            per_foot[feet.index(geom)] += -force[2]
        history["time"].append(data.time)
        history["force_z"].append(wrench[2])
        history["cop"].append(center_of_pressure(wrench, -controller.foot_radius))
        history["n_contacts"].append(len(forces))
        history["foot_forces"].append(per_foot)
    return {key: np.array(values) for key, values in history.items()}
