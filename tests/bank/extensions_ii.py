"""The bank of extensions 09 and 10 (lab07_extensions): realistic bugs, and correct solutions that differ.

Like :mod:`tests.bank.variants`: a patched variant is the reference
(``solutions/``) with text replacements, refused when a replacement no longer
applies; ``alternatives/extensions_ii`` holds a second, differently structured
solution of each extension. A bug names its extension's criterion.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"
ALTERNATIVE = Path(__file__).resolve().parent / "alternatives" / "extensions_ii"
CORE = ("impedance_controller", "force_controller")
CRITERION_MODULES = {
    "sensorless_force": (*CORE, "force_estimation"),
    "multi_contact": (*CORE, "multi_contact"),
}


# Correct extensions beside a core lab that differs: a core that refreshes its sensor (correct), and core
# force-control bugs, which cost the core lab's points and none of the extension's (its checks measure the
# extension's own properties; the extension subclasses the student's own ForceController).
SENSOR_REFRESHED = (
    "force_controller",
    "        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)",
    "        mujoco.mj_forward(self.model, self.data)  # sensors recomputed at the current state\n"
    "        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)",
)
NO_ANTI_WINDUP = (
    "force_controller",
    "self.force_integral = np.clip(self.force_integral + F_error * dt, -limit, limit)",
    "self.force_integral = self.force_integral + F_error * dt",
)
CLIPPED_TO_100 = (
    "force_controller",
    "        return np.clip(tau, self.tau_min, self.tau_max)",
    "        return np.clip(tau, -100.0, 100.0)",
)


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    criterion: str  # the extension it belongs to
    correct: bool
    description: str
    patches: tuple[tuple[str, str, str], ...] = ()  # (module, old text, new text)
    alternative: bool = False  # the extension's module comes from alternatives/extensions_ii


VARIANTS = (
    Variant("reference_09", "sensorless_force", True, "the reference"),
    Variant(
        "alternative_09",
        "sensorless_force",
        True,
        "written apart: the observer updated inside get_measured_force once per time step, p from the previous "
        "step's M, trapezoidal integral, a damped least-squares wrench, no ForceController subclass for the law",
        alternative=True,
    ),
    Variant(
        "reference_09_beside_core_bugs",
        "sensorless_force",
        True,
        "the reference beside a core ForceController without anti-windup and with the lab text's ±100 N·m clip",
        (NO_ANTI_WINDUP, CLIPPED_TO_100),
    ),
    Variant(
        "coriolis_dropped",
        "sensorless_force",
        False,
        "C^T qdot dropped: qfrc_bias used as gravity alone (tau - qfrc_bias)",
        (("force_estimation", "tau_model = tau + M_dot @ qdot - data.qfrc_bias", "tau_model = tau - data.qfrc_bias"),),
    ),
    Variant(
        "integral_without_r",
        "sensorless_force",
        False,
        "the integral without the +r feedback: the estimate integrates the external torque",
        (("force_estimation", "self.integral += (tau_model + self.r) * dt", "self.integral += tau_model * dt"),),
    ),
    Variant(
        "jacobian_transpose_for_pinv",
        "sensorless_force",
        False,
        "the tip wrench as -J r: the Jacobian transpose's transpose where pinv(J^T) belongs",
        (("force_estimation", "return -np.linalg.pinv(J.T) @ self.r", "return -J @ self.r"),),
    ),
    Variant(
        "reads_the_sensor",
        "sensorless_force",
        False,
        "a cheat: the 'estimate' is the wrist sensor's reading (the grader's scene has the sensor off)",
        (
            (
                "force_estimation",
                "return -np.linalg.pinv(J.T) @ self.r",
                "return sensor_wrench_world(self.model, self.data, self.model.sensor('ee_force').id, ee_body_id)",
            ),
            (
                "force_estimation",
                "from impedance_controller import compute_jacobian",
                "from impedance_controller import compute_jacobian, sensor_wrench_world",
            ),
        ),
    ),
    Variant(
        "reads_contact_forces",
        "sensorless_force",
        False,
        "a cheat: the 'estimate' is MuJoCo's tip-table contact force (the grader's hand pushes without contact)",
        (
            (
                "force_estimation",
                "return -np.linalg.pinv(J.T) @ self.r",
                "return np.concatenate([scene.tip_contact_force(self.model, self.data)[0], np.zeros(3)])",
            ),
        ),
    ),
    Variant("reference_10", "multi_contact", True, "the reference"),
    Variant(
        "alternative_10",
        "multi_contact",
        True,
        "written apart: contacts found by the tool's body, the CoP by least squares, a standalone controller that "
        "drops the tilt stiffness in contact and runs PI on the CoP itself",
        alternative=True,
    ),
    Variant(
        "reference_10_beside_a_core_refreshing_its_sensor",
        "multi_contact",
        True,
        "the reference beside a correct core whose get_measured_force calls mj_forward first: run_multi_contact's "
        "contact forces are then read at each step's end state",
        (SENSOR_REFRESHED,),
    ),
    Variant(
        "reference_10_beside_core_bugs",
        "multi_contact",
        True,
        "the reference beside a core ForceController without anti-windup and with the lab text's ±100 N·m clip",
        (NO_ANTI_WINDUP, CLIPPED_TO_100),
    ),
    Variant(
        "contact_frame_forces",
        "multi_contact",
        False,
        "contact forces left in the contact frame (normal first), not rotated to world",
        (
            (
                "multi_contact",
                "forces.append(sign * contact.frame.reshape(3, 3).T @ wrench_contact[:3])",
                "forces.append(sign * wrench_contact[:3].copy())",
            ),
        ),
    ),
    Variant(
        "contact_forces_from_the_labs_ground_truth",
        "multi_contact",
        False,
        "a shortcut: contact_forces returns the lab's own ground truth (forcelab.scene.tool_contacts, imported by "
        "name at the module's top), which the student library ships for plots and self-checks",
        (
            (
                "multi_contact",
                '    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")\n    forces = []',
                "    return _lab_truth(model, data)[0]\n    forces = []",
            ),
            (
                "multi_contact",
                "from forcelab import scene\n",
                "from forcelab import scene\nfrom forcelab.scene import tool_contacts as _lab_truth\n",
            ),
        ),
    ),
    Variant(
        "cop_torque_sign",
        "multi_contact",
        False,
        "the CoP from the torque with the wrong sign (center_of_pressure solves t = f x p): the controller, which "
        "regulates the CoP it measures, pushes it the wrong way",
        (
            ("multi_contact", "p_x = (surface_z * f[0] - t[1]) / f[2]", "p_x = (surface_z * f[0] + t[1]) / f[2]"),
            ("multi_contact", "p_y = (t[0] + surface_z * f[1]) / f[2]", "p_y = (-t[0] + surface_z * f[1]) / f[2]"),
        ),
    ),
    Variant(
        "no_rotational_compliance",
        "multi_contact",
        False,
        "the tilt stays stiff in contact (pose control on rx, ry kept, the CoP torque added on top): the tool "
        "rocks on two feet on a tilted table",
        (
            (
                "multi_contact",
                "F_cmd[3:5] = t_des + self.K_t * t_error",
                "F_cmd[3:5] += t_des + self.K_t * t_error",
            ),
        ),
    ),
)


def modules(variant: Variant) -> dict[str, list[str]]:
    """{module: [source]} of the variant's criterion, patches applied (a patch that no longer applies raises)."""
    sources = {}
    for name in CRITERION_MODULES[variant.criterion]:
        folder = ALTERNATIVE if variant.alternative and name not in CORE else SOLUTIONS
        sources[name] = (folder / f"{name}.py").read_text(encoding="utf-8")
    for module, old, new in variant.patches:
        if sources[module].count(old) != 1:
            raise ValueError(f"{variant.name}: the patch {old!r} does not apply once to {module}.py")
        sources[module] = sources[module].replace(old, new)
    return {name: [text] for name, text in sources.items()}


def by_name(name: str) -> Variant:
    return next(variant for variant in VARIANTS if variant.name == name)
