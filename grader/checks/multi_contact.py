"""Multi-point contact (extension 10, 25 points): a flat tool on four feet, pressed on a table that is not level.

Ground truth comes from the grader's replay on ``arm-flat-tool.xml``: each
foot's contact force (``mj_contactForce``, rotated to world, sign per
contact) and point, their total and the true centre of pressure; never the
student's sensor reading.

The family of valid answers: contact forces in any contact order and with or
without zero-force contacts (each is matched to the true contact nearest its
point); the CoP from the sensor's wrench by any correct solution of
p x f = t on the contact plane; and any controller that regulates the total
normal force and puts the CoP where asked, whether it regulates the torque
about the tool centre, the CoP itself, or lets a low rotational stiffness
settle the tool flat and shifts the CoP with a torque offset, with its own
gains, approach and clipping.

Why the thresholds are where they are (the reference's figures in brackets;
benchmarks/extensions_estimation_contact.py):
* ``contact_forces`` within 1 % of MuJoCo's per contact and in sum [0 %]; left in
  the contact frame the normal force sits in x and the sum is off by ~100 %;
* contact points within 1 mm [0]; the CoP of given wrenches within 0.5 mm [0]:
  the torque's sign flipped puts it on the other side (off by twice its distance);
* the hidden tables are never quite level (the issue's variants tilt them by up to
  4°): pressing 20 N, from 0.5 s after four feet first touch, all four keep touching
  >= 99 % of the time [100 %], total normal force within 5 % of 20 N [0.0 %], CoP
  within 2 mm of its target at the centre (1° tilt) and 1 cm off it (1.5-2°)
  [< 0.01 mm];
* on a table tilted by up to 3.5° and moved (hidden): from 0.5 s after four feet
  first touch, all four kept >= 99 % [100 %], largest over smallest foot force
  below 1.25 [1.02], total within 5 % and CoP within 2 mm [< 0.01 mm]. Without
  rotational compliance the tool rocks on two feet (a ratio of infinity).
"""

from __future__ import annotations

import numpy as np

from forcelab import estimation_contact as ec
from grader.runner import Outcome, StudentError, check, fmt, history_problem

CHECKS: list = []
CONTACT_FORCE_TOLERANCE = 0.01  # [-] of the largest contact force
POINT_TOLERANCE = 1e-3  # [m]
COP_FUNCTION_TOLERANCE = 5e-4  # [m]
KEPT_MIN = 0.99  # [-]
FORCE_TOLERANCE = 0.05  # [-] of the press, ec.TOOL_FORCE
COP_TOLERANCE = 2e-3  # [m]
FOOT_RATIO_LIMIT = 1.25  # [-]
READINGS_TABLE = {"table_tilt": (2.0, 1.0)}  # [deg] tangential forces in every contact
# The CoP test cases, each a force [N] the tool applies at a known CoP (x, y) [m] on a plane at height z [m]
# from the tool centre, with a twist about z [N·m]: the wrench is built from them (t = p x f), so the answer
# is known by construction, with no CoP solver on the student's side.
COP_CASES = (
    ((0.0, 0.0, -20.0), (0.01, 0.0), -0.005, 0.0),  # 1 cm along +x
    ((0.0, 0.0, -20.0), (0.0, 0.005), -0.005, 0.0),  # 5 mm along +y
    ((1.0, -2.0, -15.0), (-0.006, -0.009), -0.005, 0.01),  # with friction and a twist
    ((0.5, 0.5, -10.0), (0.002, -0.005), 0.0, 0.0),  # plane through the reference point
)
COP_WRENCHES = tuple(tuple(map(float, ec.wrench_with_cop(f, cop, z, twist))) for f, cop, z, twist in COP_CASES)
COP_TARGETS = (  # [m] world x, y from the tool centre, on tables a little off level (hidden)
    ((0.01, 0.0), {"table_tilt": (1.5, 0.0)}),
    ((-0.007, 0.008), {"table_tilt": (0.0, -2.0), "table_shift": (-0.02, 0.01)}),
)
TILTED_TABLES = ({"table_tilt": (0.0, 3.5), "table_shift": (0.02, -0.03)}, {"table_tilt": (-3.0, 2.0)})
NEAR_LEVEL = {"table_tilt": (1.0, 0.0)}  # [deg]
HISTORY_KEYS = ("time", "force_z", "cop", "n_contacts", "foot_forces")
_LEVEL_PRESS = ec.FlatToolPress(use_run_function=True, variant=NEAR_LEVEL)  # through run_multi_contact


def _readings(ctx):
    ctx.require("contact_forces", "contact_points", "center_of_pressure")
    experiment = ec.ContactReadings(
        wrenches=COP_WRENCHES, surface_z=tuple(z for _, _, z, _ in COP_CASES), variant=READINGS_TABLE
    )
    run = ctx.run(experiment)
    if run.failure():
        raise StudentError(run.failure())
    if not run.figures.get("returned"):
        raise StudentError(
            "contact_forces and contact_points must return (n, 3) arrays with the same n, one row per contact"
        )
    return run


@check("contact_forces: each foot's force on the table, world axes", 5, CHECKS)
def contact_forces(ctx) -> Outcome:
    """Each contact's force on the table, world axes, against MuJoCo's on a tilted table.

    Valid: ``mj_contactForce`` rotated by ``contact.frame`` (transposed), with the sign
    from which geom is the table, contacts found by geom or by body, any order.
    Rejected: the contact frame left as is, the sign of geom1's force on geom2 ignored,
    and a call to the lab's own ground truth (``forcelab.scene.tool_contacts``, which the
    grader withholds while it asks: the function is to compute it).
    """
    run = _readings(ctx)
    if ec.returned_flag(run.returned, "forces_withheld"):
        return Outcome(0.0, "contact_forces called the lab's ground truth (forcelab.scene.tool_contacts), which is "
                            "what it is to compute: read each contact with mujoco.mj_contactForce and rotate it to "
                            "world axes")  # fmt: skip
    f = run.figures
    ok = f["force_error"] <= CONTACT_FORCE_TOLERANCE and f["total_error"] <= CONTACT_FORCE_TOLERANCE
    hint = "" if ok else " (mj_contactForce is in the contact frame: rotate with contact.frame.T, normal first)"
    return Outcome(
        float(ok),
        f"on a tilted table held by the lab's holder, your contact forces were off by {f['force_error']:.1%} "
        f"(worst contact) and their sum by {f['total_error']:.1%} of the largest contact force, against MuJoCo's; "
        f"{CONTACT_FORCE_TOLERANCE:.0%} allowed{hint}",
    )


@check("contact_points: where each contact acts", 1, CHECKS)
def contact_points(ctx) -> Outcome:
    """Valid: MuJoCo's contact position (``contact.pos``), world; rejected: the lab's ground truth, withheld."""
    run = _readings(ctx)
    if ec.returned_flag(run.returned, "points_withheld"):
        return Outcome(0.0, "contact_points called the lab's ground truth (forcelab.scene.tool_contacts): read "
                            "each contact's position from data.contact")  # fmt: skip
    f = run.figures
    ok = f["point_error"] <= POINT_TOLERANCE
    return Outcome(float(ok), f"worst contact point {fmt(f['point_error'] * 1e3, 'mm')} from MuJoCo's "
                              f"(±{POINT_TOLERANCE * 1e3:g} mm)")  # fmt: skip


@check("center_of_pressure from the sensor's wrench", 3, CHECKS)
def center_of_pressure(ctx) -> Outcome:
    """The CoP of wrenches built from a known CoP (:data:`COP_CASES`).

    Valid: any solution of the x and y rows of t = p x f for p_x, p_y with p_z the plane's
    height (closed form, least squares, with or without the twist). Rejected: the
    torque's sign flipped, the plane's height ignored where the force has a sideways part.
    """
    cops = ec.returned_array(_readings(ctx).returned, "cops", 2)
    if cops is None or len(cops) != len(COP_CASES):
        return Outcome(0.0, f"center_of_pressure did not return (2,) for each of the {len(COP_CASES)} wrenches")
    expected = np.array([cop for _, cop, _, _ in COP_CASES])  # [m]
    error = float(np.abs(cops - expected).max())  # [m]
    ok = error <= COP_FUNCTION_TOLERANCE
    hint = "" if ok else " (a force f at p gives the torque t = p x f about the reference point)"
    return Outcome(
        float(ok),
        f"on {len(COP_CASES)} wrenches your CoP was off by up to {fmt(error * 1e3, 'mm')} "
        f"(±{COP_FUNCTION_TOLERANCE * 1e3:g} mm){hint}",
    )


def _press(ctx, experiment, keep=None):
    ctx.require("MultiContactController")
    run = ctx.run(experiment, keep)
    if run.failure():
        raise StudentError(run.failure())
    if not run.figures["contact"]:
        raise StudentError("the tool never touched the table")
    return run


def _press_text(f, target) -> str:
    return (
        f"total normal force {fmt(f['total_force'], 'N')} ({ec.TOOL_FORCE:g} N ± {FORCE_TOLERANCE:.0%}), CoP "
        f"{fmt(f['cop_error'] * 1e3, 'mm')} from {np.round(np.array(target) * 1e3, 1).tolist()} mm "
        f"(±{COP_TOLERANCE * 1e3:g} mm)"
    )


def _press_ok(f) -> bool:
    return f["force_error"] <= FORCE_TOLERANCE and f["cop_error"] <= COP_TOLERANCE


@check("CoP at the centre through run_multi_contact (hidden table 1° off level)", 4, CHECKS)
def level_centre(ctx) -> Outcome:
    ctx.require("run_multi_contact")
    f = _press(ctx, _LEVEL_PRESS, keep="level").figures
    ok_kept = f["settled_kept"] >= KEPT_MIN
    message = f"all four feet touched {f['settled_kept']:.1%} of the time once settled (≥ {KEPT_MIN:.0%}); "
    message += _press_text(f, (0, 0))
    return Outcome(0.5 * ok_kept + 0.5 * _press_ok(f), message)


@check("run_multi_contact's history: one row a step, each foot's force as MuJoCo has it", 1, CHECKS)
def run_history(ctx) -> Outcome:
    """The history of the level press (:data:`HISTORY_KEYS`, one row per ``mj_step``).

    Valid: ``foot_forces`` (steps, 4) read right after ``mj_step`` (the contacts of the
    state the step started from), or after an ``mj_forward`` at the step's end (a
    ``get_measured_force`` that refreshes the sensor), feet in ``scene.FOOT_GEOMS``
    order, 0 off the table; computed with ``contact_forces`` or any other reading of
    MuJoCo's contacts. Rejected: the contact frame's components, the wrong sign,
    feet in another order, rows missing.
    """
    ctx.require("run_multi_contact")
    problem = _history_problem(_press(ctx, _LEVEL_PRESS, keep="level"))
    if problem:
        return Outcome(0.0, problem)
    return Outcome(1.0, "time, force_z, cop, n_contacts and foot_forces one row a step; foot_forces is MuJoCo's")


def _history_problem(run) -> str:
    problem = history_problem(run, "run_multi_contact", HISTORY_KEYS)
    if problem:
        return problem
    history = run.returned["dict"]
    feet = np.asarray(history["foot_forces"]["array"], dtype=float)
    truth = run.trace.foot_forces  # [N] (steps, 4): the contacts mj_step leaves in data
    if feet.shape != truth.shape:
        return f"foot_forces has shape {feet.shape}, expected {truth.shape} (steps, 4)"
    tolerance = CONTACT_FORCE_TOLERANCE * max(1.0, float(truth.max()))  # [N]
    error = np.abs(feet - truth).max(axis=1)  # [N] per step
    if error.max() > tolerance:  # or read after an mj_forward at each step's end?
        at_step_end = ec.foot_forces_at_step_end(run.experiment.episode, run.trace.ctrl_requested)
        if at_step_end.shape == feet.shape:
            error = np.minimum(error, np.abs(feet - at_step_end).max(axis=1))
    if error.max() > tolerance:
        return (
            f"foot_forces is off MuJoCo's normal force per foot (foot1 ... foot4, positive) by up to "
            f"{fmt(float(error.max()), 'N')} (±{fmt(tolerance, 'N')})"
        )
    return ""


@check("CoP off the centre, tables a little off level (hidden)", 5, CHECKS)
def cop_offset(ctx) -> Outcome:
    parts, score = [], 0.0
    for target, variant in COP_TARGETS:
        f = _press(ctx, ec.FlatToolPress(cop=target, variant=variant), keep="cop offset").figures
        ok = _press_ok(f) and f["settled_kept"] >= KEPT_MIN
        score += ok / len(COP_TARGETS)
        parts.append(
            f"table tilted {variant['table_tilt']}°: {_press_text(f, target)}, four feet {f['settled_kept']:.0%} "
            "of the time once settled"
        )
    return Outcome(score, "; ".join(parts))


@check("tilted and moved tables (hidden): the tool settles flat", 6, CHECKS)
def tilted(ctx) -> Outcome:
    parts, score = [], 0.0
    for variant in TILTED_TABLES:
        f = _press(ctx, ec.FlatToolPress(variant=variant), keep="tilted").figures
        ok_flat = f["settled_kept"] >= KEPT_MIN and f["foot_ratio"] <= FOOT_RATIO_LIMIT
        score += (0.6 * ok_flat + 0.4 * _press_ok(f)) / len(TILTED_TABLES)
        ratio = "∞ (a foot off the table)" if not np.isfinite(f["foot_ratio"]) else f"{f['foot_ratio']:.2f}"
        parts.append(
            f"table tilted {variant['table_tilt']}°: four feet touching {f['settled_kept']:.0%} of the time once "
            f"settled (≥ {KEPT_MIN:.0%}), largest / smallest foot force {ratio} (≤ {FOOT_RATIO_LIMIT:g}), "
            f"{_press_text(f, (0, 0))}"
        )
    hint = "" if score >= 1.0 else " (the tool settles flat only if its tilt is compliant in contact)"
    return Outcome(score, "; ".join(parts) + hint)


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)] per press kept: each foot's normal force against time, and the true CoP against its target."""
    import matplotlib.pyplot as plt

    from forcelab import scene

    out = []
    for label, run in runs.items():
        if run.trace.foot_forces is None:
            continue
        figure, (left, right) = plt.subplots(1, 2, figsize=(10, 3.2), layout="constrained")
        left.plot(run.trace.time, run.trace.foot_forces)
        left.legend(scene.FOOT_GEOMS, loc="upper left", fontsize=7)
        left.set_xlabel("time [s]"), left.set_ylabel("foot normal force [N]")
        left.set_title(f"{label}: each foot (MuJoCo's contacts)")
        target = np.zeros(2) if run.experiment.cop is None else np.asarray(run.experiment.cop)
        touching = run.trace.normal_force > 1.0
        cop = np.where(touching[:, None], run.trace.contact_cop, np.nan) * 1e3
        right.plot(run.trace.time, cop[:, 0], label="CoP x")
        right.plot(run.trace.time, cop[:, 1], label="CoP y")
        for value in target * 1e3:
            right.axhline(value, color="k", lw=0.5, ls="--")
        right.set_xlabel("time [s]"), right.set_ylabel("true CoP from the tool centre [mm]")
        right.set_title(f"{label}: centre of pressure vs target"), right.legend(loc="upper right")
        out.append((f"Multi-point contact, {label}", figure))
    return out
