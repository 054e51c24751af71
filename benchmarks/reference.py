"""The reference solutions' figures on the shipped scene, beside the targets the lab promises.

Run it from the repository root::

    .venv/bin/python benchmarks/reference.py

It runs ``solutions/`` through the same experiments the notebooks and the
grader use (:mod:`forcelab.experiments`), measured on the ground truth of
each run (MuJoCo's tip-table contact force and the tip's pose, a
:class:`forcelab.sim.Trace`; never the wrist sensor). It prints one row per
figure with its target, the wall time of each lab step, and the speed of the
control loop beside bare ``mj_step``; it exits with status 1 if any target is
missed. ``tests/test_reference_figures.py`` asserts the same rows through
:func:`reference_figures`.

Static stiffness is measured with D_pos = 2·sqrt(K_pos · 6 kg) (about
critical damping for the arm's ~6 kg task-space mass), K_ori = 50 N·m/rad
and D_ori = 10 N·m·s/rad.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from forcelab import experiments, scene, tasks
from forcelab.experiments import Lab

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"

EXTERNAL_FORCE = 5.0  # [N] static stiffness load at the tip
STIFFNESSES = (200.0, 500.0, 2000.0)  # [N/m]
STIFFNESS_TOLERANCE = 0.05  # [-] displacement within 5 % of F/K
TASK_MASS = 6.0  # [kg] for the damping of the stiffness test: D_pos = 2 sqrt(K m)
K_ORI, D_ORI = 50.0, 10.0  # [N·m/rad], [N·m·s/rad]
STEP4_SOFT = (200.0, 20.0, 40.0, 4.0)  # (K_pos, K_ori, D_pos, D_ori)
STEP4_STIFF = (2000.0, 200.0, 100.0, 10.0)
STEP5_FORCE = 10.0  # [N]
STEP5_BIAS = 3.0  # [N] unmodelled load at the tip, as a constant joint torque
STEP6_FRICTIONS = (0.2, 0.25, 0.3)


class Row(NamedTuple):
    """One figure: ``measured`` is in ``unit``; ``target`` says what passes, in words."""

    group: str  # "hold", "stiffness", "step4", "step5", "step6"
    name: str
    measured: float
    unit: str
    target: str
    passed: bool


GROUPS = {
    "hold": "Hold the home pose (impedance control)",
    "stiffness": "Static stiffness under 5 N at the tip",
    "step4": "Step 4: impedance control into the table",
    "step5": "Step 5: force regulation, 10 N",
    "step6": "Step 6: surface following, 5 N on the 5 cm circle",
}


def reference_lab() -> Lab:
    """The reference solutions as the lab's student code (puts ``solutions/`` on ``sys.path``)."""
    if str(SOLUTIONS) not in sys.path:
        sys.path.insert(0, str(SOLUTIONS))
    return Lab.from_modules()


def _below(group, name, value, unit, limit) -> Row:
    return Row(group, name, float(value), unit, f"< {limit:g} {unit}", bool(value < limit))


def hold_rows(lab: Lab) -> list[Row]:
    home = experiments.Hold(duration=2.0).run(lab).figures
    perturbed = experiments.Hold(start_offset=(0.05,) * 7, duration=2.0).run(lab).figures
    start = "from home + 0.05 rad/joint, after 2 s"
    return [
        _below("hold", "from home, after 2 s: position drift", home["position_drift"] * 1e3, "mm", 0.1),
        _below("hold", "from home, after 2 s: orientation drift", home["orientation_drift"] * 1e3, "mrad", 1.0),
        _below("hold", f"{start}: position error", perturbed["position_drift"] * 1e3, "mm", 1.0),
        _below("hold", f"{start}: orientation error", perturbed["orientation_drift"] * 1e3, "mrad", 5.0),
    ]


def stiffness_rows(lab: Lab) -> list[Row]:
    rows = []
    for K_pos in STIFFNESSES:
        gains = (K_pos, K_ORI, 2.0 * np.sqrt(K_pos * TASK_MASS), D_ORI)
        expected = EXTERNAL_FORCE / K_pos  # [m]
        for axis, name in enumerate("xyz"):
            figures = experiments.StaticPush(axis=axis, load=EXTERNAL_FORCE, gains=gains, duration=2.0).run(lab).figures
            displacement = figures["deflection"]
            rows.append(
                Row(
                    "stiffness",
                    f"K_pos = {K_pos:g} N/m, 5 N along {name}: displacement",
                    displacement * 1e3,
                    "mm",
                    f"{expected * 1e3:.3f} mm ± 5 %",
                    bool(abs(displacement - expected) <= STIFFNESS_TOLERANCE * expected),
                )
            )
    return rows


def step4_rows(lab: Lab) -> list[Row]:
    soft = experiments.Step4Contact(gains=STEP4_SOFT).run(lab).figures
    stiff = experiments.Step4Contact(gains=STEP4_STIFF).run(lab).figures
    rows = [
        Row("step4", "K_pos 200: peak contact force", soft["peak_force"], "N",
            f"< {stiff['peak_force']:.1f} N (K_pos 2000)", soft["peak_force"] < stiff["peak_force"]),
        Row("step4", "K_pos 200: steady contact force", soft["steady_force"], "N",
            f"< {stiff['steady_force']:.3f} N (K_pos 2000)", soft["steady_force"] < stiff["steady_force"]),
    ]  # fmt: skip
    for label, figures in (("K_pos 200", soft), ("K_pos 2000", stiff)):
        expected = figures["expected_steady_force"]  # K x commanded penetration
        rows.append(
            Row(
                "step4",
                f"{label}: steady force vs K x penetration",
                figures["steady_force"],
                "N",
                f"{expected:.3f} N ± 15 %",
                bool(abs(figures["steady_force"] - expected) <= 0.15 * expected),
            )
        )
    return rows


def step5_rows(lab: Lab) -> list[Row]:
    plain = experiments.ForceRegulation(force=STEP5_FORCE).run(lab).figures
    biased = experiments.ForceRegulation(force=STEP5_FORCE, bias=STEP5_BIAS).run(lab).figures
    rows = [
        _below("step5", "steady-state error (last 0.5 s)", plain["steady_state_error"], "N", 0.05),
        _below("step5", "steady-state error, 3 N joint-torque bias", biased["steady_state_error"], "N", 0.1),
    ]
    for label, figures in (("", plain), (", 3 N bias", biased)):
        rows += [
            _below("step5", f"first-contact peak{label}", figures["peak_force"], "N", 30.0),
            _below("step5", f"time to stay within ±5 % after first contact{label}", figures["settling_time"], "s", 0.5),
            _below("step5", f"XY drift{label}", figures["xy_drift"] * 1e3, "mm", 1.0),
            _below("step5", f"orientation drift{label}", figures["orientation_drift"] * 1e3, "mrad", 10.0),
        ]
    return rows


def step6_rows(lab: Lab) -> list[Row]:
    rows = []
    for friction in STEP6_FRICTIONS:
        figures = experiments.SurfaceFollow(variant={"friction": friction}).run(lab).figures
        mu = f"mu = {friction:g}"
        kept = figures["contact_kept"] * 100.0
        rows += [
            Row("step6", f"{mu}: contact kept from first contact to the end", kept, "%", "= 100 %", kept == 100.0),
            _below("step6", f"{mu}: normal force std", figures["force_std"], "N", 0.3),
            Row("step6", f"{mu}: normal force mean", figures["force_mean"], "N", "5 ± 0.1 N",
                bool(abs(figures["force_mean"] - tasks.STEP6_FORCE) <= 0.1)),
            _below("step6", f"{mu}: radial RMS error", figures["radial_rms"] * 1e3, "mm", 1.5),
            _below("step6", f"{mu}: orientation drift", figures["orientation_drift"] * 1e3, "mrad", 10.0),
        ]  # fmt: skip
    return rows


ROW_MAKERS: dict[str, Callable[[Lab], list[Row]]] = {
    "hold": hold_rows,
    "stiffness": stiffness_rows,
    "step4": step4_rows,
    "step5": step5_rows,
    "step6": step6_rows,
}


def reference_figures(lab: Lab | None = None, timings: dict[str, float] | None = None) -> list[Row]:
    """Every figure of the reference solutions beside its target; ``timings`` gets each group's wall time [s]."""
    lab = lab if lab is not None else reference_lab()
    rows = []
    for group, make_rows in ROW_MAKERS.items():
        started = time.perf_counter()
        rows += make_rows(lab)
        if timings is not None:
            timings[group] = time.perf_counter() - started
    return rows


def loop_speed(lab: Lab, seconds: float = 3.0) -> tuple[float, float]:
    """Steps/s of the reference force-control loop (Step 5, not recorded) and of bare ``mj_step``, same scene."""
    model, data = scene.make_scene()
    ids = scene.ids(model)
    controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
    controller.set_force_axis("z")
    x_des, quat_des, F_des = tasks.step5_setpoint(model, data, STEP5_FORCE)
    steps = int(round(seconds / model.opt.timestep))
    started = time.perf_counter()
    for _ in range(steps):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, model.opt.timestep)
        mujoco.mj_step(model, data)
    loop = steps / (time.perf_counter() - started)

    model, data = scene.make_scene()
    bare_steps = 10 * steps
    started = time.perf_counter()
    for _ in range(bare_steps):
        mujoco.mj_step(model, data)
    bare = bare_steps / (time.perf_counter() - started)
    return loop, bare


def _format(value: float, unit: str) -> str:
    return f"{value:.1f} {unit}" if unit in ("%",) or abs(value) >= 100 else f"{value:.3f} {unit}"


def print_table(rows: list[Row]) -> None:
    name_width = max(len(row.name) for row in rows)
    measured = [_format(row.measured, row.unit) for row in rows]
    measured_width = max(len(text) for text in measured)
    target_width = max(len(row.target) for row in rows)
    group = None
    for row, text in zip(rows, measured):
        if row.group != group:
            group = row.group
            print(f"\n{GROUPS[group]}")
            print(f"  {'figure':<{name_width}}  {'measured':>{measured_width}}  {'target':<{target_width}}  result")
        mark = "pass" if row.passed else "FAIL"
        print(f"  {row.name:<{name_width}}  {text:>{measured_width}}  {row.target:<{target_width}}  {mark}")


def main() -> int:
    print(f"ForceLab reference figures: solutions/ on the shipped scene (MuJoCo {mujoco.__version__})")
    print("Ground truth: MuJoCo's tip-table contact force and the tip's pose (forcelab.sim.Trace), not the sensor.")
    print(
        f"Static stiffness: D_pos = 2 sqrt(K_pos x {TASK_MASS:g} kg), K_ori = {K_ORI:g} N·m/rad, "
        f"D_ori = {D_ORI:g} N·m·s/rad."
    )
    lab = reference_lab()
    timings: dict[str, float] = {}
    rows = reference_figures(lab, timings)
    print_table(rows)

    print("\nWall time per step")
    for group, seconds in timings.items():
        print(f"  {GROUPS[group]:<52} {seconds:6.2f} s")
    print(f"  {'total':<52} {sum(timings.values()):6.2f} s")

    loop, bare = loop_speed(lab)
    print("\nSpeed (same run)")
    print(f"  control loop (reference ForceController + mj_step): {loop:9,.0f} steps/s")
    print(f"  bare mj_step:                                       {bare:9,.0f} steps/s")
    print(f"  the controller costs {1e6 / loop - 1e6 / bare:.1f} µs a step; real time is {1 / 0.002:,.0f} steps/s")

    failed = [row for row in rows if not row.passed]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} figures meet their target")
    for row in failed:
        print(f"  MISSED: {GROUPS[row.group]}: {row.name}: {_format(row.measured, row.unit)}, target {row.target}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
