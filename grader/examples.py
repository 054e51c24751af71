"""Example submissions: realistic mistakes, the analysis answers an honest student would hand in, answer notebooks.

Used by the grader's bank tests and by the bundled example class of the
main job (:mod:`grader.example_class`): :data:`MISTAKES` are text patches to
the reference (``solutions/``), as a student would have typed them, and
:func:`patched_reference` writes the reference with some of them applied.
:func:`measure_answers` runs the analysis notebook's experiments with a
submission's own code, exactly as a student does in the analysis notebook,
and reports the numbers; the grader then has to reproduce them.
"""

from __future__ import annotations

import json
import math
import pprint
import shutil
import subprocess
import sys
from pathlib import Path

from forcelab import manifest
from grader import layout

# The example class's mistakes (the bank, tests/bank/variants.py, grades each of them too):
# name -> ((module, text in the reference, what the student wrote instead), ...)
MISTAKES: dict[str, tuple[tuple[str, str, str], ...]] = {
    "jacobian_rows_swapped": (
        ("impedance_controller", "return np.vstack([jac_pos, jac_rot])", "return np.vstack([jac_rot, jac_pos])"),
    ),
    "q_null_zeros": (
        (
            "impedance_controller",
            "self.q_null = model.key_qpos[home].copy() if home >= 0 else data.qpos.copy()  # [rad]",
            "self.q_null = np.zeros(model.nv)",
        ),
    ),
    "torques_not_clipped": (
        ("impedance_controller", "        return np.clip(tau, self.tau_min, self.tau_max)", "        return tau"),
    ),
    "raw_sensor_reading": (
        (
            "impedance_controller",
            "    p_tip_world = data.xpos[ee_body_id]\n",
            "    return np.concatenate([data.sensordata[0:3], data.sensordata[3:6]])\n"
            "    p_tip_world = data.xpos[ee_body_id]\n",
        ),
    ),
    "integral_never_accumulates": (
        (
            "force_controller",
            "self.force_integral = np.clip(self.force_integral + F_error * dt, -limit, limit)",
            "self.force_integral = np.clip(F_error * dt, -limit, limit)",
        ),
    ),
    "surface_following_ignores_path": (
        ("surface_following", "step(start + (end - start) * k / steps_per_point)", "step(path_xy[0])"),
    ),
}


def patched_reference(
    patches, out_dir: Path, source: Path = layout.SOLUTIONS, label: str = "patched", assignment=manifest.LAB07
) -> Path:
    """The student modules of ``source`` (default: the reference) in ``out_dir``, with ``patches`` applied.

    A patch (module, old text, new text) must match exactly once: a patch that
    no longer applies (the reference changed) is refused, naming ``label``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for module in assignment.module_names:
        shutil.copyfile(Path(source) / f"{module}.py", out_dir / f"{module}.py")
    for module, old, new in patches:
        path = out_dir / f"{module}.py"
        text = path.read_text(encoding="utf-8")
        if text.count(old) != 1:
            raise ValueError(f"{label}: {old!r} occurs {text.count(old)} times in {module}.py")
        path.write_text(text.replace(old, new), encoding="utf-8")
    return out_dir


Q1_GAINS = [800.0, 50.0, round(2 * math.sqrt(800.0 * 6.0), 3), 10.0]
Q2_SOFT = [200.0, 20.0, 40.0, 4.0]
Q2_STIFF = [2000.0, 200.0, 100.0, 10.0]
Q3_FORCE = 10.0


def _measure(lab, wrong_choices: bool) -> dict:
    from forcelab import experiments

    def figure(experiment, name):
        """The figure as the notebook shows it; None when it is not measurable (the student writes None)."""
        try:
            result = experiment.run(lab)
        except Exception:  # noqa: BLE001 - the student's code raised: nothing to measure
            return None
        value = float(result.figures.get(name, float("nan")))
        return round(value, 6) if math.isfinite(value) and not result.fault else None

    return {
        "q1_gains": Q1_GAINS,
        "q1_deflection": figure(experiments.StaticPush(axis=0, load=5.0, gains=tuple(Q1_GAINS)), "deflection"),
        "q2_gains_soft": Q2_SOFT,
        "q2_gains_stiff": Q2_STIFF,
        "q2_steady_force_soft": figure(experiments.Step4Contact(gains=tuple(Q2_SOFT)), "steady_force"),
        "q2_steady_force_stiff": figure(experiments.Step4Contact(gains=tuple(Q2_STIFF)), "steady_force"),
        "q2_peak_force_soft": figure(experiments.Step4Contact(gains=tuple(Q2_SOFT)), "peak_force"),
        "q2_peak_force_stiff": figure(experiments.Step4Contact(gains=tuple(Q2_STIFF)), "peak_force"),
        "q3_force": Q3_FORCE,
        "q3_steady_state_error": figure(experiments.ForceRegulation(force=Q3_FORCE), "steady_state_error"),
        "q3_settling_time": figure(experiments.ForceRegulation(force=Q3_FORCE), "settling_time"),
        "q4_error_with_integral": figure(experiments.ForceRegulation(bias=3.0), "steady_state_error"),
        "q4_error_without_integral": figure(
            experiments.ForceRegulation(bias=3.0, overrides={"K_i": 0.0}), "steady_state_error"
        ),
        "q5_stiffness_doubled": "doubles" if wrong_choices else "halves",
        "q5_unknown_surface_height": "impedance" if wrong_choices else "force",
    }


def measure_answers(code_dir: Path, wrong_choices: bool = False) -> dict:
    """The analysis answers for the code in ``code_dir``, measured in a fresh process (its modules stay there)."""
    command = [sys.executable, "-m", "grader.examples", "answers", str(Path(code_dir).resolve())]
    if wrong_choices:
        command.append("--wrong-choices")
    output = subprocess.run(command, capture_output=True, text=True, check=True, timeout=600).stdout
    return json.loads(output.strip().splitlines()[-1])


def answers_notebook(answers: dict) -> dict:
    """A minimal analysis notebook (nbformat 4 JSON) holding just the answer cell."""
    source = "# forcelab: answers\nANSWERS = " + pprint.pformat(answers, sort_dicts=False, width=100) + "\n"
    return {
        "cells": [
            {
                "cell_type": "code",
                "execution_count": None,
                "id": "answers",
                "metadata": {"forcelab": {"answers": True}},
                "outputs": [],
                "source": source,
            }
        ],
        "metadata": {"kernelspec": {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}},
        "nbformat": 4,
        "nbformat_minor": 5,
    }


def write_answers_notebook(answers: dict, path: Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(answers_notebook(answers), indent=1) + "\n", encoding="utf-8")
    return path


def _main(argv: list[str]) -> None:
    if argv[:1] == ["answers"]:
        code_dir = argv[1]
        sys.path.insert(0, code_dir)
        import contextlib
        import io

        from forcelab import experiments

        with contextlib.redirect_stdout(io.StringIO()):
            answers = _measure(experiments.Lab.from_modules(), "--wrong-choices" in argv)
        print(json.dumps(answers))
        return
    raise SystemExit("usage: python -m grader.examples answers CODE_DIR [--wrong-choices]")


if __name__ == "__main__":
    _main(sys.argv[1:])
