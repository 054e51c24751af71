"""Estimated force (extension 09, 25 points): the momentum observer, and force control without the F/T sensor.

Every run is on the sensorless scene (the F/T sensor reads zeros; the physics
is the shipped scene's), so an estimate that reads the sensor reads nothing.
The observer checks move the arm with the lab's own holder and push the tip
with a hand (``xfrc_applied``, no contact), so an estimate made from MuJoCo's
contact forces reads nothing either. Ground truth: the hand's force, or
MuJoCo's tip-table contact force in the grader's replay.

The family of valid answers: any discretization of
r = K_O [p - p(0) - ∫(τ + Cᵀq̇ - g + r) dt] (the update before or after the
integral, Ṁ by a backward or central difference, with or without the modelled
joint damping in τ, p from this or the previous step's M), any correct way to
get Cᵀq̇ - g (Ṁq̇ - qfrc_bias, or g from mj_rne without velocity and Cᵀq̇
from C), and the tip wrench through pinv(Jᵀ) or a damped least-squares
inverse. They differ from the reference by well under the thresholds.

Why the thresholds are where they are (the reference's figures in brackets;
benchmarks/extensions_estimation_contact.py):
* static estimates within STATIC_TOLERANCE = 0.25 N of the truth [0.015 N pressing
  10 N, 0.012 N under a 10 N hand push]; the Jacobian transpose in place of
  its pseudo-inverse is off by 5.6 N, an integral without +r by hundreds;
* the time constant within 25 % of 1 / K_O at K_O = 50 and 20 1/s [19.1 ms, 46.8 ms:
  the discrete filter's pole]; without +r the estimate integrates (118 ms fit);
* noise below NOISE_LIMIT = 0.15 N std with 0.05 N·m of current noise per joint [0.05 N];
* while the arm swings (tip up to 0.7 m/s) the estimate stays within MOTION_TOLERANCE = 1.5 N
  of the truth, without and with a hand's push [0.19 N, 0.33 N; leaving the joints' modelled
  viscous damping out of τ, as the bare formula invites, gives 0.70 N, 0.90 N]; dropping Cᵀq̇
  (qfrc_bias used as gravity alone) reads 2.4 N with nothing touching, 2.6 N pushed: it only
  shows in motion (1.5 N is near the geometric mean of 0.90 and 2.4 N);
* sensorless regulation to 10 N within 0.3 N over the last second [0.011 N], contact
  kept, first-contact peak below 4x the set-point [15 N].

The points (25): the static estimates 2 + 2, the time constant 2, the noise 1, the swing
with nothing touching 5, the swing with a hand's push 10, the sensorless regulation 3. The
estimate in motion carries most of them because that is what the momentum observer is for
(at rest τ - g alone would do) and what needs every part of it; a bug costs the checks that
see it: Cᵀq̇ dropped only the two in motion (15, 60 %), the Jacobian transpose every one
with a force to map (62 %), the integral without +r all but the free swing (76 %).
"""

from __future__ import annotations

import numpy as np

from forcelab import estimation_contact as ec
from grader.runner import Outcome, StudentError, check, fmt, history_problem

CHECKS: list = []
STATIC_TOLERANCE = 0.25  # [N]
TIME_CONSTANT_TOLERANCE = 0.25  # [-] of 1 / K_O
NOISE_LIMIT = 0.15  # [N]
MOTION_TOLERANCE = 1.5  # [N]
REGULATION_TOLERANCE = 0.3  # [N]
PEAK_LIMIT = 4.0  # [-] of the set-point
KEPT_MIN = 0.99  # [-]
HAND_PUSHES = (((0.0, 0.0, -10.0), 50.0), ((6.0, -4.0, 0.0), 20.0))  # ([N] on the tip, K_O [1/s])
SWING_PUSH = (0.0, 5.0, -8.0)  # [N]
HIDDEN_TABLE = {"table_top_z": 0.395}  # [m]
HISTORY_KEYS = ("time", "z", "force_z", "force_estimate", "force_des")


def _observer(ctx, experiment, keep=None):
    ctx.require("MomentumObserver")
    run = ctx.run(experiment, keep)
    if run.failure():
        raise StudentError(run.failure())
    if not run.figures.get("returned"):
        raise StudentError("MomentumObserver.estimate_wrench did not return 6 numbers at every step")
    return run


def _vector(values) -> str:
    return "[" + ", ".join(f"{v:.2f}" for v in values) + "] N"


@check("static estimate pressing on the table", 2, CHECKS)
def static_press(ctx) -> Outcome:
    run = _observer(ctx, ec.ObserverRun(motion="press", duration=1.5))
    f = run.figures
    ok = f["static_error"] <= STATIC_TOLERANCE
    return Outcome(
        float(ok),
        f"the lab's holder pressed the tip on the table with {fmt(-f['truth_z'], 'N')} (MuJoCo's contact force); "
        f"your estimate's force z was {fmt(-f['estimate_z'], 'N')}: off by {fmt(f['static_error'], 'N')} on its "
        f"worst axis (±{STATIC_TOLERANCE:g} N allowed). Sensors were off: the estimate must come from the motor "
        "currents and the model.",
    )


@check("static estimate under a hand's push (no contact)", 2, CHECKS)
def hand_push(ctx) -> Outcome:
    parts, passed = [], 0
    for push, gain in HAND_PUSHES:
        f = _observer(ctx, ec.ObserverRun(motion="hold", push=push, K_O=gain)).figures
        ok = f["static_error"] <= STATIC_TOLERANCE
        passed += ok
        parts.append(
            f"a hand pushed the tip with {_vector(push)} (the tip applies {_vector(-np.array(push))} on it; "
            f"K_O = {gain:g} 1/s): your estimate was off by {fmt(f['static_error'], 'N')} on its worst axis"
        )
    hint = (
        ""
        if passed == len(HAND_PUSHES)
        else " (nothing touches the table here: an estimate from the sensor or from contact forces reads 0; "
        "the tip wrench is -pinv(Jᵀ) r)"
    )
    return Outcome(passed / len(HAND_PUSHES), "; ".join(parts) + f"; ±{STATIC_TOLERANCE:g} N allowed{hint}")


@check("the estimate follows a force step with time constant 1/K_O", 2, CHECKS)
def time_constant(ctx) -> Outcome:
    parts, passed = [], 0
    for push, gain in HAND_PUSHES:
        tau = _observer(ctx, ec.ObserverRun(motion="hold", push=push, K_O=gain)).figures.get("time_constant")
        expected = 1.0 / gain
        ok = tau is not None and np.isfinite(tau) and abs(tau - expected) <= TIME_CONSTANT_TOLERANCE * expected
        passed += ok
        parts.append(f"K_O = {gain:g} 1/s: {fmt(tau * 1e3 if tau is not None else float('nan'), 'ms')} "
                     f"(1/K_O = {fmt(expected * 1e3, 'ms')})")  # fmt: skip
    hint = "" if passed == len(HAND_PUSHES) else " (ṙ = K_O (τ_ext - r) needs the +r inside the integral)"
    return Outcome(
        passed / len(HAND_PUSHES),
        f"time constant of the estimate after a force step, fitted from 10 % to 90 %: {'; '.join(parts)}; "
        f"±{TIME_CONSTANT_TOLERANCE:.0%} allowed{hint}",
    )


@check("estimate noise with noisy motor currents", 1, CHECKS)
def noise(ctx) -> Outcome:
    f = _observer(ctx, ec.ObserverRun(motion="press", duration=1.5)).figures
    ok = f["noise_std"] <= NOISE_LIMIT
    return Outcome(
        float(ok),
        f"with 0.05 N·m of current noise per joint the estimate's standard deviation was {fmt(f['noise_std'], 'N')} "
        f"(worst axis, pressing still; below {NOISE_LIMIT:g} N allowed)",
    )


MOTION_HINT = " (in motion the Coriolis terms matter: τ + Cᵀq̇ - g = τ + Ṁq̇ - qfrc_bias, not τ - qfrc_bias)"


@check("no force read while the arm swings with nothing touching it", 5, CHECKS)
def in_motion_free(ctx) -> Outcome:
    """The arm swung by the lab's holder (tip up to 0.7 m/s), nothing touching: the estimate stays near 0.

    This exercises the model in motion (M, Ṁq̇ or Cᵀq̇, g) and nothing else. Valid: every member of the
    module's family [0.19 N; 0.70 N without the joint damping in τ]. Rejected: Cᵀq̇ dropped [2.4 N], the
    sensor or a constant [4.4 N].
    """
    f = _observer(ctx, ec.ObserverRun(motion="swing", duration=2.0), keep="swing").figures
    ok = f["moving_error"] <= MOTION_TOLERANCE
    return Outcome(
        float(ok),
        f"while the holder swung the arm (tip up to 0.7 m/s) with nothing touching it, your estimate reached "
        f"{fmt(f['moving_error'], 'N')} (±{MOTION_TOLERANCE:g} N allowed){'' if ok else MOTION_HINT}",
    )


@check("a hand's push estimated while the arm swings", 10, CHECKS)
def in_motion_pushed(ctx) -> Outcome:
    """The same swing with a hand pushing the tip (:data:`SWING_PUSH`): the estimate follows the push.

    The observer's whole job, every part of it at once: the model in motion, the +r filter and the map
    to a tip wrench. Valid: the module's family [0.33 N; 0.90 N without the joint damping]. Rejected:
    Cᵀq̇ dropped [2.6 N], the Jacobian transpose where pinv(Jᵀ) belongs [4.5 N], the integral
    without +r [hundreds of N], contact forces as the estimate [8 N: the hand is no contact].
    """
    f = _observer(ctx, ec.ObserverRun(motion="swing", push=SWING_PUSH, duration=2.0)).figures
    ok = f["moving_error"] <= MOTION_TOLERANCE
    return Outcome(
        float(ok),
        f"while the holder swung the arm (tip up to 0.7 m/s) and a hand pushed the tip with {_vector(SWING_PUSH)}, "
        f"your estimate was off by up to {fmt(f['moving_error'], 'N')} (±{MOTION_TOLERANCE:g} N allowed)"
        f"{'' if ok else MOTION_HINT + '; -pinv(Jᵀ) r is the tip wrench'}",
    )


@check("sensorless force regulation at 10 N (F/T sensor off)", 3, CHECKS)
def regulation(ctx) -> Outcome:
    ctx.require("SensorlessForceController", "run_sensorless_force_control")
    run = ctx.run(ec.SensorlessPress(variant=HIDDEN_TABLE), keep="regulation")
    if run.failure():
        raise StudentError(run.failure())
    f = run.figures
    if not f["contact"]:
        return Outcome(0.0, "the tip never touched the table: with the sensor reading zeros, does your controller "
                            "get its force from the observer?")  # fmt: skip
    ok_error = f["steady_state_error"] <= REGULATION_TOLERANCE
    ok_peak = f["peak_force"] <= PEAK_LIMIT * ec.PRESS_FORCE
    ok_kept = f["contact_kept"] >= KEPT_MIN
    history = history_problem(run, "run_sensorless_force_control", HISTORY_KEYS)
    message = (
        f"steady contact force {fmt(f['steady_force'], 'N')} ({ec.PRESS_FORCE:g} ± {REGULATION_TOLERANCE:g} N), "
        f"first-contact peak {fmt(f['peak_force'], 'N')} (< {PEAK_LIMIT * ec.PRESS_FORCE:g} N), contact kept "
        f"{f['contact_kept']:.0%} of the time after first contact (≥ {KEPT_MIN:.0%}), measured on MuJoCo's "
        f"contact force with the F/T sensor off{'; ' + history if history else ''}"
    )
    return Outcome(0.5 * ok_error + 0.2 * ok_peak + 0.2 * ok_kept + 0.1 * (not history), message)


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)]: the sensorless press (MuJoCo's force beside the student's estimate) and the estimate's
    size while the arm swings with nothing touching it."""
    import matplotlib.pyplot as plt

    from forcelab import plots

    out = []
    if "regulation" in runs:
        run = runs["regulation"]
        figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
        plots.force_vs_time(run.trace.time, run.trace.normal_force, target=run.experiment.force, ax=ax,
                            label="your push on the table (MuJoCo)",
                            title="Sensorless force control, 10 N, F/T sensor off")  # fmt: skip
        estimate = ec.returned_array(run.returned, "force_estimate")
        if estimate is not None and estimate.shape == (len(run.trace),):
            ax.plot(run.trace.time, -estimate, "--", label="your estimate")
            ax.legend(loc="lower right")
        out.append(("Sensorless force regulation", figure))
    if "swing" in runs:
        run = runs["swing"]
        estimate = ec.returned_array(run.returned, "wrench", 6)
        if estimate is not None and len(estimate) == len(run.trace):
            figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
            ax.plot(run.trace.time, np.linalg.norm(estimate[:, :3], axis=1), label="|your estimate|")
            ax.axhline(0.0, color="k", lw=0.5)
            ax.set_xlabel("time [s]"), ax.set_ylabel("force [N]")
            ax.set_title("The arm swings, nothing touches it: the estimate should stay near 0")
            out.append(("Estimate in motion", figure))
    return out
