"""Admittance control (25 points, extension 07): the virtual dynamics the arm renders, measured on the ground truth.

Every check runs the student's ``AdmittanceController`` in closed loop (``forcelab.extensions``), replays
the torques in the grader's simulation and measures the tip there; the wrist sensor is only the
controller's input.

The family of valid answers (what every check accepts):
* any integration of the virtual dynamics M_a xddot_c + D_a xdot_c + K_a (x_c - x_des) = F_des - F_meas
  that converges to it at dt = 2 ms (semi-implicit or explicit Euler, exact discretisation, sub-steps);
* any inner loop that makes the tip follow (x_c, quat_c) stiffly: operational-space inertia or not,
  PD plus an integral, a very stiff PD, joint-space tracking through the Jacobian's inverse. Its
  compliance adds in series with K_a, so a PD alone must be stiff (over 10 000 N/m it renders
  K_a = 300 N/m as 291 N/m, 3 % off: the stiffness check's edge); an integral removes it;
* any orientation error formula that gives the world-axes rotation vector to first order
  (mju_subQuat rotated to world, 2 vec(q_err) with the double cover handled, axis-angle);
* extra keyword arguments, helpers shared with the core lab, another default M_a or K_a (the checks
  set M, K, D through ``set_admittance``; only the stiff-contact check uses the student's own M_a).

Thresholds (the reference's figures from ``benchmarks/extensions_admittance_impedance.py`` in brackets):
* rendered static stiffness within 3 % of K_a, translation and rotation [< 0.01 %];
* step response: natural frequency within 10 % of sqrt(K_a / M_a), overshoot within 5 points of the
  model's [-3.6 %, +1.5 points at M_a = 5 kg]. The probe's own 0.45 kg sits below the sensor and adds
  to M_a (-4 % at 5 kg), which is why the checks use M_a >= 5 kg;
* a large virtual mass with no spring (M_a = 10 kg, D_a = 20 N·s/m): the velocity's time constant
  M/D = 0.5 s within 15 % [0.5 s]: a first-order law without M_a has none;
* joint friction (1 N·m frictionloss, 1 N·m·s/rad damping on every joint): the static deflection under
  5 N within 1 mm of the friction-free one, itself within 3 % of F/K [0.0004 mm];
* stiff contact: a 10 N press on the shipped table with the student's own M_a, ripple below 0.5 N std
  over the last second and the mean within 1 N of 10 N [0.000 N std];
* ``run_admittance_control`` returns time, x, x_c, force, one row per step, x the tip.
"""

from __future__ import annotations

import math

import numpy as np

from forcelab import extensions
from grader.runner import Outcome, StudentError, check, fmt, history_problem

CHECKS: list = []
STIFFNESS_TOLERANCE = 0.03  # [-] of K_a
FREQUENCY_TOLERANCE = 0.10  # [-] of sqrt(K_a / M_a)
OVERSHOOT_TOLERANCE = 0.05  # [-] points of overshoot
MASS_TIME_CONSTANT_TOLERANCE = 0.15  # [-] of M_a / D_a
FRICTION_TOLERANCE = 0.001  # [m]
RIPPLE_LIMIT = 0.5  # [N] std
PRESS_FORCE = 10.0  # [N]
PRESS_FORCE_TOLERANCE = 1.0  # [N]
FRICTION_LOAD = 5.0  # [N]

# (axis, load, M (pos, ori), K (pos, ori)): the lab's values and hidden ones
TRANSLATION_CASES = ((0, 5.0, (5.0, 0.05), (300.0, 30.0)), (1, 5.0, (5.0, 0.05), (300.0, 30.0)),
                     (2, 6.0, (8.0, 0.05), (600.0, 30.0)))  # fmt: skip
ROTATION_CASES = ((3, 0.5, (5.0, 0.05), (300.0, 30.0)), (4, 0.5, (5.0, 0.05), (300.0, 30.0)),
                  (5, 0.3, (5.0, 0.08), (300.0, 20.0)))  # fmt: skip
STEP_CASES = ((0, 5.0, 5.0, 300.0, 0.2), (2, 5.0, 10.0, 400.0, 0.3))  # (axis, load, M, K, zeta)


def _push(ctx, **params):
    ctx.require("AdmittanceController")
    run = ctx.run(extensions.AdmittancePush(**params))
    if run.failure():
        raise StudentError(run.failure())
    return run


def _stiffness(ctx, cases, unit) -> Outcome:
    passed, lines = 0, []
    for axis, load, mass, stiffness in cases:
        run = _push(ctx, axis=axis, load=load, mass=mass, stiffness=stiffness, duration=2.0)
        commanded = stiffness[0 if axis < 3 else 1]
        measured = run.figures["stiffness"]
        ok = math.isfinite(measured) and abs(measured - commanded) <= STIFFNESS_TOLERANCE * commanded
        passed += ok
        label = ("x", "y", "z", "rx", "ry", "rz")[axis]
        lines.append(f"{label}: {fmt(measured, unit)} for K_a {fmt(commanded, unit)}" + ("" if ok else " (off)"))
    return Outcome(
        passed / len(cases),
        f"rendered static stiffness, ±{STIFFNESS_TOLERANCE:.0%} allowed: " + "; ".join(lines)
        + ("" if passed == len(cases) else " - is the inner loop stiff enough (or has it an integral), and is "
           "F_meas the wrench the tip applies on the environment?"),
    )  # fmt: skip


@check("rendered static stiffness (translation)", 3.0, CHECKS)
def stiffness_translation(ctx) -> Outcome:
    return _stiffness(ctx, TRANSLATION_CASES, "N/m")


@check("rendered static stiffness (rotation)", 2.0, CHECKS)
def stiffness_rotation(ctx) -> Outcome:
    return _stiffness(ctx, ROTATION_CASES, "N·m/rad")


def _step_runs(ctx):
    runs = []
    for axis, load, mass, stiffness, zeta in STEP_CASES:
        damping = 2.0 * zeta * math.sqrt(mass * stiffness)
        run = _push(ctx, axis=axis, load=load, mass=(mass, 0.05), stiffness=(stiffness, 30.0),
                    damping=(damping, 2.0), duration=3.0)  # fmt: skip
        runs.append((run, run.experiment.expected()))
    return runs


@check("step response: natural frequency", 5.0, CHECKS)
def step_frequency(ctx) -> Outcome:
    passed, lines = 0, []
    for run, expected in _step_runs(ctx):
        measured = run.figures["natural_frequency"]
        ok = abs(measured - expected["natural_frequency"]) <= FREQUENCY_TOLERANCE * expected["natural_frequency"]
        passed += ok
        lines.append(f"{fmt(measured, 'rad/s')} for sqrt(K/M) = {fmt(expected['natural_frequency'], 'rad/s')}")
    hint = "" if passed == len(STEP_CASES) else " - does M_a xddot_c enter the integration?"
    return Outcome(passed / len(STEP_CASES),
                   f"load step, natural frequency ±{FREQUENCY_TOLERANCE:.0%}: " + "; ".join(lines) + hint)  # fmt: skip


@check("step response: overshoot", 5.0, CHECKS)
def step_overshoot(ctx) -> Outcome:
    passed, lines = 0, []
    for run, expected in _step_runs(ctx):
        measured = run.figures["overshoot"]
        ok = math.isfinite(measured) and abs(measured - expected["overshoot"]) <= OVERSHOOT_TOLERANCE
        passed += ok
        lines.append(
            f"{measured:.1%} for the model's {expected['overshoot']:.1%} (zeta {expected['damping_ratio']:.2f})"
        )
    return Outcome(passed / len(STEP_CASES), f"load step, overshoot ±{OVERSHOOT_TOLERANCE * 100:g} points: "
                   + "; ".join(lines))  # fmt: skip


@check("a large virtual mass (10 kg, no spring)", 3.0, CHECKS)
def large_mass(ctx) -> Outcome:
    mass, damping, F = 10.0, 20.0, 2.0  # [kg], [N·s/m], [N]
    run = _push(ctx, axis=0, load=F, mass=(mass, 0.05), stiffness=(0.0, 30.0), damping=(damping, 2.0), duration=1.5)
    x = run.experiment.displacement(run.trace, *_model_data(run))
    t = run.trace.time - run.trace.time[0]
    # with no spring x(t) = (F/D) (t - tau (1 - exp(-t/tau))), tau = M/D: fit tau by least squares
    taus = np.linspace(0.05, 2.0, 391)
    errors = [np.sum((x - F / damping * (t - tau * (1 - np.exp(-t / tau)))) ** 2) for tau in taus]
    tau = float(taus[int(np.argmin(errors))])
    expected = mass / damping
    ok = abs(tau - expected) <= MASS_TIME_CONSTANT_TOLERANCE * expected
    return Outcome(float(ok), f"{F:g} N on M_a = {mass:g} kg, D_a = {damping:g} N·s/m: velocity time constant "
                   f"{fmt(tau, 's')}, M/D = {fmt(expected, 's')} ±{MASS_TIME_CONSTANT_TOLERANCE:.0%}"
                   + ("" if ok else " - a first-order law (no M_a) has no time constant"))  # fmt: skip


def _model_data(run):
    from forcelab import sim

    return sim.start(run.experiment.episode)


@check("unmodelled joint friction", 3.0, CHECKS)
def joint_friction(ctx) -> Outcome:
    free = _push(ctx, axis=0, load=FRICTION_LOAD, duration=3.0)
    rough = _push(ctx, axis=0, load=FRICTION_LOAD, variant=extensions.FRICTION_VARIANT, duration=3.0)
    expected = free.experiment.expected()["deflection"]
    d_free, d_rough = free.figures["deflection"], rough.figures["deflection"]
    renders = abs(d_free - expected) <= STIFFNESS_TOLERANCE * expected
    ok = renders and abs(d_rough - d_free) <= FRICTION_TOLERANCE
    return Outcome(float(ok), f"{FRICTION_LOAD:g} N along x: deflection {fmt(d_free * 1e3, 'mm')} friction-free (F/K = "
                   f"{fmt(expected * 1e3, 'mm')}), {fmt(d_rough * 1e3, 'mm')} with 1 N·m of joint friction; "
                   f"within {fmt(FRICTION_TOLERANCE * 1e3, 'mm')} of each other allowed")  # fmt: skip


@check("stiff contact: a 10 N press with your M_a", 3.0, CHECKS)
def stiff_contact(ctx) -> Outcome:
    ctx.require("AdmittanceController")
    run = ctx.run(extensions.AdmittancePress(force=PRESS_FORCE), keep="press")
    if run.failure():
        raise StudentError(run.failure())
    mean, std = run.figures["steady_force"], run.figures["force_std"]
    ok = std < RIPPLE_LIMIT and abs(mean - PRESS_FORCE) <= PRESS_FORCE_TOLERANCE
    return Outcome(float(ok), f"pressing the shipped table: {fmt(mean, 'N')} ± {fmt(std, 'N')} std over the last "
                   f"second ({PRESS_FORCE:g} N ± {PRESS_FORCE_TOLERANCE:g} N, ripple < {RIPPLE_LIMIT:g} N)"
                   + ("" if ok else " - a light virtual mass chatters in stiff contact: raise M_a"))  # fmt: skip


@check("run_admittance_control history", 1.0, CHECKS)
def history(ctx) -> Outcome:
    ctx.require("AdmittanceController", "run_admittance_control")
    run = ctx.run(extensions.AdmittanceTrajectory())
    if run.failure():
        raise StudentError(run.failure())
    problem = history_problem(run, "run_admittance_control", ("time", "x", "x_c", "force"))
    return Outcome(0.0 if problem else 1.0, problem or "time, x, x_c, force recorded once per step")


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)]: the student's 10 N press on the stiff table (the grader's replay), from the run kept."""
    if "press" not in runs:
        return []
    import matplotlib.pyplot as plt

    from forcelab import plots

    run = runs["press"]
    figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
    plots.force_vs_time(run.trace.time, run.trace.normal_force, target=run.experiment.force, ax=ax,
                        title="Admittance: your 10 N press on the stiff table (with your M_a)")  # fmt: skip
    return [("Admittance press, 10 N", figure)]
