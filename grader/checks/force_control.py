"""Force controller (25 points): the sensor conversion, then PI force regulation with hybrid control.

Ground truth is MuJoCo's contact force between tip and table (from the
grader's replay), never the student's own reading.

Notebook 01's ``sensor_wrench_world`` is scored in notebook 01's own cell
(the part ``force_sensing``, 4 of the 25 points): it is called directly, at
states the grader simulated, so notebook 01 alone can be graded. The other
21 points are notebook 04's.

Every regulation run carries an unmodelled constant joint torque (a
payload the controller does not know, ``BIAS`` N at the tip, pulling up),
as a real arm's model errors would: in an ideal simulation the force
feed-forward alone reaches the target, which would hide a dead integrator.
With the bias a P-only loop misses by about bias / (1 + K_f). Every
regulation run also starts with the tool tilted by about 0.11 rad
(``TILTED_START``): the pose part must restore the orientation (notebook 04
teaches it), and a run that presses with the tool still tilted
(``ORIENTATION_LIMIT``) scores nothing, whatever its force does.

Why the thresholds are where they are (the reference's figures in brackets):
* sensor: 0.1 N / 0.02 N·m against ground truth in static holds [0.001 N]; a
  wrong frame, sign or forgotten probe weight is off by >= 0.49 N (the tip's
  weight alone), a torque about the sensor site instead of the tip by 0.1 m x
  the sideways force;
* steady-state error within 0.25 N over the last 0.5 s [< 0.01 N];
* settles within ±5 % in 1 s of first contact [0.25 s]; first-contact peak
  below 4 x the set-point [2 x]; overshoot after the impact transient < 20 %;
* free-space windup: after a 16 cm approach, the same peak and overshoot limits;
* XY drift < 2 mm, orientation within 20 mrad of the set-point from first
  contact on, after the 110 mrad tilted start [< 0.1 mm, < 1 mrad].
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from forcelab import experiments, scene, tasks
from grader import reference
from grader.runner import (
    PRESSED_DRIFT,
    PRESSED_FRACTION,
    Outcome,
    StudentError,
    check,
    fmt,
    history_problem,
    torque_limit_outcome,
)

CHECKS: list = []
BIAS = 1.5  # [N] unmodelled load in every regulation run
FORCE_TOLERANCE = 0.25  # [N] steady-state error allowed
DECIDES = ("ForceController",)  # a failed check here grades surface following with the reference ForceController
# a failed sensor_wrench_world check also grades the extensions (lab07_extensions) with the lab's conversion
SENSOR_DECIDES = (*DECIDES, "sensor_wrench_world")
SENSING = "force_sensing"  # the part of this criterion graded in notebook 01's cell
TILTED_START = (0.0, 0.0, 0.0, 0.0, 0.05, 0.08, 0.05)  # [rad] joint offsets: the tool starts ~0.11 rad tilted
ORIENTATION_LIMIT = 20e-3  # [rad] orientation error allowed from first contact on
XY_LIMIT = 2e-3  # [m] XY drift allowed from first contact on
WRENCH_FORCE_TOLERANCE = 0.1  # [N] sensor_wrench_world's force at a held state
WRENCH_TORQUE_TOLERANCE = 0.02  # [N·m] its torque about the tip
PRESS_FORCE_TOLERANCE = 0.2  # [N] get_measured_force's reading while pressing on the table
RIPPLE_LIMIT = 0.3  # [N] standard deviation of the steady 10 N force
SETTLING_TIME_LIMIT = 1.0  # [s] after first contact, to stay within the settling band
IMPACT_PEAK_LIMIT = 40.0  # [N] force peak in the first moments of contact (4 x the 10 N set-point)
OVERSHOOT_LIMIT = 0.2  # [-] of the set-point, after the impact transient


def _run(ctx, experiment, keep=None):
    """Run ``experiment``; a run stopped (safety rule), raised or cut short fails the check."""
    ctx.require("ForceController")
    run = ctx.run(experiment, keep)
    if run.failure():
        raise StudentError(run.failure())
    return run, (f" ({run.problem()})" if run.problem() else "")


def _measured(run) -> np.ndarray:
    returned = run.returned
    if isinstance(returned, dict) and "dict" in returned and "array" in returned["dict"].get("measured", {}):
        values = np.asarray(returned["dict"]["measured"]["array"], dtype=float)
        if values.ndim == 2 and values.shape[1] == 6:
            return values
    raise StudentError(
        f"get_measured_force did not return 6 numbers per step{': ' + run.problem() if run.problem() else ''}"
    )


def _sensor_case(
    ctx, experiment, what, force_tol=WRENCH_FORCE_TOLERANCE, torque_tol=WRENCH_TORQUE_TOLERANCE, check_torque=True
):
    run, problem = _run(ctx, experiment)
    measured = _measured(run)[-50:].mean(axis=0)
    f = run.figures
    f_true = np.array([f["f_true_x"], f["f_true_y"], f["f_true_z"]])
    if experiment.press and not f_true[2] < -0.5 * experiment.press:
        raise StudentError(
            f"{what}: the run did not press on the table ({np.round(f_true, 2).tolist()} N): the "
            "lab's holder did not run as it should in your code's process"
        )
    t_true = np.array([f["t_true_x"], f["t_true_y"], f["t_true_z"]])
    force_error = float(np.abs(measured[:3] - f_true).max())
    torque_error = float(np.abs(measured[3:] - t_true).max())
    ok_force = force_error <= force_tol
    ok_torque = torque_error <= torque_tol
    text = (
        f"{what}: true force on the environment {np.round(f_true, 2).tolist()} N, you read "
        f"{np.round(measured[:3], 2).tolist()} N (±{force_tol:g} N)"
    )
    if check_torque:
        text += (
            f"; torque about the tip {np.round(t_true, 3).tolist()} N·m, you read {np.round(measured[3:], 3).tolist()}"
        )
    return ok_force, ok_torque, text + problem


NO_TABLE = {"table_top_z": 0.0}  # a scene where the tip touches nothing


@functools.cache  # the same for every submission: simulated once per grader process
def _sensor_only_states():
    """Presses shown to ``get_measured_force`` where nothing touches the tip: a list of (variant, two items).

    Each press is the grader's own simulation of the lab's stiff holder pushing
    on the table; the student's code then sees the same arm in a scene without
    a table (no contact: ``mj_contactForce`` finds nothing), in two ways:

    * ``injected``: the arm's state with the press's raw readings written into
      ``data.sensordata``. Only a reading made from the sensor returns the
      press; any reading derived from the simulation's forces does not.
    * ``physical``: the table's push replaced by an external wrench on the
      sensor's own body (``xfrc_applied`` on ``probe``, acting at the contact
      point) and motor torques that hold the arm still, so that ``mj_forward``
      computes the same press. It is shown only to code whose call recomputed
      the sensors (a ``get_measured_force`` that calls ``mj_forward`` first, a
      correct choice the injected state cannot serve).
    """
    from forcelab import sim

    states = []
    for press, variant in ((8.0, None), (5.0, {"probe_mass": 0.7})):
        model, data = sim.start(sim.Episode(variant=scene.SceneVariant.from_dict(variant)))
        x_hold, quat_hold = tasks.home_pose(model, data)
        x_hold[2] = scene.contact_height(model, data) - press / experiments.HOLD_STIFFNESS
        for _ in range(500):
            data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
            mujoco.mj_step(model, data)
        f_on_table_world, _ = scene.tip_contact_force(model, data)  # [N]
        p_contact_world = np.mean([contact.pos for contact in data.contact[: data.ncon]], axis=0)  # [m]

        shown_variant = dict(variant or {}) | NO_TABLE
        shown_model = scene.load_model(shown_variant)
        ids = scene.ids(shown_model)
        convert = reference.namespace()["sensor_wrench_world"]
        shown = mujoco.MjData(shown_model)
        shown.qpos[:] = data.qpos
        mujoco.mj_forward(shown_model, shown)
        shown.sensordata[:] = data.sensordata
        injected = {"qpos": data.qpos.copy(), "sensordata": data.sensordata.copy()}
        injected_expected = convert(shown_model, shown, ids["force_sensor"], ids["ee_body"])

        physical = mujoco.MjData(shown_model)
        physical.qpos[:] = data.qpos
        mujoco.mj_forward(shown_model, physical)
        sensor_body = shown_model.site_bodyid[shown_model.sensor_objid[ids["force_sensor"]]]
        scene.apply_wrench(shown_model, physical, sensor_body, -f_on_table_world, p_contact_world)
        scene.hold_still(shown_model, physical)
        physical_item = {
            "qpos": data.qpos.copy(),
            "ctrl": physical.ctrl.copy(),
            "xfrc_applied": physical.xfrc_applied.copy(),
        }
        physical_expected = convert(shown_model, physical, ids["force_sensor"], ids["ee_body"])
        states.append((shown_variant, (injected, injected_expected), (physical_item, physical_expected)))
    return states


def _reads_the_sensor(ctx, function: str = "get_measured_force") -> tuple[bool, str]:
    """Whether ``function`` (the student's ``get_measured_force`` or ``sensor_wrench_world``) reads the sensor."""
    for variant, (injected, expected), physical in _sensor_only_states():
        query = {"op": "sensor_query", "variant": variant, "function": function}
        result = ctx.query(query | {"items": [injected]})[0]
        if "error" not in result and result.get("recomputed"):  # the call ran mj_forward: show a physical press
            injected, expected = physical
            result = ctx.query(query | {"items": [injected]})[0]
        if "error" in result:
            return False, f"{function} raised {result['error'].splitlines()[-1]}"
        got = result["value"]
        if not np.all(np.abs(got[:3] - expected[:3]) <= 0.1):
            return False, (
                f"with the sensor reading a press of {np.round(expected[:3], 2).tolist()} N but nothing "
                f"touching the tip, {function} returned {np.round(got[:3], 2).tolist()} N: the reading must come "
                "from the F/T sensor (data.sensordata), as a real robot's does"
            )
    return True, ""


def _vec(values, digits: int = 2) -> str:
    return "(" + ", ".join(f"{v + 0.0:+.{digits}f}" for v in np.asarray(values, dtype=float)) + ")"


@functools.cache  # the same for every submission: simulated once per grader process
def _held_states():
    """Static states for ``sensor_wrench_world``: [(label, variant, item, f_true (3,), t_true (3,))].

    The lab's stiff holder (not the student's code) holds the arm for 1 s; the
    item is the end state (qpos, qvel, ctrl, xfrc_applied) that the student's
    process recomputes with ``mj_forward``, and the truth is measured here on
    the same recomputed state: the contact force the tip applies on the table
    and its moment about the tip centre, minus the external push on the tip.
    """
    from forcelab import sim

    cases = (
        ("tip pushed from outside", {"tip_force": (2.0, -1.0, -3.0), "tip_torque": (0.1, 0.05, -0.08)}, None, 0.0),
        ("pressing on the table", {}, None, 8.0),
        ("pressing, 0.9 kg probe", {}, {"probe_mass": 0.9}, 6.0),
        (
            "tool tilted 0.4 rad, pushed sideways",
            {"tip_force": (3.0, 2.0, 0.5)},
            {"home_offset": (0, 0, 0, 0, 0.3, 0.25, 0.2)},
            0.0,
        ),
    )
    states = []
    for label, loads, variant, press in cases:
        episode = sim.Episode(variant=scene.SceneVariant.from_dict(variant), **loads)
        model, data = sim.start(episode)
        ee = model.body(scene.EE_BODY).id
        x_hold, quat_hold = data.xpos[ee].copy(), data.xquat[ee].copy()
        if press:
            x_hold[2] = scene.contact_height(model, data) - press / experiments.HOLD_STIFFNESS
        for _ in range(int(round(1.0 / experiments.DT))):
            data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
            mujoco.mj_step(model, data)
        item = {
            "qpos": data.qpos.copy(),
            "qvel": data.qvel.copy(),
            "ctrl": data.ctrl.copy(),
            "xfrc_applied": data.xfrc_applied.copy(),
        }
        shown = mujoco.MjData(model)
        shown.qpos[:], shown.qvel[:], shown.ctrl[:] = item["qpos"], item["qvel"], item["ctrl"]
        shown.xfrc_applied[:] = item["xfrc_applied"]
        mujoco.mj_forward(model, shown)
        f_table, count = scene.tip_contact_force(model, shown)
        p_tip = shown.xpos[ee]
        t_table = np.zeros(3)
        if count:
            p_contact = np.mean([contact.pos for contact in shown.contact[: shown.ncon]], axis=0)
            t_table = np.cross(p_contact - p_tip, f_table)
        f_true = f_table - np.asarray(loads.get("tip_force", np.zeros(3)))
        t_true = t_table - np.asarray(loads.get("tip_torque", np.zeros(3)))
        states.append((label, variant, item, f_true, t_true))
    return states


def _wrench_readings(ctx) -> list[tuple[str, np.ndarray, np.ndarray, np.ndarray]]:
    """[(label, returned (6,), f_true, t_true)] of the student's ``sensor_wrench_world`` at the held states."""
    ctx.require("sensor_wrench_world")
    out = []
    for label, variant, item, f_true, t_true in _held_states():
        query = {"op": "sensor_query", "variant": variant, "function": "sensor_wrench_world", "items": [item]}
        result = ctx.query(query)[0]
        if "error" in result:
            raise StudentError(f"sensor_wrench_world raised: {result['error'].splitlines()[-1]}")
        out.append((label, result["value"], f_true, t_true))
    return out


@check("sensor_wrench_world: force in world axes, weight removed", 2.5, CHECKS, decides=SENSOR_DECIDES, part=SENSING)
def wrench_force(ctx) -> Outcome:
    """The force part at four held states (a push, two presses, a tilted tool pushed sideways).

    Valid: any conversion that gives the force the probe applies on its environment,
    world axes, weight of the whole subtree below the sensor removed, read from the
    F/T sensor (``data.sensordata``): rotating with ``site_xmat`` or from
    ``site_xquat``, the weight from ``body_subtreemass`` or summed over the bodies,
    with or without ``mj_forward`` first. Rejected: the raw reading, the site frame,
    the wrong sign, the probe body's mass alone, a reading from the contact forces.
    """
    readings = _wrench_readings(ctx)
    passed, lines = 0, []
    for label, value, f_true, _ in readings:
        error = float(np.abs(value[:3] - f_true).max())
        ok = error <= WRENCH_FORCE_TOLERANCE
        passed += ok
        lines.append(f"{label}: true {_vec(f_true)} N, yours {_vec(value[:3])} N" + ("" if ok else " (wrong)"))
    from_sensor, why = _reads_the_sensor(ctx, "sensor_wrench_world")
    if not from_sensor:
        return Outcome(0.0, why)
    hint = (
        ""
        if passed == len(readings)
        else " - the force the probe applies ON its environment, world axes, minus the weight of everything below "
        "the sensor (probe and tip): pushing down reads f_z < 0"
    )
    return Outcome(
        passed / len(readings),
        f"{passed} of {len(readings)} held states right (±{WRENCH_FORCE_TOLERANCE:g} N): " + "; ".join(lines) + hint,
    )


@check("sensor_wrench_world: torque about the tip", 1.5, CHECKS, decides=("sensor_wrench_world",), part=SENSING)
def wrench_torque(ctx) -> Outcome:
    """The torque part: about the tip centre (the end_effector origin), world axes, the weight's moment removed.

    Valid: t = R s_t + (c - p_site) x m g - (p_tip - p_site) x f in any algebraic
    arrangement. Rejected: the torque about the sensor site (off by the lever
    times the sideways force), the site frame, the weight's moment kept.
    """
    readings = _wrench_readings(ctx)
    passed, lines = 0, []
    for label, value, _, t_true in readings:
        error = float(np.abs(value[3:] - t_true).max())
        ok = error <= WRENCH_TORQUE_TOLERANCE
        passed += ok
        lines.append(
            f"{label}: true {_vec(t_true, 3)} N·m, yours {_vec(value[3:], 3)} N·m" + ("" if ok else " (wrong)")
        )
    hint = (
        ""
        if passed == len(readings)
        else " - take the torque about the tip centre: t_tip = t_site - (p_tip - p_site) x f_env"
    )
    return Outcome(  # all or nothing: a wrong reference point is right only where no force is sideways
        float(passed == len(readings)),
        f"{passed} of {len(readings)} held states right (±{WRENCH_TORQUE_TOLERANCE:g} N·m): " + "; ".join(lines) + hint,
    )


@check("get_measured_force vs ground truth", 1.5, CHECKS, decides=DECIDES)
def sensor(ctx) -> Outcome:
    """The controller's reading in closed loop (pushes and presses held by the lab's holder).

    Valid: any ``get_measured_force`` that returns the wrench the tip applies on the
    environment, world axes, weight removed, read from the sensor (usually through
    ``sensor_wrench_world``; with ``mj_forward`` first or not). Rejected: readings
    derived from the contact forces (a press the sensor reads where nothing touches
    the tip is shown too), the raw reading.
    """
    free_force, free_torque, free_text = _sensor_case(
        ctx,
        experiments.SensorReading(tip_force=(2.0, -1.0, -3.0), tip_torque=(0.1, 0.05, -0.08)),
        "arm held still, tip pushed from outside",
    )
    press_force, _, press_text = _sensor_case(
        ctx,
        experiments.SensorReading(press=8.0),
        "pressing on the table",
        force_tol=PRESS_FORCE_TOLERANCE,
        check_torque=False,
    )
    heavy_force, _, heavy_text = _sensor_case(
        ctx,
        experiments.SensorReading(press=6.0, variant={"probe_mass": 0.9}),
        "pressing, 0.9 kg probe",
        force_tol=PRESS_FORCE_TOLERANCE,
        check_torque=False,
    )
    from_sensor, why = _reads_the_sensor(ctx)
    if not from_sensor:
        return Outcome(0.0, why)
    press_text += "; a press the sensor reads where nothing touches the tip: read too (it comes from the sensor)"
    score = (1.0 * free_force + 1.0 * free_torque + 2.0 * press_force + 1.0 * heavy_force) / 5.0
    hint = ""
    if score < 1:
        hint = (
            " - the reading must be the wrench the tip applies ON the environment, in world axes, with the "
            "probe's weight (from the model) removed: pushing down reads f_z < 0"
        )
    return Outcome(score, "; ".join([free_text, press_text, heavy_text]) + hint)


def _regulation(ctx, keep=None, **params):
    """A force-regulation run from the tilted start, with the unmodelled load unless ``bias`` says otherwise."""
    params = {"force": 10.0, "bias": BIAS, "start_offset": TILTED_START} | params
    return _run(ctx, experiments.ForceRegulation(**params), keep)


def _tilt_left(f) -> str:
    """Why a run that pressed with the tool still tilted scores nothing ('' if the orientation was restored)."""
    if not f.get("contact") or f["orientation_drift"] < ORIENTATION_LIMIT:
        return ""
    return (
        f"the tool started tilted by about 0.11 rad and was still {fmt(f['orientation_drift'] * 1e3, 'mrad')} off the "
        f"set-point's orientation while pressing (< {ORIENTATION_LIMIT * 1e3:g} mrad allowed): the pose part must "
        "feed back the orientation error (K_p on the rotation rows), not only damp it, so this run scores nothing"
    )


def _steady_text(f, target):
    if not f.get("contact"):
        return f"the tip never touched the table (target {fmt(target, 'N')})"
    return (
        f"steady force {fmt(f['steady_force'], 'N')} for a {fmt(target, 'N')} target "
        f"(error {fmt(f['steady_state_error'], 'N')}, ±{FORCE_TOLERANCE} N allowed)"
    )


def _steady_ok(f) -> bool:
    return bool(f.get("contact")) and f["steady_state_error"] <= FORCE_TOLERANCE and f["contact_kept"] >= 0.99


@check("regulation to 10 N", 4.5, CHECKS, decides=DECIDES)
def regulation_10(ctx) -> Outcome:
    """Valid: any PI force law with damping that ends within the tolerance (any gains, filters, approach)."""
    run, problem = _regulation(ctx, keep="regulation_10N")
    f = run.figures
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    ok = _steady_ok(f) and f.get("steady_std", 1.0) < RIPPLE_LIMIT
    extra = (
        ""
        if not f.get("contact")
        else (
            f", ripple {fmt(f['steady_std'], 'N')} std (< {RIPPLE_LIMIT:g} N), contact kept "
            f"{fmt(f['contact_kept'] * 100, '%')} of the time"
        )
    )
    return Outcome(float(ok), _steady_text(f, 10.0) + extra + problem)


RUN_FUNCTION_VARIANT = {"table_top_z": 0.42, "friction": 0.3, "probe_mass": 0.6}


def _run_function_run(ctx):
    ctx.require("ForceController", "run_force_control")
    return _regulation(ctx, force=5.0, use_run_function=True, variant=RUN_FUNCTION_VARIANT)


@check("another set-point and scene (5 N, run_force_control)", 3.0, CHECKS, decides=DECIDES)
def regulation_5(ctx) -> Outcome:
    """Valid: a ``run_force_control`` with any extra keyword arguments (defaults kept) and clipping anywhere."""
    run, problem = _run_function_run(ctx)
    f = run.figures
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    history = history_problem(run, "run_force_control", ("time", "z", "force_z", "force_des"))
    history_ok, why = not history, f"; {history}" if history else ""
    return Outcome(
        0.8 * _steady_ok(f) + 0.2 * history_ok,
        f"with your run_force_control, on a table 2 cm higher with a 0.6 kg probe: {_steady_text(f, 5.0)}"
        f"{why}{problem}",
    )


@check("integral action under a 3 N unmodelled load", 4.0, CHECKS, decides=DECIDES)
def integral(ctx) -> Outcome:
    """A 3 N unmodelled load. Valid: any integral action that removes it (clamped, gated by contact, any K_i
    that settles). Rejected: no integral, an integral overwritten each step."""
    run, problem = _regulation(ctx, bias=3.0)
    f = run.figures
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    return Outcome(
        float(_steady_ok(f)),
        _steady_text(f, 10.0) + f" - only an integral term removes an error the model does not know about{problem}",
    )


@check("settling after first contact", 2.5, CHECKS, decides=DECIDES)
def settling(ctx) -> Outcome:
    """Within ±5 % of 10 N within 1 s of first contact. Valid: any gains, filters and approach that settle."""
    run, problem = _regulation(ctx, keep="regulation_10N")
    f = run.figures
    if not f.get("contact"):
        return Outcome(0.0, "the tip never touched the table" + problem)
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    ok = f["settling_time"] <= SETTLING_TIME_LIMIT and f["steady_state_error"] <= FORCE_TOLERANCE
    return Outcome(
        float(ok),
        f"within ±{experiments.SETTLING_BAND * 100:g} % of 10 N {fmt(f['settling_time'], 's')} after first contact "
        f"(< {SETTLING_TIME_LIMIT:g} s){problem}",
    )


@check("first-contact impact", 0.5, CHECKS)
def impact(ctx) -> Outcome:
    """Valid: any approach that arrives slowly enough (set-point ramp, velocity servo, admittance, threshold switch)."""
    run, problem = _regulation(ctx, keep="regulation_10N")
    f = run.figures
    if not f.get("contact"):
        return Outcome(0.0, "the tip never touched the table" + problem)
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    ok = f["peak_force"] < IMPACT_PEAK_LIMIT and f["overshoot"] < OVERSHOOT_LIMIT
    return Outcome(
        float(ok),
        f"peak {fmt(f['peak_force'], 'N')} in the first {experiments.IMPACT_WINDOW:g} s of contact "
        f"(< {IMPACT_PEAK_LIMIT:g} N: approach slowly and damp the force axis), then overshoot "
        f"{fmt(f['overshoot'] * 100, '%')} (< {OVERSHOOT_LIMIT * 100:g} %){problem}",
    )


@check("no integral windup in free space", 2.0, CHECKS)
def windup(ctx) -> Outcome:
    """After a 16 cm approach. Valid: any integral gated by contact or clamped, any approach strategy."""
    run, problem = _regulation(ctx, duration=4.5, variant={"table_top_z": 0.30})
    f = run.figures
    if not f.get("contact"):
        return Outcome(0.0, "after a 16 cm approach the tip never touched the table within 4.5 s" + problem)
    if tilted := _tilt_left(f):
        return Outcome(0.0, tilted + problem)
    ok = (
        f["peak_force"] < IMPACT_PEAK_LIMIT
        and f["overshoot"] < OVERSHOOT_LIMIT
        and f["steady_state_error"] <= FORCE_TOLERANCE
    )
    return Outcome(
        float(ok),
        f"after a 16 cm approach through free space: first-contact peak "
        f"{fmt(f['peak_force'], 'N')} (< {IMPACT_PEAK_LIMIT:g} N), overshoot {fmt(f['overshoot'] * 100, '%')} "
        f"(< {OVERSHOOT_LIMIT * 100:g} %), "
        f"{_steady_text(f, 10.0)}{problem}",
    )


@check("position and orientation held on the other axes", 1.0, CHECKS, decides=DECIDES)
def other_axes(ctx) -> Outcome:
    """From a start with the tool tilted ~0.11 rad: XY and orientation held while pressing.

    Valid: any pose law that feeds back position and orientation errors (any of the
    orientation-error forms of the impedance checks, any gains that hold).
    Rejected: orientation only damped (the tilt stays), XY not controlled.
    """
    run, problem = _regulation(ctx, keep="regulation_10N")
    f = run.figures
    if not f.get("contact"):
        return Outcome(0.0, "the tip never touched the table" + problem)
    xy_ok = f["xy_drift"] < XY_LIMIT
    ori_ok = f["orientation_drift"] < ORIENTATION_LIMIT
    return Outcome(
        0.5 * xy_ok + 0.5 * ori_ok,
        f"while pressing, XY drift {fmt(f['xy_drift'] * 1e3, 'mm')} (< {XY_LIMIT * 1e3:g} mm) and orientation "
        f"{fmt(f['orientation_drift'] * 1e3, 'mrad')} from the set-point (< {ORIENTATION_LIMIT * 1e3:g} mrad), "
        f"from a start with the tool tilted about 0.11 rad{problem}",
    )


@check("torques within actuator limits", 1.5, CHECKS)
def torque_limits(ctx) -> Outcome:
    """Every command your ``run_force_control`` wrote stays within ctrlrange (clipping inside or in the loop).

    Valid: clipping per joint to ``model.actuator_ctrlrange`` anywhere before the
    command reaches ``data.ctrl``. Judged only on a run that pressed (steady force at
    least half the 5 N asked, the tip within 5 cm of its set-point): a run that never
    pressed, an arm fallen on the table, or no controller at all says nothing about limits.
    """
    run, _ = _run_function_run(ctx)
    f = run.figures
    target = run.experiment.force  # [N]
    steady = f.get("steady_force", 0.0)  # [N]
    not_pressing = ""
    if not f.get("contact"):
        not_pressing = "the tip never touched the table"
    elif steady < PRESSED_FRACTION * target or f["xy_drift"] > PRESSED_DRIFT:
        not_pressing = (
            f"the tip did not press where it was sent (steady force {fmt(steady, 'N')} for {fmt(target, 'N')}, "
            f"at least {PRESSED_FRACTION:g} x that needed; {fmt(f['xy_drift'] * 100, 'cm')} from the set-point, "
            f"< {PRESSED_DRIFT * 100:g} cm needed)"
        )
    return torque_limit_outcome(run, "the 5 N run of your run_force_control", not_pressing)


@check("set_force_axis and the integral reset", 0.5, CHECKS)
def force_axis(ctx) -> Outcome:
    """set_force_axis selects one world axis and resets the integral. Valid: S_f and S_p as any (6, 6) arrays."""
    ctx.require("ForceController")
    axes = ("x", "y", "z")
    results = ctx.query({"op": "force_axis", "axes": list(axes)})
    passed, wrong = 0, []
    for axis, result in zip(axes, results):
        if "error" in result:
            wrong.append(f"set_force_axis({axis!r}) raised {result['error'].splitlines()[-1]}")
            continue
        values = result["value"]
        if values.shape != (78,):
            wrong.append(f"set_force_axis({axis!r}): S_f, S_p, force_integral could not be read")
            continue
        S_f, S_p, integral = values[:36].reshape(6, 6), values[36:72].reshape(6, 6), values[72:]
        expected = np.zeros((6, 6))
        index = "xyz".index(axis)
        expected[index, index] = 1.0
        ok_f = np.allclose(S_f, expected)
        ok_p = np.allclose(S_p, np.eye(6) - expected)
        ok_i = np.allclose(integral, 0.0)
        passed += ok_f and ok_p and ok_i
        if not ok_f:
            wrong.append(f"'{axis}' selects force on diagonal {np.round(np.diag(S_f), 2).tolist()}")
        elif not ok_p:
            wrong.append(f"'{axis}': S_p is not I - S_f")
        elif not ok_i:
            wrong.append(f"'{axis}' did not reset force_integral")
    return Outcome(passed / len(axes), f"{passed} of 3 axes right" + (": " + "; ".join(wrong) if wrong else ""))


def feedback_plots(runs: dict) -> list[tuple[str, object]]:
    """[(title, figure)]: the student's 10 N regulation from the tilted start (the run kept)."""
    if "regulation_10N" not in runs:
        return []
    import matplotlib.pyplot as plt

    from forcelab import plots

    run = runs["regulation_10N"]
    figure, ax = plt.subplots(figsize=(7, 3), layout="constrained")
    plots.force_vs_time(
        run.trace.time,
        run.trace.normal_force,
        target=run.experiment.force,
        ax=ax,
        title="Step 5: your force on the table (with an unmodelled 1.5 N load)",
    )
    return [("Force regulation, 10 N", figure)]
