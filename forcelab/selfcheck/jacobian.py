"""Public self-checks of ``compute_jacobian`` (notebook 02).

The Jacobian a student returns is compared with finite differences of the
body's pose: perturb one joint at a time, recompute the kinematics, and see
how far (and how much) the body origin moves and turns. That needs no
Jacobian function at all, so it cannot share a mistake with the student's.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from forcelab import scene
from forcelab.selfcheck._common import Report, as_float_array, stop_if_not_implemented

# Postures [rad] added to the home keyframe: one generic posture, the wrist and elbow turned.
OTHER_POSTURE = (0.35, 0.25, -0.3, 0.4, 0.6, -0.35, 0.9)
TOLERANCE = 1e-5  # [m/rad] or [-]: finite differences are good to ~1e-9 here
_FD_STEP = 1e-6  # [rad]


@functools.lru_cache(maxsize=1)
def _model() -> mujoco.MjModel:
    return scene.load_model()


def posture(qpos_offset=None, model: mujoco.MjModel | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A fresh ``data`` at home (+ ``qpos_offset`` [rad]), at rest, ``mj_forward`` done."""
    model = model or _model()
    data = mujoco.MjData(model)
    scene.reset_home(model, data, qpos_offset)
    return model, data


def finite_difference_jacobian(model: mujoco.MjModel, data: mujoco.MjData, body_id: int) -> np.ndarray:
    """(6, nv) Jacobian of the body origin by central differences: rows 0-2 linear, 3-5 angular, world axes.

    Each column is the velocity of the body origin (and the body's angular
    velocity) when one joint turns at 1 rad/s. ``data`` is not changed.
    Works for the hinge joints of this arm (qpos and qvel line up).
    """
    scratch = mujoco.MjData(model)
    jacobian = np.zeros((6, model.nv))
    for i in range(model.nv):
        poses = []
        for sign in (1.0, -1.0):
            scratch.qpos[:] = data.qpos
            scratch.qpos[i] += sign * _FD_STEP
            mujoco.mj_kinematics(model, scratch)
            poses.append((scratch.xpos[body_id].copy(), scratch.xmat[body_id].reshape(3, 3).copy()))
        (p_plus, R_plus), (p_minus, R_minus) = poses
        jacobian[:3, i] = (p_plus - p_minus) / (2 * _FD_STEP)
        spin = (R_plus - R_minus) / (2 * _FD_STEP) @ data.xmat[body_id].reshape(3, 3).T  # = skew(omega)
        jacobian[3:, i] = 0.5 * np.array([spin[2, 1] - spin[1, 2], spin[0, 2] - spin[2, 0], spin[1, 0] - spin[0, 1]])
    return jacobian


def _point_jacobian(model, data, body_id, point_world) -> np.ndarray:
    """(3, nv) linear Jacobian of a point fixed to the body, by finite differences (for diagnosis)."""
    scratch = mujoco.MjData(model)
    offset_body = data.xmat[body_id].reshape(3, 3).T @ (np.asarray(point_world) - data.xpos[body_id])
    jacobian = np.zeros((3, model.nv))
    for i in range(model.nv):
        points = []
        for sign in (1.0, -1.0):
            scratch.qpos[:] = data.qpos
            scratch.qpos[i] += sign * _FD_STEP
            mujoco.mj_kinematics(model, scratch)
            points.append(scratch.xpos[body_id] + scratch.xmat[body_id].reshape(3, 3) @ offset_body)
        jacobian[:, i] = (points[0] - points[1]) / (2 * _FD_STEP)
    return jacobian


def _close(a, b) -> bool:
    return bool(np.max(np.abs(np.asarray(a) - np.asarray(b))) < TOLERANCE)


def _call(compute_jacobian, model, data, body_id) -> np.ndarray:
    J = np.asarray(compute_jacobian(model, data, body_id), dtype=float)
    if J.shape == (model.nv, 6):
        raise ValueError(f"returned shape {J.shape}: that is J transposed, expected (6, nv) = (6, {model.nv})")
    return as_float_array(J, (6, model.nv), "the Jacobian")


def _check_shape(compute_jacobian):
    model, data = posture()
    J = np.asarray(compute_jacobian(model, data, model.body(scene.EE_BODY).id))
    if J.shape == (6, model.nv):
        if not np.all(np.isfinite(J.astype(float))):
            return False, "the Jacobian contains NaN or inf"
        return True, ""
    hint = {
        (model.nv, 6): "that is J transposed",
        (3, model.nv): "that is only one half: stack the linear rows (0-2) over the angular rows (3-5)",
    }.get(J.shape, "one row per task coordinate (3 linear + 3 angular), one column per joint velocity")
    return False, f"returned shape {J.shape}, expected (6, nv) = (6, {model.nv}): {hint}"


def _diagnose_linear(J, J_true, model, data, body_id) -> str:
    if _close(J[:3], J_true[3:]):
        return "rows 0-2 hold the angular part: put the linear rows first, then the angular rows"
    if _close(J[:3], -J_true[:3]):
        return "rows 0-2 have the wrong sign"
    if _close(J[:3], _point_jacobian(model, data, body_id, data.xipos[body_id])):
        return "rows 0-2 are the velocity of the body's centre of mass, not of its origin"
    for other in range(1, model.nbody):
        if other == body_id or model.body_weldid[other] == 0:  # same body, or fixed to the world (J = 0)
            continue
        if _close(J[:3], _point_jacobian(model, data, other, data.xpos[other])):
            return f"rows 0-2 are the Jacobian of body {model.body(other).name!r}, not of the body_id you were given"
    if _close(J[:3], data.xmat[body_id].reshape(3, 3).T @ J_true[:3]):
        return "rows 0-2 are in the body's axes: the lab uses world axes"
    return "rows 0-2 do not predict how the body origin moves (checked against finite differences)"


def _diagnose_angular(J, J_true, data, body_id) -> str:
    if _close(J[3:], J_true[:3]):
        return "rows 3-5 hold the linear part: put the angular rows last"
    if _close(J[3:], -J_true[3:]):
        return "rows 3-5 have the wrong sign"
    if _close(J[3:], data.xmat[body_id].reshape(3, 3).T @ J_true[3:]):
        return "rows 3-5 are in the body's axes: the lab uses world axes"
    return "rows 3-5 do not predict how the body turns (checked against finite differences)"


def _check_rows(compute_jacobian, qpos_offset, rows: str, body_name: str = scene.EE_BODY):
    model, data = posture(qpos_offset)
    body_id = model.body(body_name).id
    J = _call(compute_jacobian, model, data, body_id)
    J_true = finite_difference_jacobian(model, data, body_id)
    worst = float(np.max(np.abs(J - J_true)[:3] if rows == "linear" else np.abs(J - J_true)[3:]))
    if worst < TOLERANCE:
        return True, ""
    joint = int(np.argmax(np.max(np.abs(J - J_true)[:3] if rows == "linear" else np.abs(J - J_true)[3:], axis=0)))
    if rows == "linear":
        hint = _diagnose_linear(J, J_true, model, data, body_id)
        unit = "m/s per rad/s"
        what = f"turning joint{joint + 1} at 1 rad/s moves the {body_name} origin at {J_true[:3, joint].round(4)} m/s"
        yours = J[:3, joint].round(4)
    else:
        hint = _diagnose_angular(J, J_true, data, body_id)
        unit = "rad/s per rad/s"
        what = f"turning joint{joint + 1} at 1 rad/s turns {body_name} at {J_true[3:, joint].round(4)} rad/s"
        yours = J[3:, joint].round(4)
    return False, f"{what} (world axes); your column gives {yours} ({unit}): {hint}"


def _check_fresh(compute_jacobian):
    """The function reads the posture in ``data`` now, not one it saw earlier."""
    model, data = posture()
    body_id = model.body(scene.EE_BODY).id
    J_home = _call(compute_jacobian, model, data, body_id).copy()
    data.qpos[:] += np.asarray(OTHER_POSTURE)
    mujoco.mj_forward(model, data)
    J_other = _call(compute_jacobian, model, data, body_id)
    if _close(J_other, J_home):
        return False, "the Jacobian did not change when the arm moved: compute it from the current data every call"
    if not _close(J_other, finite_difference_jacobian(model, data, body_id)):
        return False, "after the arm moved (mj_forward done), the Jacobian no longer matches the motion of the tip"
    return True, ""


def run_all(compute_jacobian) -> None:
    """All public checks of ``compute_jacobian(model, data, body_id) -> (6, nv)``; raises SelfCheckFailed on failure."""
    stop_if_not_implemented(lambda: compute_jacobian(*posture(), _model().body(scene.EE_BODY).id), "compute_jacobian")
    report = Report("Self-checks of compute_jacobian")
    report.run("shape (6, nv), finite", lambda: _check_shape(compute_jacobian))
    report.run(
        "rows 0-2: tip velocity per joint velocity, at home", lambda: _check_rows(compute_jacobian, None, "linear")
    )
    report.run(
        "rows 3-5: angular velocity, world axes, at home", lambda: _check_rows(compute_jacobian, None, "angular")
    )
    report.run("rows 0-2 at another posture", lambda: _check_rows(compute_jacobian, OTHER_POSTURE, "linear"))
    report.run("rows 3-5 at another posture", lambda: _check_rows(compute_jacobian, OTHER_POSTURE, "angular"))
    report.run(
        "uses body_id (Jacobian of link4's origin)",
        lambda: _check_rows(compute_jacobian, OTHER_POSTURE, "linear", body_name="link4"),
    )
    report.run("follows the arm when it moves", lambda: _check_fresh(compute_jacobian))
    report.finish()
