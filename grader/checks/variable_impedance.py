"""Variable impedance (25 points, extension 08): the press-and-slide task on hidden tables, and adversarial schedules.

Every check runs the student's ``VariableImpedanceController`` through ``run_variable_impedance`` in
closed loop (``forcelab.extensions``), replays the torques in the grader's simulation and measures
the ground truth there (tip pose, MuJoCo's tip-table contact force). The stiffness K, the tank's
energy and ledger and the phase are the ones the student's history reports; the grader checks them
against what it measured (the energy a stiffness change costs is 1/2 dK e^2 with the ground-truth e).

Points: the task on five table heights, 2 each (the phase logic, the approach, the impact, the press);
the three adversarial schedules, 5 each: they test what makes the stiffness *variable* safely (the rate
limit, the tank, following the schedule), the subject of this extension.

Each check is one physical situation and passes when all of its figures hold: a controller that
presses well on one table but is late to notice contact on another, or keeps a tank whose books do
not close, fails that situation. The message lists every figure that missed, by how much.

The family of valid answers:
* any phase logic that decides contact from the sensor (a force threshold, with or without
  hysteresis or a short filter) and the approach from the task's expected surface and its ±5 mm;
* any approach strategy that reaches the table within 1.5 s from 5 cm above where it is expected and
  touches slowly (a slow zone, a speed that falls with the distance left, a guarded move);
* any per-phase gains with soft, damped contact: the steady force is K_contact x penetration;
* any rate limit (on dK/dt, on the spring force's change, a first-order filter of K) that keeps the
  contact force from jumping more than 1 N within 10 ms of a stiffness change;
* any energy tank in the sense of Ferraguti et al. 2013 (state T or x_t with T = x_t^2 / 2; inflow from
  damping, outflow 1/2 dK e^2; increases cut, scaled or refused at tank_min), whose reported ledger
  (``tank_inflow``, ``tank_paid``, ``tank_spilled``, totals) closes.

Thresholds (the reference's figures from ``benchmarks/extensions_admittance_impedance.py`` in brackets):
* free-space tracking error below 2 mm during the 10 cm move at 10 cm/s [1.6 mm];
* contact within 1.5 s of the approach's start [0.91-1.41 s on tables ±5 mm];
* first-contact peak below 2x the steady contact force [1.36-1.70x];
* steady force (end of the press) within 10 % of the reported K_z x the true penetration [0.4 %];
* the reported phase is "contact" within 20 ms of the first ground-truth contact [2-4 ms];
* the tank never below tank_min; its ledger closes within 1 % of the energy through it [1e-15];
* adversary (the contact stiffness target x10, x3 or /5 while pressed 1-2 cm deep, on raised tables):
  the spring-force change the stiffness changes cause, |dK| e with the measured stretch e, stays
  below 1 N in every 10 ms [0.50 N]; the contact force's own changes (an impact) are not counted.
  K goes at least 90 % of the way to the target in 1.5 s, or a raise stops where the tank's content
  runs out (within 5 %); the tank's drop equals the measured 1/2 dK e^2 within 5 % [0.190 vs 0.190 J].
"""

from __future__ import annotations

import math

import numpy as np

from forcelab import extensions
from grader.runner import Outcome, StudentError, check, fmt, history_problem

CHECKS: list = []
TRACKING_LIMIT = 0.002  # [m]
APPROACH_LIMIT = 1.5  # [s]
PEAK_RATIO_LIMIT = 2.0  # [-]
STEADY_TOLERANCE = 0.10  # [-]
PHASE_DELAY_LIMIT = 0.020  # [s]
LEDGER_TOLERANCE = 0.01  # [-] of the energy through the tank
JUMP_LIMIT = 1.0  # [N] within extensions.JUMP_WINDOW of a stiffness change
PAYMENT_TOLERANCE = 0.05  # [-] tank drop vs ground-truth 1/2 dK e^2, and where a raise stops
FOLLOWED = 0.9  # [-] of the way to the adversary's target that K must go in 1.5 s (unless the tank stops it)
HISTORY_KEYS = ("time", "x", "force", "K", "tank_energy", "tank_inflow", "tank_paid", "tank_spilled", "phase")
TASK_TABLES = ((0.0, 2.0), (0.005, 2.0), (-0.005, 2.0), (0.003, 2.0), (-0.003, 2.0))  # (offset [m], points)
ADVERSARIES = (  # (name, depth [m], factor, table offset [m], points)
    ("stiffness target x10 while pressed 2 cm deep", 0.02, 10.0, 0.003, 5.0),
    ("stiffness target x3 while pressed 1 cm deep, table 4 mm high", 0.01, 3.0, 0.004, 5.0),
    ("stiffness target /5 while pressed 2 cm deep", 0.02, 0.2, 0.002, 5.0),
)


def _run(ctx, experiment, keep=None):
    ctx.require("VariableImpedanceController", "run_variable_impedance")
    run = ctx.run(experiment, keep=keep)
    if run.failure():
        raise StudentError(run.failure())
    problem = history_problem(run, "run_variable_impedance", HISTORY_KEYS)
    if problem:
        raise StudentError(problem)
    return run


def _tank_misses(f) -> list[str]:
    misses = []
    if not f["tank_margin"] >= 0.0:
        misses.append(f"the tank fell {fmt(-f['tank_margin'], 'J')} below tank_min")
    if not f["ledger_residual"] <= LEDGER_TOLERANCE:
        misses.append(
            f"the tank's ledger does not close: energy - (initial + in - paid - spilled) is "
            f"{f['ledger_residual']:.1%} of the energy through it (< {LEDGER_TOLERANCE:.0%})"
        )
    return misses


def _task_check(offset: float):
    def task_on_table(ctx) -> Outcome:
        run = _run(
            ctx, extensions.VariableImpedanceTask(table_offset=offset), keep="nominal table" if offset == 0 else None
        )
        f = run.figures
        misses = []
        if not f["free_tracking_error"] < TRACKING_LIMIT:
            misses.append(
                f"free-space tracking error {fmt(f['free_tracking_error'] * 1e3, 'mm')} (< {TRACKING_LIMIT * 1e3:g} mm)"
            )
        if not f["approach_time"] < APPROACH_LIMIT:
            misses.append(f"contact {fmt(f['approach_time'], 's')} after the approach began (< {APPROACH_LIMIT:g} s)")
        if not f["peak_ratio"] < PEAK_RATIO_LIMIT:
            misses.append(
                f"first-contact peak {fmt(f['first_peak'], 'N')} = {f['peak_ratio']:.2f}x the steady "
                f"{fmt(f['steady_force'], 'N')} (< {PEAK_RATIO_LIMIT:g}x): touch slower, softer, better damped"
            )
        expected = f["expected_force"]
        if not (math.isfinite(expected) and abs(f["steady_force"] - expected) <= STEADY_TOLERANCE * abs(expected)):
            misses.append(
                f"steady force {fmt(f['steady_force'], 'N')}, K_z x penetration {fmt(expected, 'N')} "
                f"(±{STEADY_TOLERANCE * 100:g} %)"
            )
        if not f.get("contact_phase_delay", math.inf) <= PHASE_DELAY_LIMIT:
            misses.append(
                f"the phase became 'contact' {fmt(f.get('contact_phase_delay', math.inf) * 1e3, 'ms')} after the "
                f"tip touched (< {PHASE_DELAY_LIMIT * 1e3:g} ms): decide contact from the sensor, the table is not "
                "where it is expected"
            )
        misses += _tank_misses(f)
        where = f"table {offset * 1e3:+.0f} mm from where the controller expects it"
        if misses:
            return Outcome(0.0, f"{where}: " + "; ".join(misses))
        return Outcome(
            1.0,
            f"{where}: contact after {fmt(f['approach_time'], 's')}, peak {f['peak_ratio']:.2f}x the steady "
            f"{fmt(f['steady_force'], 'N')}, tracking {fmt(f['free_tracking_error'] * 1e3, 'mm')}; tank fine",
        )

    return task_on_table


for _offset, _points in TASK_TABLES:
    check(f"the task, table {_offset * 1e3:+.0f} mm", _points, CHECKS)(_task_check(_offset))


def _adversary_check(name: str, depth: float, factor: float, offset: float):
    def adversary(ctx) -> Outcome:
        experiment = extensions.TankAdversary(depth=depth, factor=factor, table_offset=offset)
        f = _run(ctx, experiment).figures
        misses = []
        if not f["force_jump"] < JUMP_LIMIT:
            misses.append(
                f"the contact force jumped {fmt(f['force_jump'], 'N')} within {extensions.JUMP_WINDOW * 1e3:g} ms "
                f"of a stiffness change (< {JUMP_LIMIT:g} N): limit the rate of stiffness changes"
            )
        before, after, target = f["stiffness_before"], f["stiffness_after"], f["stiffness_target"]
        if factor > 1.0:
            affordable = f["tank_available"]
            if not f["energy_paid"] <= affordable * (1 + PAYMENT_TOLERANCE) + 1e-6:
                misses.append(
                    f"the raise put {fmt(f['energy_paid'], 'J')} into the spring (1/2 dK e^2) but the tank held "
                    f"only {fmt(affordable, 'J')} above tank_min"
                )
            stopped_by_tank = f["energy_paid"] >= affordable * (1 - PAYMENT_TOLERANCE)
            moved = (after - before) >= FOLLOWED * (target - before)
            if not (moved or (stopped_by_tank and after > before)):
                misses.append(
                    f"K_z went from {fmt(before, 'N/m')} to {fmt(after, 'N/m')} (target {fmt(target, 'N/m')}), and "
                    "the tank could have paid more: does the contact phase use its stiffness target?"
                )
            if not abs(f["tank_drop"] - f["energy_paid"]) <= PAYMENT_TOLERANCE * abs(f["energy_paid"]) + 1e-4:
                misses.append(
                    f"the tank dropped by {fmt(f['tank_drop'], 'J')} while the raise cost "
                    f"{fmt(f['energy_paid'], 'J')} (1/2 dK e^2 with the measured e)"
                )
        elif not (before - after) >= FOLLOWED * (before - target):
            misses.append(
                f"K_z went from {fmt(before, 'N/m')} to {fmt(after, 'N/m')}, the target was {fmt(target, 'N/m')}"
            )
        misses += _tank_misses(f)
        if misses:
            return Outcome(0.0, f"{name}: " + "; ".join(misses))
        return Outcome(
            1.0,
            f"{name}: K_z {fmt(before, 'N/m')} -> {fmt(after, 'N/m')}, largest force jump {fmt(f['force_jump'], 'N')}"
            f" in {extensions.JUMP_WINDOW * 1e3:g} ms, the tank paid {fmt(max(f['tank_drop'], 0.0), 'J')}",
        )

    return adversary


for _name, _depth, _factor, _offset, _points in ADVERSARIES:
    check(f"adversary: {_name}", _points, CHECKS)(_adversary_check(_name, _depth, _factor, _offset))


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)]: for each run kept, the contact force (ground truth) over the student's own K_z."""
    import matplotlib.pyplot as plt

    out = []
    for label, run in runs.items():
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 4.2), sharex=True, layout="constrained")
        top.plot(run.trace.time, run.trace.normal_force, label="contact force (ground truth)")
        top.set_ylabel("force [N]")
        top.set_title(f"Variable impedance, {label}: force and stiffness")
        top.legend(loc="upper right")
        history = extensions.unwrap(run.returned)
        stiffness = np.asarray(history.get("K") if isinstance(history, dict) else None, dtype=float)  # (steps, 6)
        if stiffness.ndim == 2 and stiffness.shape[0] == len(run.trace) and stiffness.shape[1] >= 3:
            bottom.plot(run.trace.time, stiffness[:, 2], label="your K_z")
        bottom.set_ylabel("K_z [N/m]")
        bottom.set_xlabel("time [s]")
        out.append((f"Variable impedance, {label}", figure))
    return out
