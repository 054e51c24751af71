"""Impedance controller (25 points): pose and velocity errors, then the closed-loop behaviour.

Values are compared with the grader's own ground truth (pose error: desired
minus current position and the world-axes rotation vector; velocity error:
xdot_des - J qdot with the grader's Jacobian). Closed-loop checks replay the
student's torques in the grader's simulation and measure the tip there.

Why the thresholds are where they are (the reference's figures from
``benchmarks/reference.py`` and the bank in brackets):
* every closed-loop run but the first hold starts 0.15 rad from home on every
  joint (``DISTURBED_START``), as a controller rarely starts on its set-point:
  large errors are where sign bugs diverge and where unclipped torques break
  the torque-limit safety rule (a 12 N·m wrist is asked for 15 N·m or more);
* stiffness within 10 % of commanded [< 0.5 %]: room for a controller not
  settled to the micrometre after 3 s, not for a wrong frame or a missing term
  (those are off by 100 % or unstable);
* holds: 0.5 mm / 2 mrad from exact home [0], 2 mm / 10 mrad 2 s after the
  disturbed start [0.1 mm / 0.2 mrad]; a hold from exact equilibrium alone would
  miss sign bugs;
* the elbow's self-motion (the nullspace component of q - q_home) within
  0.05 rad of home at the end of every closed-loop run [< 0.001 rad]: the
  posture term must pull towards q_null = the home posture (q_null = zeros
  leaves it 0.16 rad away); a non-isotropic K_null is still fine, since
  the tip is back at home;
* damping: overshoot of a 1 cm step below 15 % with D = 150 N·s/m [~0 %],
  and at least 15 points more with D = 30 [~60 %];
* gravity compensation: < 3 mm sag with K = 200 N/m and a 1 kg probe [0.02 mm]
  (without it the arm's own weight pulls it down by tens of centimetres);
* Step 4 steady force within 20 % of K x commanded penetration [2 %].
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from forcelab import experiments, metrics, scene
from grader.checks.jacobian import configurations
from grader.runner import (
    PRESSED_FRACTION,
    Outcome,
    StudentError,
    check,
    fmt,
    history_problem,
    torque_limit_outcome,
)

CHECKS: list = []
POSTURE_LIMIT = 0.05  # [rad] nullspace component of (q - q_home) allowed at the end of a run
STIFFNESS_TOLERANCE = 0.10  # relative
HOLD_HOME_POSITION_LIMIT = 0.5e-3  # [m] tip drift allowed holding home from home for 2 s
HOLD_HOME_ORIENTATION_LIMIT = 2e-3  # [rad]
HOLD_PERTURBED_POSITION_LIMIT = 2e-3  # [m] tip error left 2 s after the disturbed start
HOLD_PERTURBED_ORIENTATION_LIMIT = 10e-3  # [rad]
OVERSHOOT_LIMIT = 0.15  # [-] of the 1 cm step, with the high damping
OVERSHOOT_MARGIN = 0.15  # [-] the low damping overshoots at least this much more (less damping rings more)
GRAVITY_SAG_LIMIT = 3e-3  # [m] the tip's sag holding home with soft gains and a 1 kg probe
NULLSPACE_TIP_EXCURSION_LIMIT = 3e-3  # [m] the tip's largest excursion while the posture returns
STEP4_FORCE_TOLERANCE = 0.2  # [-] steady press force against K x commanded penetration
QUERY_TOLERANCE = 1e-6


def _rotate_world(quat, axis, angle) -> np.ndarray:
    """``quat`` rotated by ``angle`` [rad] about the world ``axis``."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    turn = np.zeros(4)
    mujoco.mju_axisAngle2Quat(turn, axis, angle)
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, turn, np.asarray(quat, float))
    return out


def _tip_state(qpos):
    model = scene.load_model()
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    ee = model.body(scene.EE_BODY).id
    return model, data, data.xpos[ee].copy(), data.xquat[ee].copy()


def _query(ctx, items) -> list:
    ctx.require("ImpedanceController")
    return ctx.query({"op": "impedance_query", "items": items})


def _values(results, what, shape=(6,)) -> list:
    values = []
    for result in results:
        if "error" in result:
            raise StudentError(f"{what} raised: {result['error'].splitlines()[-1]}")
        if result["value"].shape != shape:
            raise StudentError(f"{what} returned shape {result['value'].shape}, expected {shape}")
        values.append(result["value"])
    return values


@check("pose error: position", 1.0, CHECKS)
def pose_error_position(ctx) -> Outcome:
    """x_des - x at the tip centre (world) to 1e-6 m. Valid: the end_effector origin from ``data.xpos`` (or
    computed from the model), any array type. Rejected: current minus desired, another point."""
    offsets = np.array([[0.01, 0.0, 0.0], [0.0, -0.02, 0.03], [-0.015, 0.01, -0.005]])  # [m]
    items, truths = [], []
    for q, offset in zip(configurations(3), offsets):
        _, _, x, quat = _tip_state(q)
        items.append({"qpos": q, "method": "compute_pose_error", "args": [x + offset, quat]})
        truths.append(offset)
    values = _values(_query(ctx, items), "compute_pose_error")
    errors = [np.abs(v[:3] - t).max() for v, t in zip(values, truths)]
    passed = sum(e < QUERY_TOLERANCE for e in errors)
    worst = int(np.argmax(errors))
    return Outcome(
        passed / len(items),
        f"position part (x_des - x): {passed} of {len(items)} right; e.g. desired {fmt(offsets[worst][0] * 1e3, 'mm')}"
        f", {fmt(offsets[worst][1] * 1e3, 'mm')}, {fmt(offsets[worst][2] * 1e3, 'mm')} from the tip gave "
        f"{np.round(values[worst][:3] * 1e3, 3).tolist()} mm",
    )


def _orientation_cases():
    cases = []
    for q in configurations(2):
        _, _, x, quat = _tip_state(q)
        for axis, angle, flip, label in (
            ((0, 0, 1), 0.05, False, "0.05 rad about world z"),
            ((1, 1, 0), 1.2, False, "1.2 rad about a tilted world axis"),
            ((0, 1, 0), 0.3, True, "0.3 rad about world y, desired quaternion given with w < 0"),
            ((1, -2, 1), 2.5, False, "2.5 rad (the short way round)"),
        ):
            quat_des = _rotate_world(quat, axis, angle)
            truth = metrics.rotation_vector(quat, quat_des)
            cases.append((q, x, quat_des * (-1.0 if flip else 1.0), truth, label))
    return cases


def _vector(values, digits: int = 4) -> str:
    """A vector with enough digits to see a difference: (+0.04998, -0.0001, ...)."""
    return "(" + ", ".join(f"{v + 0.0:+.{digits}g}" for v in np.asarray(values, dtype=float)) + ")"


ORIENTATION_DIRECTION_TOLERANCE = 2.0  # [deg] between the returned vector and the rotation axis
ORIENTATION_MAGNITUDE_SLACK = 1e-3  # relative, on both ends of the allowed magnitude range


def orientation_error_ok(got, truth) -> tuple[bool, str]:
    """Whether ``got`` (3,) is a valid orientation error for the rotation vector ``truth`` (3,), and why not.

    The family of valid answers (every form the lab text and the notebooks allow, and the
    textbooks' ones): a vector along the rotation axis, in world axes, pointing the short
    way round, whose magnitude is an increasing-at-zero function of the angle between
    sin(angle) and the angle itself: the rotation vector (angle), the quaternion's
    small-angle form 2 vec(q_err) with w >= 0 (2 sin(angle/2)), the rotation-matrix form
    1/2 sum n_i x n_d,i (Siciliano et al., sin(angle)). All agree to first order and give
    the commanded rotational stiffness for small errors. Rejected: another direction (body
    axes, the wrong sign, the long way round), vec(q_err) alone (half the stiffness).
    """
    angle = float(np.linalg.norm(truth))
    size = float(np.linalg.norm(got))
    cosine = float(got @ truth) / max(size * angle, 1e-12)
    low, high = math.sin(angle) if angle <= math.pi / 2 else 0.0, angle
    low, high = low * (1 - ORIENTATION_MAGNITUDE_SLACK), high * (1 + ORIENTATION_MAGNITUDE_SLACK)
    if angle > math.pi / 2:  # sin(angle) falls again: any positive magnitude up to the angle, and above sin
        low = min(math.sin(angle), 2 * math.sin(angle / 2)) * (1 - ORIENTATION_MAGNITUDE_SLACK)
    direction_ok = size > 0 and cosine > math.cos(math.radians(ORIENTATION_DIRECTION_TOLERANCE))
    size_ok = low <= size <= high
    if direction_ok and size_ok:
        return True, ""
    if not direction_ok:
        off = math.degrees(math.acos(max(-1.0, min(1.0, cosine)))) if size > 0 else float("nan")
        why = (
            f"it points {fmt(off, '°')} away from the rotation axis "
            f"(< {ORIENTATION_DIRECTION_TOLERANCE:g}° allowed: world axes, desired times conj(current), short way)"
        )
    else:
        why = (
            f"its size {size:.5g} rad is outside [{low:.5g}, {high:.5g}] rad "
            "(from sin(angle) to the angle: rotation vector, 2 vec(q_err), or the rotation-matrix form)"
        )
    return False, f"expected a vector along {_vector(truth)} rad, got {_vector(got)}: {why}"


@check("pose error: orientation (sign, frame, double cover)", 3.0, CHECKS)
def pose_error_orientation(ctx) -> Outcome:
    """Eight rotations at two postures; any form in :func:`orientation_error_ok`'s family scores."""
    cases = _orientation_cases()
    items = [{"qpos": q, "method": "compute_pose_error", "args": [x, quat_des]} for q, x, quat_des, _, _ in cases]
    values = _values(_query(ctx, items), "compute_pose_error")
    passed, first_failure = 0, ""
    for value, (_, _, _, truth, label) in zip(values, cases):
        ok, why = orientation_error_ok(value[3:], truth)
        passed += ok
        if not ok and not first_failure:
            first_failure = f"; for {label}: {why}"
    return Outcome(passed / len(cases), f"orientation part: {passed} of {len(cases)} rotations right" + first_failure)


@check("velocity error", 1.0, CHECKS)
def velocity_error(ctx) -> Outcome:
    """xdot_des - J qdot to 1e-6. Valid: any Jacobian of the tip centre (mj_jacBody, mj_jac, a student's own),
    computed here or passed in. Rejected: J qdot - xdot_des, body-axes twists."""
    rng = np.random.default_rng(11)
    items, truths = [], []
    for q in configurations(3):
        model, data, _, _ = _tip_state(q)
        qvel = rng.uniform(-0.5, 0.5, model.nv)
        xdot_des = rng.uniform(-0.1, 0.1, 6)
        jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, jac_pos, jac_rot, model.body(scene.EE_BODY).id)
        truths.append(xdot_des - np.vstack([jac_pos, jac_rot]) @ qvel)
        items.append({"qpos": q, "qvel": qvel, "method": "compute_velocity_error", "args": [xdot_des]})
    values = _values(_query(ctx, items), "compute_velocity_error")
    errors = [np.abs(v - t).max() for v, t in zip(values, truths)]
    passed = sum(e < QUERY_TOLERANCE for e in errors)
    return Outcome(
        passed / len(items),
        f"xdot_des - J qdot: {passed} of {len(items)} states right (largest error {fmt(max(errors), 'm/s or rad/s')})",
    )


DISTURBED_START = (0.15,) * 7  # [rad] every closed-loop run starts this far from home, on every joint


def _closed_loop(ctx, experiment, keep=None):
    """Run ``experiment``; a run stopped (safety rule), raised or cut short fails the check."""
    ctx.require("ImpedanceController")
    run = ctx.run(experiment, keep)
    if run.failure():
        raise StudentError(run.failure())
    return run, (f" ({run.problem()})" if run.problem() else "")


def _posture_ok(figures) -> tuple[bool, str]:
    """The elbow's self-motion must end at home: the posture term pulls towards q_null = the home posture."""
    error = figures.get("nullspace_posture_error", 0.0)
    ok = math.isfinite(error) and error < POSTURE_LIMIT
    why = (
        f"; the elbow's self-motion ended {fmt(error, 'rad')} from the home posture (< {POSTURE_LIMIT} rad "
        "allowed: is q_null the home keyframe?)"
    )
    return ok, "" if ok else why


@check("hold at home", 0.5, CHECKS)
def hold_home(ctx) -> Outcome:
    """Holding home from home. Valid: any gains and posture terms that keep the tip within 0.5 mm / 2 mrad."""
    run, problem = _closed_loop(ctx, experiments.Hold())
    f = run.figures
    ok = f["position_drift"] < HOLD_HOME_POSITION_LIMIT and f["orientation_drift"] < HOLD_HOME_ORIENTATION_LIMIT
    posture, why = _posture_ok(f)
    return Outcome(
        float(ok and posture),
        f"after 2 s at home: drift {fmt(f['position_drift'] * 1e3, 'mm')} "
        f"(< {HOLD_HOME_POSITION_LIMIT * 1e3:g} mm) and {fmt(f['orientation_drift'] * 1e3, 'mrad')} "
        f"(< {HOLD_HOME_ORIENTATION_LIMIT * 1e3:g} mrad){why}{problem}",
    )


@check("hold from a perturbed start", 2.0, CHECKS)
def hold_perturbed(ctx) -> Outcome:
    """From 0.15 rad off on every joint. Valid: any impedance law with the right signs, either nullspace
    projector (pinv or dynamically consistent), clipping in the controller or none (saturated by the motors)."""
    run, problem = _closed_loop(ctx, experiments.Hold(start_offset=DISTURBED_START), keep="hold_perturbed")
    f = run.figures
    ok = (
        f["position_drift"] < HOLD_PERTURBED_POSITION_LIMIT
        and f["orientation_drift"] < HOLD_PERTURBED_ORIENTATION_LIMIT
    )
    posture, why = _posture_ok(f)
    return Outcome(
        float(ok and posture),
        f"2 s after a {DISTURBED_START[0]} rad perturbation of every joint: tip "
        f"{fmt(f['position_drift'] * 1e3, 'mm')} (< {HOLD_PERTURBED_POSITION_LIMIT * 1e3:g} mm) and "
        f"{fmt(f['orientation_drift'] * 1e3, 'mrad')} (< {HOLD_PERTURBED_ORIENTATION_LIMIT * 1e3:g} mrad) "
        f"from home{why}{problem}",
    )


def _gains(K_pos, K_ori=50.0, D_ori=10.0):
    return (K_pos, K_ori, 2.0 * math.sqrt(K_pos * 6.0), D_ori)  # about critically damped for ~6 kg


STIFFNESS_CASES = (
    (300.0, 0, None, "x"),
    (800.0, 1, None, "y"),
    (2000.0, 2, None, "z"),
    (500.0, 0, {"probe_mass": 0.8, "table_top_z": 0.42}, "x, heavier probe"),
)


def _stiffness_outcome(runs_and_cases, unit, load_unit) -> Outcome:
    passed, lines = 0, []
    for run, (K, axis_label), problem in runs_and_cases:
        f = run.figures
        measured = f["stiffness"]
        ok = (
            math.isfinite(measured)
            and abs(measured / K - 1) <= STIFFNESS_TOLERANCE
            and f["final_speed"] < 2e-3
            and f["off_axis"] <= 0.2 * abs(f["deflection"]) + 1e-4
        )
        posture, why = _posture_ok(f)
        ok = ok and posture
        passed += ok
        line = (
            f"along {axis_label}: measured {fmt(measured, unit)}, commanded {fmt(K, unit)}, "
            f"±{STIFFNESS_TOLERANCE:.0%} allowed{why}{problem}"
        )
        if not ok and f["final_speed"] >= 2e-3:
            line += " (the tip was still moving at the end)"
        lines.append(line)
    return Outcome(passed / len(lines), f"static stiffness under a {load_unit} load: " + "; ".join(lines))


@check("static stiffness (translation)", 4.0, CHECKS)
def stiffness_translation(ctx) -> Outcome:
    """Measured stiffness within 10 % of commanded. Valid: any law whose static tip wrench is K e
    (gravity exactly compensated; a posture term that is projected into the nullspace, any K_null)."""
    results = []
    for K, axis, variant, label in STIFFNESS_CASES:
        run, problem = _closed_loop(
            ctx,
            experiments.StaticPush(
                axis=axis, load=5.0, gains=_gains(K), variant=variant, duration=3.0, start_offset=DISTURBED_START
            ),
            keep=f"stiffness_{label}",
        )
        results.append((run, (K, label), problem))
    return _stiffness_outcome(results, "N/m", "5 N")


@check("static stiffness (rotation)", 2.0, CHECKS)
def stiffness_rotation(ctx) -> Outcome:
    """Rotational stiffness within 10 %. Valid: every orientation-error form of :func:`orientation_error_ok`
    (they agree to first order at the 0.5 N·m deflections measured here)."""
    results = []
    for K_ori, axis, label in ((30.0, 3, "x"), (80.0, 5, "z")):
        gains = (1000.0, K_ori, 2.0 * math.sqrt(1000.0 * 6.0), 10.0)
        run, problem = _closed_loop(
            ctx, experiments.StaticPush(axis=axis, load=0.5, gains=gains, duration=3.0, start_offset=DISTURBED_START)
        )
        results.append((run, (K_ori, label), problem))
    return _stiffness_outcome(results, "N·m/rad", "0.5 N·m")


@check("damping", 2.0, CHECKS)
def damping(ctx) -> Outcome:
    """D acts on the tip's velocity error. Valid: D (xdot_des - J qdot), with any velocity source (J qdot, or
    the compute_velocity_error method). Rejected: no damping, positive velocity feedback."""

    def step(gains):
        return experiments.StepResponse(gains=gains, step_time=1.5, start_offset=DISTURBED_START)

    high, problem_high = _closed_loop(ctx, step((500.0, 50.0, 150.0, 10.0)))
    low, problem_low = _closed_loop(ctx, step((500.0, 50.0, 30.0, 10.0)))
    h, l = high.figures, low.figures
    posture_high, why = _posture_ok(h)
    posture_low, why_low = _posture_ok(l)
    ok_high = h["overshoot"] < OVERSHOOT_LIMIT and h["final_error"] < 1e-3 and posture_high
    ok_low = l["overshoot"] > h["overshoot"] + OVERSHOOT_MARGIN and l["final_error"] < 2e-3 and posture_low
    why = why or why_low
    return Outcome(
        0.5 * ok_high + 0.5 * ok_low,
        f"1 cm step: overshoot {fmt(h['overshoot'] * 100, '%')} with D = 150 N·s/m "
        f"(< {OVERSHOOT_LIMIT * 100:g} % expected) and {fmt(l['overshoot'] * 100, '%')} with D = 30 N·s/m "
        f"(at least {OVERSHOOT_MARGIN * 100:g} points more expected: less damping must ring more)"
        f"{why}{problem_high or problem_low}",
    )


@check("gravity compensation", 2.0, CHECKS)
def gravity(ctx) -> Outcome:
    """Gravity compensated (qfrc_bias, once). Valid: qfrc_bias or an equivalent computed from the model."""
    run, problem = _closed_loop(
        ctx,
        experiments.Hold(
            gains=(200.0, 100.0, 70.0, 10.0), variant={"probe_mass": 1.0}, start_offset=DISTURBED_START, duration=3.0
        ),
    )
    f = run.figures
    posture, why = _posture_ok(f)
    ok = f["position_drift"] < GRAVITY_SAG_LIMIT and posture
    return Outcome(
        float(ok),
        f"holding home with soft gains (K = 200 N/m) and a 1.0 kg probe: the tip sagged "
        f"{fmt(f['position_drift'] * 1e3, 'mm')} (< {GRAVITY_SAG_LIMIT * 1e3:g} mm: the arm's weight must be "
        f"compensated, not resisted by the spring){why}{problem}",
    )


@check("nullspace posture", 3.0, CHECKS)
def nullspace(ctx) -> Outcome:
    """The posture returns to q_null = home and the tip stays. Valid: N = I - pinv(J) J or the dynamically
    consistent N^T, any positive K_null / D_null. Rejected: q_null = 0, a posture term that moves the tip."""
    run, problem = _closed_loop(ctx, experiments.NullspacePosture(offset=0.2))
    f = run.figures
    restored = f["posture_error_end"] < 0.5 * f["posture_error_start"] and f["nullspace_posture_error"] < POSTURE_LIMIT
    still = f["tip_excursion"] < NULLSPACE_TIP_EXCURSION_LIMIT and f["tip_error_end"] < 2e-3
    return Outcome(
        restored * (0.5 + 0.5 * still),  # moving the tip still earns half; leaving the posture earns nothing
        f"elbow moved {fmt(f['posture_error_start'], 'rad')} in the nullspace: after 3 s the posture is "
        f"{fmt(f['posture_error_end'], 'rad')} from home (less than half the start expected) and the tip "
        f"moved at most {fmt(f['tip_excursion'] * 1e3, 'mm')} (< {NULLSPACE_TIP_EXCURSION_LIMIT * 1e3:g} mm){problem}",
    )


STEP4_SOFT = (200.0, 20.0, 40.0, 4.0)
STEP4_STIFF = (2000.0, 200.0, 100.0, 10.0)


@check("compliant vs stiff contact (Step 4)", 1.5, CHECKS)
def step4(ctx) -> Outcome:
    """Step 4 through ``run_impedance_control``. Valid: any loop that holds each waypoint for its duration with
    one mj_step per step, extra keyword arguments with defaults, clipping in the loop or in the controller."""
    ctx.require("ImpedanceController", "run_impedance_control")
    soft, problem_soft = _closed_loop(ctx, experiments.Step4Contact(gains=STEP4_SOFT), keep="step4_soft")
    stiff, problem_stiff = _closed_loop(ctx, experiments.Step4Contact(gains=STEP4_STIFF), keep="step4_stiff")
    s, k = soft.figures, stiff.figures
    steady_ok = all(
        abs(f["steady_force"] - f["expected_steady_force"]) <= STEP4_FORCE_TOLERANCE * f["expected_steady_force"]
        for f in (s, k)
    )
    order_ok = s["peak_force"] < k["peak_force"] and s["steady_force"] < k["steady_force"]
    history = history_problem(soft, "run_impedance_control", ("time", "x", "x_des", "force", "torque"))
    history_ok, history_why = not history, f"; {history}" if history else ""
    score = 0.5 * steady_ok + 0.25 * order_ok + 0.25 * history_ok
    return Outcome(
        score,
        f"steady press force {fmt(s['steady_force'], 'N')} (K x penetration = "
        f"{fmt(s['expected_steady_force'], 'N')}) soft, {fmt(k['steady_force'], 'N')} "
        f"({fmt(k['expected_steady_force'], 'N')}) stiff, ±{STEP4_FORCE_TOLERANCE * 100:g} % allowed; peak "
        f"{fmt(s['peak_force'], 'N')} soft vs {fmt(k['peak_force'], 'N')} stiff (compliant must be lower){history_why}"
        f"{problem_soft or problem_stiff}",
    )


@check("torques within actuator limits", 3.0, CHECKS)
def torque_limits(ctx) -> Outcome:
    """Every command your ``run_impedance_control`` wrote in the stiff Step 4 run stays within ctrlrange.

    Valid: clipping anywhere before the command reaches ``data.ctrl`` (inside
    ``compute_torques`` as the notebook does, or in the run loop as the lab text
    does), per joint to ``model.actuator_ctrlrange``. Only the run function's own
    loop is judged: the other checks call ``compute_torques`` from the lab's loop,
    where an out-of-range command is applied saturated and costs nothing.
    """
    ctx.require("ImpedanceController", "run_impedance_control")
    stiff, _ = _closed_loop(ctx, experiments.Step4Contact(gains=STEP4_STIFF))
    f = stiff.figures
    not_pressing = (
        ""
        if f["steady_force"] >= PRESSED_FRACTION * f["expected_steady_force"]
        else f"the tip did not press on the table ({fmt(f['steady_force'], 'N')}, less than "
        f"{PRESSED_FRACTION:g} x the K x penetration = {fmt(f['expected_steady_force'], 'N')})"
    )
    return torque_limit_outcome(stiff, "the stiff Step 4 run (your run_impedance_control)", not_pressing)


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)]: the student's Step 4 contact force, compliant against stiff (the runs kept)."""
    if not {"step4_soft", "step4_stiff"} <= set(runs):
        return []
    import matplotlib.pyplot as plt

    from forcelab import plots

    figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
    plots.compare_runs(
        {"K = 200 N/m": runs["step4_soft"].trace, "K = 2000 N/m": runs["step4_stiff"].trace},
        ax=ax,
        title="Step 4: your contact force, compliant vs stiff",
    )
    return [("Step 4 contact force", figure)]
