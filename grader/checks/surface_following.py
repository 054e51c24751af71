"""Surface following (20 points): slide round circles on the table, pressing with a set force.

The lab's circle (5 cm, 5 N) and two hidden ones (other radius, centre,
force, table height, friction, probe mass). The path is judged by the radial
error of the circle, not by the distance to the current waypoint: a staircase
of set-points lags by about v·D/K along the path, which is not a bug.

Contact is the condition for path credit (the rubric's "maintains contact
while following path"): the circle counts only where the tip travels it
touching the table (``angle_in_contact``). A tip that goes round less than half
the circle in contact scores nothing for that path, however well it traces it
in the air or presses at one point.

The family of valid answers: any approach (the controller's own guarded move,
or surface following's own: lowering the set-point, waiting for a steady
press), any time to settle within ``settle_time``, a set-point interpolated
along the segments, by arc length or held as a staircase, extra keyword
arguments with defaults (a velocity feed-forward to the controller), clipping
in the loop or in the controller.

Why the thresholds are where they are (the reference's figures in brackets):
radial RMS error < 3 mm [0.3 mm]; at least 90 % of the circle travelled in
contact [96 %: the last set-points are still being reached when the run ends];
contact kept in 99 % of the samples [100 %]; mean force within 0.5 N [0.01 N];
force spread (std) < 1 N [0.02 N]: the default soft contact chatters with a
std of ~10 N, a staircase set-point without interpolation ~0.5 N.
"""

from __future__ import annotations

import math

from forcelab import experiments
from grader.runner import Outcome, StudentError, check, fmt, history_problem, torque_limit_outcome

PRESSED_CONTACT = 0.5  # [-] the torque-limit check needs contact kept at least this share of the run
PATH_CREDIT_ARC = 0.5  # [-] of the circle the tip must travel in contact for any credit on a path
CONTACT_ARC = 0.9  # [-] of the circle travelled in contact for the path's points
RADIAL_RMS_LIMIT = 3e-3  # [m] RMS distance from the circle
CONTACT_KEPT_MIN = 0.99  # [-] of the samples from first contact on
FORCE_MEAN_TOLERANCE = 0.5  # [N] mean normal force against the set force
FORCE_STD_LIMIT = 1.0  # [N] standard deviation of the normal force

CHECKS: list = []
PATHS = {
    "the lab's circle": experiments.SurfaceFollow(),
    "hidden circle A": experiments.SurfaceFollow(
        radius=0.03, center_offset=(0.03, -0.02), force=8.0, variant={"table_top_z": 0.42, "friction": 0.3}
    ),
    "hidden circle B": experiments.SurfaceFollow(
        radius=0.06, center_offset=(-0.02, 0.02), force=4.0, variant={"friction": 0.2, "probe_mass": 0.6}
    ),
}


def _follow(ctx, label: str) -> Outcome:
    ctx.require("surface_following", "ForceController")
    experiment = PATHS[label]
    run = ctx.run(experiment, keep=label)
    if run.failure():
        raise StudentError(run.failure())
    f = run.figures
    problem = f" ({run.problem()})" if run.problem() else ""
    what = f"{label} (radius {fmt(experiment.radius * 100, 'cm')}, {fmt(experiment.force, 'N')})"
    if not f.get("contact"):
        return Outcome(0.0, f"{what}: the tip never touched the table{problem}")
    circle = 2 * math.pi
    if f["angle_in_contact"] < PATH_CREDIT_ARC * circle:
        return Outcome(
            0.0,
            f"{what}: the tip went only {fmt(math.degrees(f['angle_in_contact']), '°')} round the circle "
            f"touching the table ({fmt(math.degrees(f['angle_swept']), '°')} in all, contact kept "
            f"{fmt(f['contact_kept'] * 100, '%')} of the time): path credit needs contact (at least half the "
            f"circle in contact){problem}",
        )
    path_ok = f["radial_rms"] < RADIAL_RMS_LIMIT and f["angle_in_contact"] >= CONTACT_ARC * circle
    contact_ok = f["contact_kept"] >= CONTACT_KEPT_MIN
    mean_ok = abs(f["force_mean"] - experiment.force) <= FORCE_MEAN_TOLERANCE
    std_ok = f["force_std"] < FORCE_STD_LIMIT
    score = 0.3 * path_ok + 0.3 * contact_ok + 0.25 * mean_ok + 0.15 * std_ok
    return Outcome(
        score,
        f"{what}: radial error {fmt(f['radial_rms'] * 1e3, 'mm')} RMS (< {RADIAL_RMS_LIMIT * 1e3:g} mm), "
        f"{fmt(math.degrees(f['angle_in_contact']), '°')} of the circle travelled in contact "
        f"(>= {math.degrees(CONTACT_ARC * circle):g}°); contact kept {fmt(f['contact_kept'] * 100, '%')} of the time "
        f"(>= {CONTACT_KEPT_MIN * 100:g} %); normal force {fmt(f['force_mean'], 'N')} mean "
        f"(target {fmt(experiment.force, 'N')} ± {FORCE_MEAN_TOLERANCE:g} N), "
        f"{fmt(f['force_std'], 'N')} std (< {FORCE_STD_LIMIT:g} N){problem}",
    )


@check("the lab's circle (5 cm, 5 N)", 6.0, CHECKS)
def lab_circle(ctx) -> Outcome:
    """The lab's circle. The family of valid answers is in the module docstring."""
    return _follow(ctx, "the lab's circle")


@check("hidden circle A", 5.5, CHECKS)
def hidden_a(ctx) -> Outcome:
    """A smaller circle elsewhere, 8 N, a higher table, less friction (family: the module docstring)."""
    return _follow(ctx, "hidden circle A")


@check("hidden circle B", 5.5, CHECKS)
def hidden_b(ctx) -> Outcome:
    """A larger circle, 4 N, little friction, a heavier probe (family: the module docstring)."""
    return _follow(ctx, "hidden circle B")


@check("the returned history", 1.0, CHECKS)
def history(ctx) -> Outcome:
    """The returned dict: time, x, y, z, force_z, one row per step (arrays or lists; extra keys allowed)."""
    ctx.require("surface_following", "ForceController")
    run = ctx.run(PATHS["the lab's circle"])
    problem = history_problem(run, "surface_following", ("time", "x", "y", "z", "force_z"))
    if problem:
        return Outcome(0.0, problem)
    force_z = run.returned["dict"]["force_z"]["array"]
    pushing = float((force_z[-100:] < 0).mean()) if len(force_z) else 0.0
    return Outcome(
        0.5 + 0.5 * (pushing > 0.9),
        "keys time, x, y, z, force_z, one row per step; force_z "
        + (
            "is negative while pushing down (world z, force on the table)"
            if pushing > 0.9
            else "should be the measured world-z force on the table, negative while pushing down"
        ),
    )


@check("torques within actuator limits", 2.0, CHECKS)
def torque_limits(ctx) -> Outcome:
    """Every command your ``surface_following`` wrote on the lab's circle stays within ctrlrange.

    Valid: clipping in the loop or relying on a controller that clips (yours or the
    stand-in). An out-of-range command is applied saturated and costs this check only.
    Judged only on a run that pressed on the table near the circle (contact kept at
    least half the time from first contact, radial RMS error under the radius),
    whatever its path: a tip that never presses, or no controller at all, says nothing.
    """
    ctx.require("surface_following", "ForceController")
    experiment = PATHS["the lab's circle"]
    run = ctx.run(experiment)
    if run.failure():
        raise StudentError(run.failure())
    f = run.figures
    not_pressing = ""
    if not f.get("contact"):
        not_pressing = "the tip never touched the table"
    elif f["contact_kept"] < PRESSED_CONTACT or f["radial_rms"] > experiment.radius:
        not_pressing = (
            f"the tip did not press on the table near the circle (contact kept {fmt(f['contact_kept'] * 100, '%')} "
            f"of the time, >= {PRESSED_CONTACT * 100:g} % needed; radial RMS error {fmt(f['radial_rms'] * 100, 'cm')}, "
            f"< the radius {fmt(experiment.radius * 100, 'cm')} needed)"
        )
    return torque_limit_outcome(run, "the lab's circle (your surface_following)", not_pressing)


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)] per circle kept: the tip's path in contact against the circle, and the normal force."""
    import matplotlib.pyplot as plt
    import numpy as np

    from forcelab import plots, sim, tasks

    out = []
    for label, run in runs.items():
        experiment = run.experiment
        model, data = sim.start(experiment.episode)
        path = tasks.circle_path(experiment.center(model, data), experiment.radius)
        figure, (left, right) = plt.subplots(
            1, 2, figsize=(9, 3.4), layout="constrained", gridspec_kw={"width_ratios": [1, 1.6]}
        )
        in_contact = run.trace.n_contacts > 0
        xy = np.where(in_contact[:, None], run.trace.tip_pos[:, :2], np.nan)
        plots.xy_path(xy[:, 0], xy[:, 1], path, ax=left, label="tip (in contact)", title=f"{label}: path")
        plots.force_vs_time(
            run.trace.time, run.trace.normal_force, target=experiment.force, ax=right, title=f"{label}: normal force",
            band=0.1,
        )  # fmt: skip
        out.append((label, figure))
    return out
