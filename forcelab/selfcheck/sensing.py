"""Public self-checks of ``sensor_wrench_world`` (notebook 01).

Most checks put the arm in a *static* state with a known load on the tip:
``scene.apply_tip_wrench`` pushes, and the motors hold the arm exactly still
(zero joint acceleration), so the probe applies on its environment exactly
minus the push. One check presses on the table in simulation and compares
with MuJoCo's contact force.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import experiments, scene
from forcelab.selfcheck._common import Report, as_float_array, stop_if_not_implemented
from forcelab.selfcheck.jacobian import OTHER_POSTURE, posture

FORCE_TOLERANCE = 0.02  # [N] static states: a correct conversion is exact to ~1e-9 N
TORQUE_TOLERANCE = 0.002  # [N·m]
PRESS = 8.0  # [N] about how hard the contact check presses on the table
_PRESS_DURATION = 0.6  # [s]


def _static_load(qpos_offset=None, force_world=(0.0, 0.0, 0.0), torque_world=(0.0, 0.0, 0.0)):
    """``data`` at rest at home (+ offset) with a wrench at the tip centre, held still by the motors."""
    model, data = posture(qpos_offset)
    scene.apply_tip_wrench(model, data, force_world, torque_world)
    scene.hold_still(model, data)
    if np.max(np.abs(data.qacc)) > 1e-6:  # the motors could not hold the load: the check itself is broken
        raise RuntimeError("self-check set-up error: the arm is not static")
    return model, data


def _wrench(sensor_wrench_world, model, data) -> np.ndarray:
    ids = scene.ids(model)
    value = sensor_wrench_world(model, data, ids["force_sensor"], ids["ee_body"])
    return as_float_array(value, (6,), "sensor_wrench_world(...)")


def _fmt(vector) -> str:
    return "(" + ", ".join(f"{v:+.2f}" for v in np.asarray(vector, dtype=float)) + ")"


def _force_hint(f_returned, model, data) -> str:
    """Name the usual mistake whose result matches ``f_returned`` (empty if none does)."""
    ids = scene.ids(model)
    site, probe = ids["sensor_site"], ids["probe_body"]
    adr = model.sensor_adr[ids["force_sensor"]]
    s_site = data.sensordata[adr : adr + 3]
    R = data.site_xmat[site].reshape(3, 3)
    g = model.opt.gravity
    m_subtree = model.body_subtreemass[probe]
    m_body = model.body_mass[probe]
    candidates = [
        (s_site, "that is the raw reading, in the sensor's own frame: rotate it to world axes and remove the weight"),
        (
            R @ s_site,
            f"that still contains the probe's weight ({m_subtree * abs(g[2]):.2f} N): did you remove the probe weight?",
        ),
        (s_site + m_subtree * g, "that is in the sensor frame: rotate with the site's orientation (data.site_xmat)"),
        (R.T @ s_site + m_subtree * g, "the rotation goes the wrong way: the site's R maps site axes to world axes"),
        (
            R @ s_site + m_body * g,
            f"only the probe body's own mass is removed ({m_body:g} kg): the tip below it weighs too; "
            "use the mass of the whole subtree below the sensor",
        ),
        (
            -(R @ s_site) - m_subtree * g,
            "the sign is flipped: the sensor gives the force ON the probe; you need the force the probe applies",
        ),
        (-(R @ s_site), "the sign is flipped and the weight is still in"),
    ]
    for candidate, hint in candidates:
        if np.max(np.abs(f_returned - candidate)) < FORCE_TOLERANCE:
            return hint
    return ""


def _compare(returned, expected, tolerance, what, hint="") -> tuple[bool, str]:
    if np.max(np.abs(returned - expected)) < tolerance:
        return True, ""
    message = f"{what} should read {_fmt(expected)}; you returned {_fmt(returned)}"
    return False, message + (f": {hint}" if hint else "")


def _check_shape(sensor_wrench_world):
    model, data = posture()
    _wrench(sensor_wrench_world, model, data)
    return True, ""


def _check_free_air(sensor_wrench_world, qpos_offset):
    model, data = _static_load(qpos_offset)
    wrench = _wrench(sensor_wrench_world, model, data)
    ok, message = _compare(
        wrench[:3],
        np.zeros(3),
        FORCE_TOLERANCE,
        "in free air nothing touches the probe, so the force it applies on its environment",
        _force_hint(wrench[:3], model, data),
    )
    if not ok:
        return ok, message + " [N, world axes]"
    return _compare(
        wrench[3:],
        np.zeros(3),
        TORQUE_TOLERANCE,
        "in free air the torque",
        "the weight also has a moment about the sensor site (its centre of mass is not on the site)",
    )


def _check_push(sensor_wrench_world, qpos_offset, force_world, what):
    model, data = _static_load(qpos_offset, force_world=force_world)
    wrench = _wrench(sensor_wrench_world, model, data)
    ok, message = _compare(
        wrench[:3], -np.asarray(force_world), FORCE_TOLERANCE, what, _force_hint(wrench[:3], model, data)
    )
    return ok, message + (" [N, world axes]" if not ok else "")


def _check_pure_force_torque(sensor_wrench_world):
    """A force through the tip centre has no moment about it."""
    force_world = np.array([1.5, -1.0, 3.0])
    model, data = _static_load(OTHER_POSTURE, force_world=force_world)
    wrench = _wrench(sensor_wrench_world, model, data)
    ids = scene.ids(model)
    lever = data.xpos[ids["ee_body"]] - data.site_xpos[ids["sensor_site"]]
    hint = ""
    if np.max(np.abs(wrench[3:] - np.cross(lever, -force_world))) < TORQUE_TOLERANCE:
        hint = "that is the torque about the sensor site: move it to the end_effector origin (the tip centre)"
    ok, message = _compare(
        wrench[3:],
        np.zeros(3),
        TORQUE_TOLERANCE,
        f"a force {_fmt(force_world)} N through the tip centre: the torque",
        hint,
    )
    return ok, message + (" [N·m about the tip]" if not ok else "")


def _check_torque(sensor_wrench_world):
    torque_world = np.array([0.1, -0.2, 0.05])
    model, data = _static_load(OTHER_POSTURE, torque_world=torque_world)
    wrench = _wrench(sensor_wrench_world, model, data)
    ok, message = _compare(
        wrench[3:],
        -torque_world,
        TORQUE_TOLERANCE,
        f"an external torque {_fmt(torque_world)} N·m on the tip: the probe resists it, so the torque",
        "the torque must be rotated to world axes like the force, with the weight's moment removed",
    )
    if ok:
        ok, message = _compare(
            wrench[:3],
            np.zeros(3),
            FORCE_TOLERANCE,
            "a pure torque on the tip: the force",
            _force_hint(wrench[:3], model, data),
        )
    return ok, message + (" [world axes]" if not ok else "")


def _check_press(sensor_wrench_world):
    """Press on the table in simulation (the lab's own stiff hold) and compare with the contact force."""
    model, data = posture()
    ids = scene.ids(model)
    x_hold, quat_hold = data.xpos[ids["ee_body"]].copy(), data.xquat[ids["ee_body"]].copy()
    x_hold[2] = scene.contact_height(model, data) - PRESS / experiments.HOLD_STIFFNESS
    for _ in range(int(round(_PRESS_DURATION / model.opt.timestep))):
        data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    f_true, contacts = scene.tip_contact_force(model, data)
    if contacts == 0:
        raise RuntimeError("self-check set-up error: the tip is not on the table")
    wrench = _wrench(sensor_wrench_world, model, data)
    press = -f_true[2]
    if wrench[2] >= 0:
        hint = _force_hint(wrench[:3], model, data)
        return False, (
            f"pressing down on the table with {press:.1f} N should read f_z = {f_true[2]:+.2f} N in world axes; "
            f"you returned {wrench[2]:+.2f} N" + (f": {hint}" if hint else "")
        )
    return _compare(
        wrench[:3],
        f_true,
        0.1 + 0.02 * press,
        f"pressing on the table (MuJoCo's contact force: {press:.1f} N down), the force",
        _force_hint(wrench[:3], model, data),
    )


def run_all(sensor_wrench_world) -> None:
    """All public checks of ``sensor_wrench_world(model, data, sensor_id, ee_body_id) -> (6,)``.

    Prints one line per check; raises :class:`SelfCheckFailed` if any fails.
    """
    fn = sensor_wrench_world
    stop_if_not_implemented(lambda: _wrench(fn, *posture()), "sensor_wrench_world")
    report = Report("Self-checks of sensor_wrench_world")
    report.run("returns 6 finite numbers", lambda: _check_shape(fn))
    report.run("free air reads zero (probe weight removed), at home", lambda: _check_free_air(fn, None))
    report.run("free air reads zero, wrist turned", lambda: _check_free_air(fn, OTHER_POSTURE))
    report.run(
        "pushing down with 3 N reads f_z = -3 N (static, at home)",
        lambda: _check_push(
            fn,
            None,
            (0.0, 0.0, 3.0),
            "the tip pushing down with 3 N (the table pushes back up with 3 N): the force",
        ),
    )
    report.run(
        "an external push reads its negative, world axes, wrist turned",
        lambda: _check_push(
            fn, OTHER_POSTURE, (1.5, -1.0, 3.0), "a push (+1.50, -1.00, +3.00) N on the tip: the force"
        ),
    )
    report.run("torque is about the tip: a force through it gives none", lambda: _check_pure_force_torque(fn))
    report.run("an external torque on the tip reads its negative", lambda: _check_torque(fn))
    report.run("pressing on the table reads f_z < 0, as MuJoCo's contact force", lambda: _check_press(fn))
    report.finish()
