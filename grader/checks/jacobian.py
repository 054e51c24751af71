"""Jacobian computation (15 points): the student's compute_jacobian against finite differences of the body pose.

Not against ``mj_jacBody``: a finite-difference Jacobian is independent of
how the student computed theirs, and catches a Jacobian taken at the wrong
point, with rows swapped, with angular rows in the body frame or missing.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import scene
from grader.runner import Outcome, StudentError, check, fmt

CHECKS: list = []
TOLERANCE = 1e-4  # finite differences (central, 1e-6 rad) agree with the exact Jacobian to ~1e-9; a bug is > 1e-2
FD_STEP = 1e-6  # [rad]
SEED = 7
DECIDES = ("compute_jacobian",)  # a failed check here grades the later criteria with the lab text's Jacobian


def configurations(count: int, seed: int = SEED) -> np.ndarray:
    """(count, nq) [rad] postures: home, then random ones within the joint ranges (fixed seed: deterministic)."""
    model = scene.load_model()
    rng = np.random.default_rng(seed)
    home = model.key(scene.HOME_KEY).qpos.copy()
    lo, hi = model.jnt_range.T
    postures = [home]
    for _ in range(count - 1):
        postures.append(np.clip(home + rng.uniform(-0.6, 0.6, size=model.nq), lo + 0.05, hi - 0.05))
    return np.array(postures)


def finite_difference_jacobian(model, qpos, body: str) -> np.ndarray:
    """(6, nv) Jacobian of the body origin from finite differences of its position and orientation (world)."""
    data = mujoco.MjData(model)
    body_id = model.body(body).id

    def pose(q):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return data.xpos[body_id].copy(), data.xmat[body_id].reshape(3, 3).copy()

    J = np.zeros((6, model.nv))
    for i in range(model.nv):
        dq = np.zeros(model.nq)
        dq[i] = FD_STEP
        p_plus, R_plus = pose(qpos + dq)
        p_minus, R_minus = pose(qpos - dq)
        J[:3, i] = (p_plus - p_minus) / (2 * FD_STEP)
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (R_plus @ R_minus.T).ravel())
        rotvec = np.zeros(3)
        mujoco.mju_quat2Vel(rotvec, quat, 1.0)
        J[3:, i] = rotvec / (2 * FD_STEP)
    return J


def _student_jacobians(ctx, items):
    ctx.require("compute_jacobian")
    return ctx.query({"op": "jacobian", "items": [{"qpos": q, "body": b} for q, b in items]})


def _compare(ctx, bodies: tuple[str, ...], postures: np.ndarray, rows: slice, what: str) -> Outcome:
    model = scene.load_model()
    items = [(q, body) for body in bodies for q in postures]
    results = _student_jacobians(ctx, items)
    passed, worst, reason = 0, 0.0, ""
    for (q, body), result in zip(items, results):
        if "error" in result:
            reason = reason or f"compute_jacobian raised: {result['error'].splitlines()[-1]}"
            continue
        J = np.asarray(result["value"], dtype=float)
        if J.shape != (6, model.nv):
            reason = reason or f"compute_jacobian returned shape {J.shape}, expected (6, {model.nv})"
            continue
        error = np.abs(J[rows] - finite_difference_jacobian(model, q, body)[rows]).max()
        if not np.isfinite(error):
            error = np.inf
            reason = reason or "compute_jacobian returned NaN or inf"
        worst = max(worst, error)
        passed += bool(error < TOLERANCE)
    total = len(items)
    message = (
        f"{what}: {passed} of {total} postures match finite differences of the body pose "
        f"(largest error {fmt(worst)}, {TOLERANCE:g} allowed)"
    )
    return Outcome(passed / total, message + (f"; {reason}" if reason else ""))


@check("shape (6, nv)", 1.0, CHECKS, decides=DECIDES)
def shape(ctx) -> Outcome:
    """The Jacobian at home has shape (6, nv) and is finite. Valid: any array-like (list, matrix, stacked rows)."""
    model = scene.load_model()
    result = _student_jacobians(ctx, [(model.key(scene.HOME_KEY).qpos, scene.EE_BODY)])[0]
    if "error" in result:
        raise StudentError(f"compute_jacobian raised: {result['error'].splitlines()[-1]}")
    J = np.asarray(result["value"])
    ok = J.shape == (6, model.nv) and np.all(np.isfinite(J))
    return Outcome(
        float(ok),
        f"compute_jacobian at home returned shape {J.shape}"
        + ("" if ok else f", expected (6, {model.nv}) finite numbers"),
    )


@check("linear rows at the tip", 4.5, CHECKS, decides=DECIDES)
def linear_rows(ctx) -> Outcome:
    """Rows 0-2 at the tip against finite differences. Valid: mj_jacBody, mj_jac at xpos, mj_jacSite at a site at
    the tip, a hand-written geometric Jacobian: any that gives the tip-centre velocity in world axes."""
    return _compare(ctx, (scene.EE_BODY,), configurations(4), slice(0, 3), "linear rows (0-2) at end_effector")


@check("angular rows at the tip", 4.5, CHECKS, decides=DECIDES)
def angular_rows(ctx) -> Outcome:
    """Rows 3-5 (world axes). Valid: any form giving the angular velocity in world axes (not body axes)."""
    return _compare(
        ctx, (scene.EE_BODY,), configurations(4), slice(3, 6), "angular rows (3-5, world axes) at end_effector"
    )


@check("other bodies (all rows)", 5.0, CHECKS, decides=DECIDES)
def other_bodies(ctx) -> Outcome:
    """All rows at link4 and link6: the function must use ``body_id``, not always the tip."""
    return _compare(
        ctx,
        ("link4", "link6"),
        configurations(3, seed=SEED + 1),
        slice(0, 6),
        "all six rows at the bodies link4 and link6",
    )
