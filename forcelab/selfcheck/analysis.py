"""Public self-checks of the analysis answers (notebook 06), and the reader of the answers cell.

The answers are the value of ``ANSWERS = {...}`` in the code cell whose first
line is ``# forcelab: answers`` (its metadata also carries
``{"forcelab": {"answers": true}}``). :func:`read_answers` reads it from the
*saved* notebook without running anything (``ast.literal_eval``), as the
grader does; :func:`run_all` checks the keys, the types, the ranges and the
choices. Whether the numbers are what your controllers really produce is the
grader's job: it re-runs each experiment with the parameters you state.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from forcelab import experiments, export, manifest, scene, tasks
from forcelab.export import ANSWERS_MARKER, cell_source, read_notebook
from forcelab.messages import SAVE_FIRST, kernel_value
from forcelab.selfcheck._common import Report

NOTEBOOK = manifest.LAB07.analysis_notebook.file  # the notebook whose answer cell is graded
K_POS_RANGE = (100.0, 3000.0)  # [N/m] allowed translational stiffness in q1 and q2
Q3_FORCE_RANGE = (5.0, 20.0)  # [N]
CHOICES = {
    "q5_stiffness_doubled": ("doubles", "halves", "unchanged"),
    "q5_unknown_surface_height": ("impedance", "force"),
}
KEYS = {  # key: what it is [unit]
    "q1_gains": "[K_pos, K_ori, D_pos, D_ori] of your StaticPush run [N/m, N·m/rad, N·s/m, N·m·s/rad]",
    "q1_deflection": "figures['deflection'] of StaticPush(axis=0, load=5.0, gains=...) [m]",
    "q2_gains_soft": "[K_pos, K_ori, D_pos, D_ori] of the soft Step4Contact run",
    "q2_gains_stiff": "[K_pos, K_ori, D_pos, D_ori] of the stiff Step4Contact run",
    "q2_steady_force_soft": "figures['steady_force'] of the soft run [N]",
    "q2_steady_force_stiff": "figures['steady_force'] of the stiff run [N]",
    "q2_peak_force_soft": "figures['peak_force'] of the soft run [N]",
    "q2_peak_force_stiff": "figures['peak_force'] of the stiff run [N]",
    "q3_force": "the set-point of your ForceRegulation run [N], in [5, 20]",
    "q3_steady_state_error": "figures['steady_state_error'] of ForceRegulation(force=q3_force) [N]",
    "q3_settling_time": "figures['settling_time'] of the same run [s]",
    "q4_error_with_integral": "figures['steady_state_error'] of ForceRegulation(bias=3.0) [N]",
    "q4_error_without_integral": "the same with overrides={'K_i': 0.0} [N]",
    "q5_stiffness_doubled": "'doubles' | 'halves' | 'unchanged'",
    "q5_unknown_surface_height": "'impedance' | 'force'",
}


# ---------------------------------------------------------------- reading


def _load(notebook_path: str | Path) -> dict:
    path = Path(notebook_path)
    if not path.exists():
        raise ValueError(f"{path} not found: save the notebook first (the answers are read from the saved file)")
    return read_notebook(path)


def _answers_cells(notebook: dict) -> list[dict]:
    return [
        cell
        for cell in notebook["cells"]
        if cell.get("cell_type") == "code"
        and (
            bool(ANSWERS_MARKER.match((cell_source(cell).splitlines() or [""])[0]))
            or ((cell.get("metadata") or {}).get("forcelab") or {}).get("answers")
        )
    ]


def read_answers(notebook_path: str | Path = NOTEBOOK) -> dict:
    """The ``ANSWERS`` dict of the saved notebook, read with ``ast.literal_eval`` (nothing is executed).

    The answers cell is the code cell whose first line is ``# forcelab: answers``
    (or whose metadata says ``{"forcelab": {"answers": true}}``). Raises
    ValueError (:class:`forcelab.export.AnswersError` for the cell's content)
    with a reason a student understands: the notebook is missing or not a
    notebook, it has no answers cell, the cell does not assign ANSWERS, or
    ANSWERS is not a literal dict. The grader reads the answers with the same
    :func:`forcelab.export.read_answers`.
    """
    return export.read_answers(_load(notebook_path))


# ---------------------------------------------------------------- checking


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(answers, key, low=-math.inf, high=math.inf, unit="") -> list[str]:
    value = answers.get(key)
    if not _is_number(value):
        shown = f"the string {value!r}" if isinstance(value, str) else repr(value)
        return [f"{key} must be a finite number{f' [{unit}]' if unit else ''}, not {shown}"]
    if not low <= value <= high:
        return [f"{key} = {value!r} is outside [{low:g}, {high:g}]{f' {unit}' if unit else ''}"]
    return []


def _gains(answers, key) -> list[str]:
    value = answers.get(key)
    if not isinstance(value, (list, tuple)) or len(value) != 4 or not all(_is_number(v) for v in value):
        return [f"{key} must be a list of 4 numbers [K_pos, K_ori, D_pos, D_ori], not {value!r}"]
    problems = []
    if not K_POS_RANGE[0] <= value[0] <= K_POS_RANGE[1]:
        problems.append(f"{key}: K_pos = {value[0]:g} N/m is outside [{K_POS_RANGE[0]:g}, {K_POS_RANGE[1]:g}] N/m")
    if not all(v > 0 for v in value):
        problems.append(f"{key}: every stiffness and damping must be positive, got {list(value)}")
    return problems


def _choice(answers, key) -> list[str]:
    value, allowed = answers.get(key), CHOICES[key]
    if value in allowed:
        return []
    hint = ""
    if isinstance(value, str) and value.strip().lower() in allowed:
        hint = f" (write it exactly: {value.strip().lower()!r})"
    return [f"{key} must be one of {', '.join(map(repr, allowed))}, not {value!r}{hint}"]


def _check_keys(answers):
    missing = [key for key in KEYS if key not in answers]
    unknown = [key for key in answers if key not in KEYS]
    problems = []
    if missing:
        problems.append("missing: " + ", ".join(map(repr, missing)))
    if unknown:
        problems.append("unknown (check the spelling): " + ", ".join(map(repr, unknown)))
    return not problems, "; ".join(problems)


def _result(problems: list[str]):
    return not problems, "; ".join(problems)


def _check_q1(answers):
    return _result(_gains(answers, "q1_gains") + _number(answers, "q1_deflection", 0.0, 0.1, "m"))


def _check_q2(answers):
    problems = _gains(answers, "q2_gains_soft") + _gains(answers, "q2_gains_stiff")
    if not problems and not answers["q2_gains_soft"][0] < answers["q2_gains_stiff"][0]:
        problems.append("the soft run's K_pos must be smaller than the stiff run's")
    for key in ("q2_steady_force_soft", "q2_steady_force_stiff", "q2_peak_force_soft", "q2_peak_force_stiff"):
        problems += _number(answers, key, 0.0, 1e5, "N")
    for run in ("soft", "stiff"):
        steady, peak = answers.get(f"q2_steady_force_{run}"), answers.get(f"q2_peak_force_{run}")
        if _is_number(steady) and _is_number(peak) and peak < steady:
            problems.append(f"{run}: the peak force ({peak:g} N) cannot be below the steady force ({steady:g} N)")
    return _result(problems)


def _check_q3(answers):
    return _result(
        _number(answers, "q3_force", *Q3_FORCE_RANGE, "N")
        + _number(answers, "q3_steady_state_error", 0.0, 1e3, "N")
        + _number(answers, "q3_settling_time", 0.0, 3.0, "s")
    )


def _check_q4(answers):
    return _result(
        _number(answers, "q4_error_with_integral", 0.0, 1e3, "N")
        + _number(answers, "q4_error_without_integral", 0.0, 1e3, "N")
    )


def _check_q5(answers):
    return _result(_choice(answers, "q5_stiffness_doubled") + _choice(answers, "q5_unknown_surface_height"))


def check_answers(answers: dict, title: str = "Self-checks of your ANSWERS") -> Report:
    """A :class:`Report` of the keys, types, ranges and choices of ``answers`` (not yet finished)."""
    report = Report(title)
    report.run("exactly the expected keys", lambda: _check_keys(answers))
    report.run("q1: gains and deflection", lambda: _check_q1(answers))
    report.run("q2: soft and stiff contact", lambda: _check_q2(answers))
    report.run("q3: force regulation", lambda: _check_q3(answers))
    report.run("q4: integral action under a disturbance", lambda: _check_q4(answers))
    report.run("q5: choices", lambda: _check_q5(answers))
    return report


def run_all(notebook_path: str | Path = NOTEBOOK) -> None:
    """Read the answers from the saved notebook and check them; raises SelfCheckFailed on any problem."""
    report = Report("Self-checks of your ANSWERS (read from the saved notebook)")
    state = {}
    in_kernel = kernel_value("ANSWERS")  # what the answers cell gave when it last ran here (None: never ran)

    def read():
        notebook = _load(notebook_path)
        cells = _answers_cells(notebook)
        try:
            state["answers"] = export.read_answers(notebook)
        except export.AnswersError as error:
            if isinstance(in_kernel, dict):  # the kernel ran an answers cell that the saved file does not hold
                return False, f"{SAVE_FIRST} (the saved answers cell: {error})"
            raise
        if isinstance(in_kernel, dict) and in_kernel != state["answers"]:
            return False, f"{SAVE_FIRST} (the saved ANSWERS differ from the ones this kernel ran)"
        if len(cells) > 1:
            return (
                False,
                f"found {len(cells)} answers cells ('# forcelab: answers'); the grader reads the last: keep one",
            )
        if re.search(r"^\s*raise\s+NotImplementedError", cell_source(cells[-1]), flags=re.MULTILINE):
            return False, "the answers cell still raises NotImplementedError: delete that line"
        return True, ""

    if report.run(f"{Path(notebook_path).name}: a literal ANSWERS dict in the answers cell", read):
        checks = check_answers(state["answers"])
        report.lines.extend(checks.lines)
    report.finish()


# ---------------------------------------------------------------- the code this notebook runs


def _torque_shape(tau, model):
    shape = np.shape(tau)
    if shape != (model.nu,):
        return False, f"compute_torques returned shape {shape}, expected (nu,) = ({model.nu},)"
    return True, ""


def _probe_impedance(lab: experiments.Lab):
    if lab.ImpedanceController is None:
        return False, "ImpedanceController not found: save 03_impedance_control.ipynb, then rerun use_student_code()"
    model, data = scene.make_scene()
    controller = lab.ImpedanceController(model, data, model.body(scene.EE_BODY).id)
    controller.set_impedance(500.0, 50.0, 100.0, 10.0)
    x_home, quat_home = tasks.home_pose(model, data)
    return _torque_shape(controller.compute_torques(x_home, quat_home), model)


def _probe_run_impedance(lab: experiments.Lab):
    if lab.run_impedance_control is None:
        return False, "run_impedance_control not found: save 03_impedance_control.ipynb, rerun use_student_code()"
    model, data = scene.make_scene()
    controller = lab.ImpedanceController(model, data, model.body(scene.EE_BODY).id)
    x_home, quat_home = tasks.home_pose(model, data)
    lab.run_impedance_control(controller, [x_home], quat_home, duration_per_point=experiments.DT, dt=experiments.DT)
    return True, ""


def _probe_force(lab: experiments.Lab):
    if lab.ForceController is None:
        return False, "ForceController not found: save 04_force_control.ipynb, then rerun use_student_code()"
    model, data = scene.make_scene()
    ids = scene.ids(model)
    controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
    controller.set_force_axis("z")
    x_des, quat_des, F_des = tasks.step5_setpoint(model, data)
    return _torque_shape(controller.compute_torques(x_des, quat_des, F_des, experiments.DT), model)


def check_earlier_code(lab: experiments.Lab | None = None) -> None:
    """One call each into the code from notebooks 03-04 that this notebook's experiments run."""
    lab = lab or experiments.Lab.from_modules()
    report = Report("Your code that the analysis runs (from the saved notebooks 03 and 04)")
    report.run("ImpedanceController (03)", lambda: _probe_impedance(lab))
    report.run("run_impedance_control (03)", lambda: _probe_run_impedance(lab))
    report.run("ForceController (04)", lambda: _probe_force(lab))
    report.finish()
