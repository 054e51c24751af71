"""Extensions II, the reference's figures against MuJoCo's ground truth: sensorless force estimation
(notebook 09, the core scene) and multi-point contact (notebook 10, ``arm-flat-tool.xml``).

Run it from the repository root::

    .venv/bin/python benchmarks/extensions_estimation_contact.py

Each row is one figure of issue 10 beside its target; the script exits with
status 1 if any is missed. ``tests/test_extensions_figures.py`` asserts the
same rows through :func:`figures`. Ground truth is MuJoCo's: the tip-table
contact force (``mj_contactForce``), an external force the benchmark applies
itself (``xfrc_applied``), each foot's contact force and point; never the
wrist sensor nor the estimate under test.

Setup. Estimation: the reference ``MomentumObserver`` with K_O = 50 1/s reads
the motor currents of :mod:`forcelab.motors` (0.05 N·m of torque noise per
joint, 2 mA quantization), while the reference ``ForceController`` presses
10 N with the wrist sensor; the sensorless controller then regulates 10 N
with the observer alone. Joint friction: every joint gets
``JOINT_FRICTION`` of dry friction (``frictionloss``), which the observer's
model does not have. Multi-contact: the reference ``MultiContactController``
presses 20 N with the flat tool from home (the feet 5.5 cm above the table).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

import forcelab  # noqa: F401  (headless rendering set-up before mujoco is used)
from forcelab import contact_metrics, motors, scene, tasks

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"
DT = 0.002  # [s]

K_O = 50.0  # [1/s] observer gain
PRESS_FORCE = 10.0  # [N] notebook 09's push
PRESS_DURATION = 3.0  # [s]
STEADY_WINDOW = 1.0  # [s] the last second of a press is its steady state
STEP_FORCE = 10.0  # [N] the external force step on the held arm
JOINT_FRICTION = 0.3  # [N·m] unmodelled dry friction per joint
STATIC_TOLERANCE = 0.1  # [N] estimate vs contact force at 10 N
TIME_CONSTANT_TOLERANCE = 0.20  # [-] of 1 / K_O
NOISE_LIMIT = 0.1  # [N] std of the estimate
REGULATION_TOLERANCE = 0.2  # [N] sensorless steady error
FREE_MOTION_LIMIT = 0.5  # [N] |estimate| in free-space motion (the contact threshold of notebook 04)

TOOL_FORCE = 20.0  # [N] notebook 10's push
TOOL_DURATION = 3.5  # [s] the feet touch after ~1.3 s
COP_OFFSET = 0.01  # [m]
TILT = 3.0  # [deg]
SETTLE = 0.5  # [s] after all four feet first touch, on a tilted table
CONTACTS_KEPT = 0.99  # [-] of the pressing time
FORCE_TOLERANCE = 0.05  # [-] of 20 N
COP_TOLERANCE = 0.002  # [m]
FOOT_RATIO_LIMIT = 1.2  # [-] largest over smallest foot force, tilted, settled
CONTACT_FORCE_TOLERANCE = 0.01  # [-] contact_forces vs mj_contactForce


class Row(NamedTuple):
    group: str  # "estimation" or "contact"
    name: str
    measured: float
    unit: str
    target: str
    passed: bool


def reference() -> dict:
    """The reference modules' names (puts ``solutions/`` on ``sys.path``)."""
    if str(SOLUTIONS) not in sys.path:
        sys.path.insert(0, str(SOLUTIONS))
    import force_controller
    import force_estimation
    import multi_contact

    return {**vars(force_controller), **vars(force_estimation), **vars(multi_contact)}


def _below(group, name, value, unit, limit, scale=1.0) -> Row:
    return Row(group, name, float(value) * scale, unit, f"< {limit * scale:g} {unit}", bool(value < limit))


# --- 09: estimation ------------------------------------------------------------------------------


def press_with_observer(ref: dict, variant: scene.SceneVariant = scene.NOMINAL, observer=None) -> dict:
    """The sensor-based ForceController presses 10 N; the observer (``observer(model, data)`` or the reference's)
    estimates alongside. Returns the estimate and the truth (contact force z) per step, the same instants."""
    model, data = scene.make_scene(variant)
    ids = scene.ids(model)
    controller = ref["ForceController"](model, data, ids["ee_body"], ids["force_sensor"])
    observer = (observer or ref["MomentumObserver"])(model, data, K_O)
    currents = motors.current_sensor(model)
    x_des, quat_des, F_des = tasks.step5_setpoint(model, data, PRESS_FORCE)
    estimate, truth = [], []
    for _ in range(int(round(PRESS_DURATION / DT))):
        truth.append(scene.tip_contact_force(model, data)[0][2])  # the state the controller and observer see
        observer.update(currents.read_torques(data), DT)
        estimate.append(observer.estimate_wrench(ids["ee_body"])[2])
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, DT)
        mujoco.mj_step(model, data)
    return {"estimate": np.array(estimate), "truth": np.array(truth), "model": model, "data": data}


def _steady(values: np.ndarray) -> np.ndarray:
    return values[-int(round(STEADY_WINDOW / DT)) :]


def force_step(ref: dict, observer=None, duration: float = 0.4, step_time: float = 0.1) -> dict:
    """The arm held at home by a joint PD; a 10 N downward push on the tip from ``step_time`` [s]; noise-free currents.

    Returns ``time``, the estimated tip force z and the true one (the tip applies +10 N upward on what pushes it)."""
    model, data = scene.make_scene()
    ee = model.body(scene.EE_BODY).id
    observer = (observer or ref["MomentumObserver"])(model, data, K_O)
    currents = motors.current_sensor(model, motors.MotorModel(torque_noise=0.0, current_resolution=0.0))
    q_hold = data.qpos.copy()
    times, estimate, truth = [], [], []
    for _ in range(int(round(duration / DT))):
        pushed = data.time >= step_time
        scene.apply_tip_wrench(model, data, [0.0, 0.0, -STEP_FORCE if pushed else 0.0])
        observer.update(currents.read_torques(data), DT)
        times.append(data.time)
        estimate.append(observer.estimate_wrench(ee)[2])
        truth.append(STEP_FORCE if pushed else 0.0)
        data.ctrl[:] = data.qfrc_bias + 300.0 * (q_hold - data.qpos) - 20.0 * data.qvel
        mujoco.mj_step(model, data)
    return {"time": np.array(times), "estimate": np.array(estimate), "truth": np.array(truth), "step_time": step_time}


def free_motion(ref: dict, observer=None, duration: float = 2.0) -> dict:
    """Joints 1, 2, 4, 6 swing by ±0.3 rad at 0.5 Hz under a joint PD, nothing touching: the true external force is 0.

    Returns the estimated tip force (norm) per step and the tip's largest speed [m/s]."""
    model, data = scene.make_scene()
    ee = model.body(scene.EE_BODY).id
    observer = (observer or ref["MomentumObserver"])(model, data, K_O)
    currents = motors.current_sensor(model)
    q_home = data.qpos.copy()
    swing = np.array([0.3, 0.3, 0.0, 0.3, 0.0, 0.3, 0.0])  # [rad]
    omega = 2 * np.pi * 0.5  # [rad/s]
    estimate, speed = [], []
    jac = np.zeros((3, model.nv))
    for _ in range(int(round(duration / DT))):
        observer.update(currents.read_torques(data), DT)
        estimate.append(np.linalg.norm(observer.estimate_wrench(ee)[:3]))
        mujoco.mj_jacBody(model, data, jac, None, ee)
        speed.append(np.linalg.norm(jac @ data.qvel))
        q_ref = q_home + swing * np.sin(omega * data.time)
        qd_ref = swing * omega * np.cos(omega * data.time)
        data.ctrl[:] = np.clip(
            data.qfrc_bias + 400.0 * (q_ref - data.qpos) + 40.0 * (qd_ref - data.qvel), *model.actuator_ctrlrange.T
        )
        mujoco.mj_step(model, data)
    return {"estimate": np.array(estimate), "speed": np.array(speed)}


def sensorless_press(ref: dict, variant: scene.SceneVariant = scene.NOMINAL) -> dict:
    model, data = scene.make_scene(variant)
    ids = scene.ids(model)
    controller = ref["SensorlessForceController"](model, data, ids["ee_body"], ids["force_sensor"], K_O=K_O)
    x_des, quat_des, F_des = tasks.step5_setpoint(model, data, PRESS_FORCE)
    return ref["run_sensorless_force_control"](controller, x_des, quat_des, F_des, duration=PRESS_DURATION, dt=DT)


def friction_bound(variant: scene.SceneVariant) -> float:
    """[N] the largest z-force error dry friction can cause at the press posture: sum_j |pinv(Jᵀ)[z, j]| f_loss."""
    model, data = scene.make_scene(variant)
    x_des, _, _ = tasks.step5_setpoint(model, data)
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacBody(model, data, jac[:3], jac[3:], model.body(scene.EE_BODY).id)
    return float(np.abs(np.linalg.pinv(jac.T)[2]) @ model.dof_frictionloss)


def estimation_rows(ref: dict) -> list[Row]:
    g = "estimation"
    press = press_with_observer(ref)
    error = _steady(press["estimate"]) - _steady(press["truth"])
    step = force_step(ref)
    tau = contact_metrics.first_order_time_constant(step["time"], step["estimate"], step["step_time"])
    tau_63 = _time_to_fraction(step, 1.0 - np.exp(-1.0))
    free = free_motion(ref)
    moving = slice(int(round(0.1 / DT)), None)
    sensorless = sensorless_press(ref)
    regulation_error = abs(-_steady(sensorless["force_z"]).mean() - PRESS_FORCE)
    rows = [
        _below(g, "static estimate vs contact force at 10 N (mean, last 1 s)", abs(error.mean()), "N",
               STATIC_TOLERANCE),
        Row(g, "force step: time constant (10-90 % fit)", tau * 1e3, "ms",
            f"{1e3 / K_O:g} ms ± {TIME_CONSTANT_TOLERANCE:.0%}", bool(abs(tau * K_O - 1.0) <= TIME_CONSTANT_TOLERANCE)),
        Row(g, "force step: time to 63 % (includes the one-step delay)", tau_63 * 1e3, "ms",
            f"{1e3 / K_O:g} ms ± {TIME_CONSTANT_TOLERANCE:.0%}",
            bool(abs(tau_63 * K_O - 1.0) <= TIME_CONSTANT_TOLERANCE)),
        _below(g, "estimate noise (std, 0.05 N·m current noise per joint)", error.std(), "N", NOISE_LIMIT),
        _below(g, f"free-space swing (tip up to {free['speed'].max():.2f} m/s): largest |estimate|",
               free["estimate"][moving].max(), "N", FREE_MOTION_LIMIT),
        _below(g, "sensorless regulation to 10 N: steady error (last 1 s)", regulation_error, "N",
               REGULATION_TOLERANCE),
    ]  # fmt: skip
    friction = scene.SceneVariant(joint_frictionloss=JOINT_FRICTION)
    bound = friction_bound(friction)
    press_f = press_with_observer(ref, friction)
    bias = abs((_steady(press_f["estimate"]) - _steady(press_f["truth"])).mean())
    sensorless_f = sensorless_press(ref, friction)
    regulation_bias = abs(-_steady(sensorless_f["force_z"]).mean() - PRESS_FORCE)
    within = f"> {abs(error.mean()):.3f} N (no friction), <= {bound:.2f} N (bound)"
    rows += [
        Row(g, f"{JOINT_FRICTION:g} N·m joint friction: estimate bias at 10 N", bias, "N", within,
            bool(abs(error.mean()) < bias <= bound)),
        Row(g, f"{JOINT_FRICTION:g} N·m joint friction: sensorless steady error", regulation_bias, "N", within,
            bool(abs(error.mean()) < regulation_bias <= bound)),
    ]  # fmt: skip
    return rows


def _time_to_fraction(step: dict, fraction: float) -> float:
    """[s] from the step to the first sample at or above ``fraction`` of the estimate's final value."""
    final = step["estimate"][-len(step["estimate"]) // 10 :].mean()
    after = step["time"] >= step["step_time"]
    hits = np.flatnonzero(after & (step["estimate"] >= fraction * final))
    return float(step["time"][hits[0]] - step["step_time"]) if hits.size else float("inf")


# --- 10: multi-point contact ---------------------------------------------------------------------


def flat_tool_press(ref: dict, variant: scene.SceneVariant, cop_des=None, controller_class=None) -> dict:
    """The flat tool presses 20 N below home for TOOL_DURATION; ground truth per step from MuJoCo's contacts."""
    model, data = scene.make_scene(variant)
    ids = scene.ids(model)
    controller = (controller_class or ref["MultiContactController"])(model, data, ids["ee_body"], ids["force_sensor"])
    x_home, quat_home = tasks.home_pose(model, data)
    x_des = np.array([x_home[0], x_home[1], scene.surface_z_at(model, data, x_home[:2]) + scene.tip_radius(model)])
    F_des = np.array([0.0, 0.0, -TOOL_FORCE, 0.0, 0.0, 0.0])
    feet, cop, contact_error = [], [], []
    for _ in range(int(round(TOOL_DURATION / DT))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_home, F_des, cop_des, DT)
        mujoco.mj_step(model, data)
        forces, points, _ = scene.tool_contacts(model, data)
        feet.append(-scene.foot_forces(model, data)[:, 2])
        cop.append(contact_metrics.center_of_pressure_truth(forces, points, data.xpos[ids["ee_body"]]))
        if len(forces):
            mine = ref["contact_forces"](model, data)
            contact_error.append(np.abs(mine - forces).max() / np.abs(forces).max())
    feet = np.array(feet)
    return {"feet": feet, "cop": np.array(cop), "n": (feet > contact_metrics.FOOT_FORCE_MIN).sum(axis=1),
            "contact_error": np.array(contact_error)}  # fmt: skip


def _pressing(run: dict) -> slice:
    touched = np.flatnonzero(run["n"] > 0)
    return slice(int(touched[0]) if touched.size else len(run["n"]), None)


def _settled(run: dict) -> slice:
    all_four = np.flatnonzero(run["n"] == 4)
    start = int(all_four[0]) + int(round(SETTLE / DT)) if all_four.size else len(run["n"])
    return slice(start, None)


def contact_rows(ref: dict) -> list[Row]:
    g = "contact"
    level = scene.SceneVariant(asset=scene.FLAT_TOOL_ASSET)
    tilted = scene.SceneVariant(asset=scene.FLAT_TOOL_ASSET, table_tilt=(0.0, TILT))
    along_x, along_y = np.array([COP_OFFSET, 0.0]), np.array([0.0, COP_OFFSET])  # [m]
    runs = {
        "level, CoP at the centre": (flat_tool_press(ref, level), np.zeros(2), _pressing),
        "level, CoP 1 cm along +x": (flat_tool_press(ref, level, along_x), along_x, _pressing),
        "level, CoP 1 cm along +y": (flat_tool_press(ref, level, along_y), along_y, _pressing),
        f"table tilted {TILT:g}° about y": (flat_tool_press(ref, tilted), np.zeros(2), _settled),
        f"table tilted {TILT:g}° about x, moved 3 cm": (flat_tool_press(
            ref, scene.SceneVariant(asset=scene.FLAT_TOOL_ASSET, table_tilt=(TILT, 0.0), table_shift=(0.03, 0.03))
        ), np.zeros(2), _settled),
    }  # fmt: skip
    rows, worst_contact_error = [], 0.0
    steady = slice(-int(round(STEADY_WINDOW / DT)), None)
    for label, (run, cop_target, window) in runs.items():
        kept = float((run["n"][window(run)] == 4).mean())
        when = "of the pressing time" if window is _pressing else f"from {SETTLE:g} s after four feet first touch"
        total = run["feet"][steady].sum(axis=1).mean()
        cop_error = np.linalg.norm(run["cop"][steady].mean(axis=0) - cop_target)
        rows += [
            Row(g, f"{label}: all four feet touching, {when}", kept * 100, "%", f">= {CONTACTS_KEPT:.0%}",
                kept >= CONTACTS_KEPT),
            Row(g, f"{label}: total normal force (last 1 s)", total, "N", f"20 N ± {FORCE_TOLERANCE:.0%}",
                bool(abs(total - TOOL_FORCE) <= FORCE_TOLERANCE * TOOL_FORCE)),
            _below(g, f"{label}: CoP error from its target (last 1 s)", cop_error, "mm", COP_TOLERANCE, 1e3),
        ]  # fmt: skip
        if window is _settled:
            ratio = contact_metrics.foot_force_ratio(run["feet"][steady].mean(axis=0))
            rows.append(_below(g, f"{label}: largest / smallest foot force", ratio, "", FOOT_RATIO_LIMIT))
        worst_contact_error = max(worst_contact_error, float(run["contact_error"].max()))
    rows.append(
        _below(g, "contact_forces vs mj_contactForce, worst step of every run", worst_contact_error, "%",
               CONTACT_FORCE_TOLERANCE, 100.0)
    )  # fmt: skip
    return rows


GROUPS = {
    "estimation": "09 · Sensorless force estimation (core scene, K_O = 50 1/s)",
    "contact": "10 · Multi-point contact (arm-flat-tool.xml, 20 N)",
}


def figures(ref: dict | None = None, timings: dict | None = None) -> list[Row]:
    ref = ref if ref is not None else reference()
    rows = []
    for group, make in (("estimation", estimation_rows), ("contact", contact_rows)):
        started = time.perf_counter()
        rows += make(ref)
        if timings is not None:
            timings[group] = time.perf_counter() - started
    return rows


def main() -> int:
    print(f"ForceLab extensions II: the reference against MuJoCo's ground truth (MuJoCo {mujoco.__version__})")
    timings: dict[str, float] = {}
    rows = figures(timings=timings)
    width = max(len(row.name) for row in rows)
    for group, title in GROUPS.items():
        print(f"\n{title}  ({timings[group]:.1f} s)")
        for row in (r for r in rows if r.group == group):
            value = f"{row.measured:.3f} {row.unit}".strip() if row.unit != "%" else f"{row.measured:.1f} %"
            print(f"  {row.name:<{width}}  {value:>12}  {row.target:<42} {'pass' if row.passed else 'FAIL'}")
    failed = [row for row in rows if not row.passed]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} figures meet their target")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
