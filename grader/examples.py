"""Example submissions: the analysis answers an honest student would hand in, and notebook-form submissions.

Used by the grader's bank tests and by the bundled example class of the
main job. ``measure_answers`` runs the analysis notebook's experiments with a
submission's own code, exactly as a student does in ``06_analysis.ipynb``,
and reports the numbers; the grader then has to reproduce them.
"""

from __future__ import annotations

import json
import math
import pprint
import subprocess
import sys
from pathlib import Path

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
    """A minimal ``06_analysis.ipynb`` (nbformat 4 JSON) holding just the answer cell."""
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
