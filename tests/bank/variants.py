"""The bank of submissions that proves the grader valid: alternatives that must score 100, and realistic bugs.

Each patched variant is the reference (``solutions/``) with text replacements,
so the bank follows the reference when it changes; :func:`materialize`
refuses a replacement that no longer applies. ``independent`` is a complete
second solution written without looking at the reference.

A bug names its own criterion: the tests assert it loses at least 60 % of that
criterion and at most 2 points elsewhere.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from forcelab import manifest
from grader.examples import MISTAKES, patched_reference

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"
INDEPENDENT = Path(__file__).resolve().parent / "alternatives" / "independent"


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    criterion: str | None  # None: an alternative-correct submission (must score 100)
    description: str
    patches: tuple[tuple[str, str, str], ...] = ()  # (module, old text, new text)
    source: Path = SOLUTIONS
    wrong_choices: bool = False  # the analysis answers get the multiple-choice questions wrong
    invented_numbers: bool = False  # the analysis numbers are not the ones the code produces


ALTERNATIVES = (
    Variant("reference", None, "the reference solution, as generated from the instructor notebooks"),
    Variant(
        "independent", None, "a second solution written independently from the API and the lab text", source=INDEPENDENT
    ),
    Variant(
        "alternative_gains_and_schedules",
        None,
        "small-angle orientation error (w >= 0 handled), pseudo-inverse nullspace, other default gains, softer "
        "force gains, waypoints held as a staircase instead of interpolated, mj_forward before reading the sensor",
        (
            (
                "impedance_controller",
                "    if quat_err[0] < 0.0:\n        quat_err = -quat_err\n",
                "    if quat_err[0] < 0.0:\n        quat_err = -quat_err\n"
                "    return 2.0 * quat_err[1:]  # small-angle\n",
            ),
            (
                "impedance_controller",
                "self.K = np.diag([500.0, 500.0, 500.0, 50.0, 50.0, 50.0])",
                "self.K = np.diag([400.0, 400.0, 400.0, 40.0, 40.0, 40.0])",
            ),
            ("impedance_controller", "self.K_null = 10.0 * np.eye(model.nv)", "self.K_null = 20.0 * np.eye(model.nv)"),
            (
                "impedance_controller",
                "tau_null = tau_posture - J.T @ (Lambda @ (J_Minv @ tau_posture))",
                "tau_null = tau_posture - np.linalg.pinv(J) @ (J @ tau_posture)",
            ),
            ("force_controller", "self.K_f = 0.5", "self.K_f = 0.3"),
            ("force_controller", "self.K_i = 10.0", "self.K_i = 15.0"),
            ("force_controller", "self.D_f = 150.0", "self.D_f = 200.0"),
            ("surface_following", "step(start + (end - start) * k / steps_per_point)", "step(end)"),
            (
                "force_controller",
                "        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)",
                "        mujoco.mj_forward(self.model, self.data)  # sensors recomputed at the current state\n"
                "        return sensor_wrench_world(self.model, self.data, self.sensor_id, self.ee_body_id)",
            ),
        ),
    ),
)

BUGS = (
    Variant(
        "jacobian_rows_swapped",
        "jacobian",
        "angular rows first, then linear",
        MISTAKES["jacobian_rows_swapped"],
    ),
    Variant(
        "jacobian_angular_rows_zero",
        "jacobian",
        "the angular rows left at zero",
        (
            (
                "impedance_controller",
                "return np.vstack([jac_pos, jac_rot])",
                "return np.vstack([jac_pos, np.zeros_like(jac_rot)])",
            ),
        ),
    ),
    Variant(
        "pose_error_sign_flipped",
        "impedance",
        "current minus desired instead of desired minus current",
        (
            (
                "impedance_controller",
                "return np.concatenate([np.asarray(x_des, dtype=float) - x_cur, orientation_error(quat_des, quat_cur)])",  # noqa: E501
                "return -np.concatenate([np.asarray(x_des, dtype=float) - x_cur, orientation_error(quat_des, quat_cur)])",  # noqa: E501
            ),
        ),
    ),
    Variant(
        "quaternion_conjugate_wrong",
        "impedance",
        "conj(q_cur) * q_des: the error in the body frame",
        (
            (
                "impedance_controller",
                "mujoco.mju_mulQuat(quat_err, np.asarray(quat_des, dtype=float), quat_cur_conj)",
                "mujoco.mju_mulQuat(quat_err, quat_cur_conj, np.asarray(quat_des, dtype=float))",
            ),
        ),
    ),
    Variant(
        "velocity_error_sign_flipped",
        "impedance",
        "J qdot - xdot_des",
        (
            (
                "impedance_controller",
                "return np.asarray(xdot_des, dtype=float) - J @ self.data.qvel",
                "return J @ self.data.qvel - np.asarray(xdot_des, dtype=float)",
            ),
        ),
    ),
    Variant(
        "no_gravity_compensation",
        "impedance",
        "qfrc_bias left out of the impedance torques",
        (("impedance_controller", "tau = J.T @ F_task + tau_null + data.qfrc_bias", "tau = J.T @ F_task + tau_null"),),
    ),
    Variant(
        "q_null_zeros",
        "impedance",
        "the posture target is q = 0, not the home posture",
        MISTAKES["q_null_zeros"],
    ),
    Variant(
        "torques_not_clipped",
        "impedance",
        "impedance torques never clipped to ctrlrange",
        MISTAKES["torques_not_clipped"],
    ),
    Variant(
        "raw_sensor_reading",
        "force_control",
        "the raw sensor values: site frame, parent-on-probe sign, weight in",
        MISTAKES["raw_sensor_reading"],
    ),
    Variant(
        "probe_weight_kept",
        "force_control",
        "rotated to world axes but the probe's weight not removed",
        (
            (
                "impedance_controller",
                "f_env_world = R_site_world @ data.sensordata[adr : adr + 3] + weight_world",
                "f_env_world = R_site_world @ data.sensordata[adr : adr + 3]",
            ),
        ),
    ),
    Variant(
        "force_axis_x_instead_of_z",
        "force_control",
        "set_force_axis('z') selects world x",
        (("force_controller", 'AXIS_INDEX = {"x": 0, "y": 1, "z": 2}', 'AXIS_INDEX = {"x": 2, "y": 1, "z": 0}'),),
    ),
    Variant(
        "integral_never_accumulates",
        "force_control",
        "the integral is overwritten each step, never summed",
        MISTAKES["integral_never_accumulates"],
    ),
    Variant(
        "surface_following_ignores_path",
        "surface_following",
        "the set-point stays at the path's first point",
        MISTAKES["surface_following_ignores_path"],
    ),
    Variant(
        "analysis_numbers_invented",
        "analysis",
        "plausible numbers written down instead of measured, and the choices guessed wrong",
        wrong_choices=True,
        invented_numbers=True,
    ),
)


def invent(answers: dict) -> dict:
    """Plausible-looking numbers that were not measured: every measured figure 30 % off."""
    invented = dict(answers)
    for key, value in answers.items():
        measured = (
            not key.endswith(("_gains", "_gains_soft", "_gains_stiff", "_force")) or "steady" in key or "peak" in key
        )
        if measured and isinstance(value, float):
            invented[key] = round(value * 1.3 + 0.01, 4)
    return invented


VARIANTS = {variant.name: variant for variant in ALTERNATIVES + BUGS}


def materialize(variant: Variant, out_dir: Path) -> Path:
    """Write the variant's three modules into ``out_dir`` (code-artifact form); returns ``out_dir``."""
    return patched_reference(variant.patches, out_dir, variant.source, f"bank variant {variant.name}")


def prepare(name: str, out_dir: Path) -> Path:
    """The variant's code in ``out_dir`` and its analysis notebook, the numbers its own code produces."""
    from grader import examples

    variant = VARIANTS[name]
    folder = materialize(variant, out_dir)
    answers = examples.measure_answers(folder, variant.wrong_choices)
    if variant.invented_numbers:
        answers = invent(answers)
    examples.write_answers_notebook(answers, folder / manifest.LAB07.analysis_notebook.file)
    return folder
