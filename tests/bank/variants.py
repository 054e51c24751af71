"""The bank of submissions that proves the grader valid: alternatives that must score 100, and realistic bugs.

Each patched variant is the reference (``solutions/``) with text replacements,
so the bank follows the reference when it changes; :func:`materialize`
refuses a replacement that no longer applies. ``independent`` and the four
in ``alternatives/`` (each named for how its structure differs) are complete
solutions written from the lab text and the notebooks' docstrings without
looking at the reference; each is graded as code files and as notebooks (the
release notebooks with its code in their solution cells).

A bug names its own criterion: the tests assert it loses at least 60 % of that
criterion and at most 2 points elsewhere. A bug that a single check is there
for (a torque command out of range, the torque's reference point) names that
check instead: it must lose all of that check's points, and at most 2 points
elsewhere (a proportionate penalty: the rest of its criterion still works).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from forcelab import manifest
from grader.examples import MISTAKES, patched_reference

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"
ALTERNATIVES_DIR = Path(__file__).resolve().parent / "alternatives"
INDEPENDENT = ALTERNATIVES_DIR / "independent"
RELEASE = ROOT / "notebooks" / "release" / manifest.LAB07.name


@dataclasses.dataclass(frozen=True)
class Variant:
    name: str
    criterion: str | None  # None: an alternative-correct submission (must score 100)
    description: str
    patches: tuple[tuple[str, str, str], ...] = ()  # (module, old text, new text)
    source: Path = SOLUTIONS
    wrong_choices: bool = False  # the analysis answers get the multiple-choice questions wrong
    invented_numbers: bool = False  # the analysis numbers are not the ones the code produces
    checks: tuple[str, ...] = ()  # a bug one check is there for: it loses all of these checks' points (in criterion)
    form: str = "code"  # "code": the three .py files; "notebooks": the six notebooks holding them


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

# Four solutions written from the lab text and the notebooks' docstrings only, each unlike the reference.
INDEPENDENT_ALTERNATIVES = (
    Variant(
        "rotmat_lab_layout",
        None,
        "rotation-matrix orientation error (magnitude sin angle); compute_torques unclipped, clipping in the run "
        "loops as in the lab text; surface_following lowers its own set-point onto the table",
        source=ALTERNATIVES_DIR / "rotmat_lab_layout",
    ),
    Variant(
        "shared_helpers",
        None,
        "pose error, velocity error and posture torque as module-level helpers that force_controller.py imports; "
        "quaternion-log orientation error; dynamically consistent nullspace; a velocity-servo guarded approach",
        source=ALTERNATIVES_DIR / "shared_helpers",
    ),
    Variant(
        "extra_kwargs",
        None,
        "extra keyword arguments on compute_torques and the run functions (a velocity feed-forward from "
        "surface_following, callbacks); small-angle 2 vec(q) orientation error; an admittance-style approach",
        source=ALTERNATIVES_DIR / "extra_kwargs",
    ),
    Variant(
        "scipy_threshold_switch",
        None,
        "SciPy rotations (as_rotvec), mj_jac at the tip, the mass matrix from mj_fullM; a force-threshold switch "
        "after a fast-then-slow descent; a set-point moved by np.interp in time",
        source=ALTERNATIVES_DIR / "scipy_threshold_switch",
    ),
)
ALTERNATIVES = (
    ALTERNATIVES
    + INDEPENDENT_ALTERNATIVES
    + tuple(
        dataclasses.replace(
            v, name=f"{v.name}_notebooks", description=f"{v.description} (as notebooks)", form="notebooks"
        )
        for v in INDEPENDENT_ALTERNATIVES
    )
)
TORQUE_LIMIT_CHECK = "torques within actuator limits"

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
        checks=(TORQUE_LIMIT_CHECK,),
    ),
    Variant(
        "torques_clipped_to_100",
        "impedance",
        "the lab text's single ±100 N·m clip on every joint (the wrist motors give 12 N·m)",
        (
            (
                "impedance_controller",
                "        return np.clip(tau, self.tau_min, self.tau_max)",
                "        return np.clip(tau, -100.0, 100.0)",
            ),
        ),
        checks=(TORQUE_LIMIT_CHECK,),
    ),
    Variant(
        "sensor_torque_about_site",
        "force_control",
        "sensor_wrench_world's torque taken about the sensor site, not the tip",
        (
            (
                "impedance_controller",
                "    t_tip_world = t_site_world - np.cross(p_tip_world - p_site_world, f_env_world)",
                "    t_tip_world = t_site_world  # about the sensor site",
            ),
        ),
        checks=("sensor_wrench_world: torque about the tip",),
    ),
    Variant(
        "force_orientation_not_fed_back",
        "force_control",
        "the force controller's pose part feeds back no orientation error (rotations only damped)",
        (
            (
                "force_controller",
                "pose_error = np.concatenate([x_des - x_cur, self._orientation_error(quat_des)])",
                "pose_error = np.concatenate([x_des - x_cur, np.zeros(3)])",
            ),
        ),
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
        "surface_following_pulls",
        "surface_following",
        "the normal force's sign flipped once the path starts: the tip presses to settle, then pulls away from "
        "the table and traces the circle in the air",
        (
            (
                "surface_following",
                "    steps_per_point = max(1, int(round(time_per_point / dt)))",
                "    F_des[2] = float(F_normal)  # pulls instead of pushes\n"
                "    steps_per_point = max(1, int(round(time_per_point / dt)))",
            ),
        ),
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


def notebook_form(code_dir: Path, answers: dict, out_dir: Path) -> Path:
    """The code of ``code_dir`` as a student's six notebooks: the release, each module's code in a solution cell.

    A module's whole code goes into the first solution cell that exports to it (notebook 01's
    ``sensor_wrench_world`` cell for impedance_controller.py); its later solution cells keep
    only their export marker, as a student who wrote everything in one cell would leave them.
    """
    import nbformat

    from forcelab import export

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    placed: set[str] = set()
    for path in sorted(RELEASE.glob("*.ipynb")):
        notebook = nbformat.read(path, as_version=4)
        for cell in notebook.cells:
            if not cell.metadata.get("nbgrader", {}).get("solution"):
                continue
            if export.answers_cell({"cells": [cell]}) is cell:
                cell.source = "# forcelab: answers\nANSWERS = " + repr(answers)
                continue
            module = export.export_target(cell)
            if module is None:
                continue
            body = "" if module in placed else (Path(code_dir) / f"{module}.py").read_text(encoding="utf-8")
            placed.add(module)
            cell.source = f"# forcelab: export to {module}.py\n{body}"
        nbformat.write(notebook, out_dir / path.name)
    return out_dir


def prepare(name: str, out_dir: Path) -> Path:
    """The variant's code in ``out_dir`` and its analysis notebook, the numbers its own code produces.

    A variant in notebook form: its code in ``out_dir/code`` (where its answers are
    measured) and the six notebooks in ``out_dir``, which are what gets graded.
    """
    from grader import examples

    variant = VARIANTS[name]
    code = materialize(variant, Path(out_dir) / "code" if variant.form == "notebooks" else out_dir)
    answers = examples.measure_answers(code, variant.wrong_choices)
    if variant.invented_numbers:
        answers = invent(answers)
    if variant.form == "notebooks":
        return notebook_form(code, answers, out_dir)
    examples.write_answers_notebook(answers, code / manifest.LAB07.analysis_notebook.file)
    return code
