"""The extension assignment's bank (07 admittance, 08 variable impedance): alternatives that score 50, realistic bugs.

Each variant is the reference (``solutions/``: the core ``impedance_controller`` and the extension
modules) with text replacements, written as a student's two folders of code files; :func:`materialize`
refuses a replacement that no longer applies. A bug names its own criterion: ``tests/test_extension_bank.py``
asserts it loses at least 60 % of that criterion, and that no other criterion loads the module it is in.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from bank.variants import Variant
from forcelab import manifest
from grader import examples

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"

ALTERNATIVES = (
    Variant(
        "extension_reference", None, "the reference extensions 07 and 08, as generated from the instructor notebooks"
    ),
    Variant(
        "extension_other_structure",
        None,
        "admittance: explicit Euler (pose from the old velocity), a joint-space computed-torque inner loop "
        "(M pinv(J) a) instead of J^T Lambda a, slower inner gains, the orientation error from the quaternion "
        "product; variable impedance: stiffness changes through a first-order filter (time constant 0.5 s) "
        "instead of a clipped rate, contact decided from a 3-sample mean of the sensor, another tank size",
        (
            (
                "admittance_controller",
                "        self.xdot_c = self.xdot_c + self.xddot_c * dt\n"
                "        self.x_c = self.x_c + self.xdot_c[:3] * dt\n",
                "        self.x_c = self.x_c + self.xdot_c[:3] * dt  # explicit Euler: the old velocity\n"
                "        omega_old = self.xdot_c[3:].copy()\n"
                "        self.xdot_c = self.xdot_c + self.xddot_c * dt\n",
            ),
            (
                "admittance_controller",
                "        omega_local = R_c.reshape(3, 3).T @ self.xdot_c[3:]\n",
                "        omega_local = R_c.reshape(3, 3).T @ omega_old\n",
            ),
            (
                "admittance_controller",
                "        tau = J.T @ (Lambda @ accel) + tau_null + data.qfrc_bias\n",
                "        M = np.zeros((model.nv, model.nv))\n"
                "        mujoco.mj_fullM(model, data, M)\n"
                "        qddot = np.linalg.pinv(J) @ accel  # joint-space computed torque (J-dot qdot neglected)\n"
                "        tau = M @ qddot + tau_null + data.qfrc_bias\n",
            ),
            (
                "admittance_controller",
                "        inner_bandwidth = 40.0  # [rad/s]\n",
                "        inner_bandwidth = 30.0  # [rad/s]\n",
            ),
            (
                "admittance_controller",
                "        err_local = np.zeros(3)\n"
                "        mujoco.mju_subQuat(err_local, np.asarray(quat_to, dtype=float), "
                "np.asarray(quat_from, dtype=float))\n"
                "        R_from = np.zeros(9)\n"
                "        mujoco.mju_quat2Mat(R_from, np.asarray(quat_from, dtype=float))\n"
                "        return R_from.reshape(3, 3) @ err_local\n",
                "        q_to, q_from = np.asarray(quat_to, dtype=float), np.asarray(quat_from, dtype=float)\n"
                "        w1, v1, w2, v2 = q_to[0], q_to[1:], q_from[0], -q_from[1:]  # q_to * conj(q_from)\n"
                "        w, v = w1 * w2 - v1 @ v2, w1 * v2 + w2 * v1 + np.cross(v1, v2)\n"
                "        if w < 0.0:\n"
                "            w, v = -w, -v\n"
                "        s = np.linalg.norm(v)\n"
                "        return v if s < 1e-12 else v / s * 2.0 * np.arctan2(s, w)\n",
            ),
            (
                "variable_impedance",
                "        dK = np.clip(target - self.K, -rate * dt, rate * dt)\n",
                "        dK = (target - self.K) * min(1.0, dt / 0.5)  # a first-order filter, time constant 0.5 s\n",
            ),
            (
                "variable_impedance",
                "        F_meas = self.get_measured_force()\n        self.update_phase(x_des, -F_meas[2])\n",
                "        F_meas = self.get_measured_force()\n"
                "        self._recent = (getattr(self, '_recent', []) + [-F_meas[2]])[-3:]\n"
                "        self.update_phase(x_des, float(np.mean(self._recent)))\n",
            ),
            (
                "variable_impedance",
                "        self.tank_min, self.tank_max = 0.01, 0.2  # [J]\n        self.tank_initial = 0.1  # [J]\n",
                "        self.tank_min, self.tank_max = 0.02, 0.3  # [J]\n        self.tank_initial = 0.15  # [J]\n",
            ),
        ),
    ),
)

BUGS = (
    Variant(
        "admittance_force_sign",
        "admittance",
        "the measured wrench enters with the wrong sign (F_des + F_meas): the arm runs towards a push",
        (
            (
                "admittance_controller",
                "        wrench = F_des - F_meas - self.D_a @ self.xdot_c - self.K_a @ displacement\n",
                "        wrench = F_des + F_meas - self.D_a @ self.xdot_c - self.K_a @ displacement\n",
            ),
        ),
    ),
    Variant(
        "admittance_first_order",
        "admittance",
        "M_a ignored: the compliant frame integrates the first-order law D_a xdot_c + K_a (x_c - x_des) = F",
        (
            (
                "admittance_controller",
                "        self.xddot_c = np.linalg.solve(self.M_a, wrench)\n"
                "        self.xdot_c = self.xdot_c + self.xddot_c * dt\n",
                "        self.xddot_c = np.zeros(6)  # M_a ignored\n"
                "        self.xdot_c = np.linalg.solve(self.D_a, wrench + self.D_a @ self.xdot_c)\n",
            ),
        ),
    ),
    Variant(
        "admittance_inner_loop_tracks_x_des",
        "admittance",
        "the inner loop tracks x_des instead of the compliant frame x_c",
        (
            (
                "admittance_controller",
                "            [self.x_c - data.xpos[self.ee_body_id], "
                "self._rotation_from_to(data.xquat[self.ee_body_id], self.quat_c)]",
                "            [np.asarray(x_des, dtype=float) - data.xpos[self.ee_body_id], "
                "self._rotation_from_to(data.xquat[self.ee_body_id], quat_des)]",
            ),
        ),
    ),
    Variant(
        "variable_impedance_one_step_switch",
        "variable_impedance",
        "stiffness switched to the phase's target in one step (no rate limit)",
        (
            (
                "variable_impedance",
                "        dK = np.clip(target - self.K, -rate * dt, rate * dt)\n",
                "        dK = target - self.K  # switched in one step\n",
            ),
        ),
    ),
    Variant(
        "variable_impedance_tank_sign",
        "variable_impedance",
        "the tank's bookkeeping sign flipped: a stiffness increase fills the tank instead of draining it",
        (
            (
                "variable_impedance",
                "        self.tank_energy -= float(cost.sum())\n",
                "        self.tank_energy += float(cost.sum())\n",
            ),
        ),
    ),
    Variant(
        "variable_impedance_phase_from_position",
        "variable_impedance",
        "contact decided from position alone (the tip at the expected surface), not from the sensor",
        (
            (
                "variable_impedance",
                "        if normal_force > self.contact_on or "
                '(self.phase == "contact" and normal_force > self.contact_off):',
                "        at_surface = self.expected_contact_z is not None and (\n"
                "            self.data.xpos[self.ee_body_id][2] <= self.expected_contact_z\n"
                "        )\n"
                "        if at_surface and x_des[2] < self.expected_contact_z:",
            ),
        ),
    ),
)

VARIANTS = {variant.name: variant for variant in ALTERNATIVES + BUGS}


def materialize(variant: Variant, out_dir: Path) -> Path:
    """Write the variant as a student's two assignment folders of code files; returns the extension folder.

    ``out_dir/lab07`` holds the reference core module, ``out_dir/lab07_extensions`` the extension
    modules with the variant's patches (the grader finds the core lab beside the extension folder).
    """
    core_dir = Path(out_dir) / manifest.LAB07.name
    core_dir.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(SOLUTIONS / "impedance_controller.py", core_dir / "impedance_controller.py")
    return examples.patched_reference(
        variant.patches, Path(out_dir) / manifest.LAB07_EXTENSIONS.name, label=f"bank variant {variant.name}",
        assignment=manifest.LAB07_EXTENSIONS,
    )  # fmt: skip
