"""Physical figures of a run, computed from a :class:`forcelab.sim.Trace` (ground truth).

The notebooks, the reference benchmark and the grader all measure with
these functions, so a student sees exactly the quantity they are scored on.
"""

from __future__ import annotations

import numpy as np

from forcelab.sim import Trace

CONTACT_FORCE_MIN = 1e-6  # [N] a contact with less normal force than this does not count


def in_contact(trace: Trace) -> np.ndarray:
    """(N,) bool: the tip touches the table with a positive normal force."""
    return (trace.n_contacts > 0) & (trace.normal_force > CONTACT_FORCE_MIN)


def first_contact_index(trace: Trace, start: int = 0) -> int | None:
    """Index of the first step at or after ``start`` in contact, or None."""
    hits = np.flatnonzero(in_contact(trace)[start:])
    return int(hits[0]) + start if hits.size else None


def contact_kept_fraction(trace: Trace, start: int) -> float:
    """Fraction [0, 1] of the samples from ``start`` to the end that are in contact."""
    window = in_contact(trace)[start:]
    return float(window.mean()) if window.size else 0.0


def window_from_end(trace: Trace, seconds: float) -> slice:
    """The last ``seconds`` of the trace."""
    dt = float(np.median(np.diff(trace.time))) if len(trace) > 1 else 0.002
    return slice(max(0, len(trace) - max(1, int(round(seconds / dt)))), len(trace))


def steady_normal_force(trace: Trace, seconds: float = 0.5) -> tuple[float, float]:
    """Mean and standard deviation [N] of the normal force over the last ``seconds``."""
    force = trace.normal_force[window_from_end(trace, seconds)]
    return float(force.mean()), float(force.std())


def peak_normal_force(trace: Trace, start: int = 0, stop: int | None = None) -> float:
    """Largest normal force [N] between ``start`` and ``stop``."""
    force = trace.normal_force[start:stop]
    return float(force.max()) if force.size else 0.0


def settling_time(trace: Trace, target: float, tolerance: float, start: int) -> float:
    """Seconds after ``start`` until the normal force stays within ``target ± tolerance`` [N] to the end.

    ``inf`` if it never settles.
    """
    force = trace.normal_force[start:]
    outside = np.flatnonzero(np.abs(force - target) > tolerance)
    if not force.size or (outside.size and outside[-1] == force.size - 1):
        return float("inf")
    settled_at = start + (outside[-1] + 1 if outside.size else 0)
    return float(trace.time[settled_at] - trace.time[start])


def rotation_angle(quat_a: np.ndarray, quat_b: np.ndarray) -> np.ndarray:
    """Angle [rad] of the rotation between unit quaternions (..., 4) (sign-insensitive)."""
    dot = np.abs(np.sum(np.asarray(quat_a) * np.asarray(quat_b), axis=-1))
    return 2.0 * np.arccos(np.clip(dot, 0.0, 1.0))


def rotation_vector(quat_from, quat_to) -> np.ndarray:
    """(3,) [rad] world-axes rotation vector that turns ``quat_from`` into ``quat_to`` (the short way round)."""
    import mujoco

    local = np.zeros(3)
    mujoco.mju_subQuat(local, np.asarray(quat_to, float), np.asarray(quat_from, float))  # in quat_from's frame
    R_from = np.zeros(9)
    mujoco.mju_quat2Mat(R_from, np.asarray(quat_from, float))
    return R_from.reshape(3, 3) @ local


def position_error(trace: Trace, x_ref, axes=(0, 1, 2), rows: slice = slice(None)) -> np.ndarray:
    """(N,) [m] distance from ``x_ref`` over the given world axes."""
    axes = list(axes)
    diff = trace.tip_pos[rows][:, axes] - np.asarray(x_ref, dtype=float)[axes]
    return np.linalg.norm(diff, axis=1)


def orientation_drift(trace: Trace, quat_ref, rows: slice = slice(None)) -> np.ndarray:
    """(N,) [rad] rotation angle between the tip's orientation and ``quat_ref``."""
    return rotation_angle(trace.tip_quat[rows], np.asarray(quat_ref, dtype=float))


def radial_error(trace: Trace, center_xy, radius: float, rows: slice = slice(None)) -> np.ndarray:
    """(N,) [m] signed distance of the tip from a circle in the XY plane (outside > 0)."""
    xy = trace.tip_pos[rows][:, :2] - np.asarray(center_xy, dtype=float)[:2]
    return np.linalg.norm(xy, axis=1) - radius


def angle_swept(trace: Trace, center_xy, rows: slice = slice(None)) -> float:
    """Total angle [rad] the tip travels round ``center_xy`` (unwrapped, absolute)."""
    xy = trace.tip_pos[rows][:, :2] - np.asarray(center_xy, dtype=float)[:2]
    if len(xy) < 2:
        return 0.0
    theta = np.unwrap(np.arctan2(xy[:, 1], xy[:, 0]))
    return float(abs(theta[-1] - theta[0]))


def angle_swept_in_contact(trace: Trace, center_xy, rows: slice = slice(None)) -> float:
    """Angle [rad] the tip travels round ``center_xy`` while touching the table (steps in the air count nothing)."""
    xy = trace.tip_pos[rows][:, :2] - np.asarray(center_xy, dtype=float)[:2]
    touching = in_contact(trace)[rows]
    if len(xy) < 2:
        return 0.0
    step = np.diff(np.unwrap(np.arctan2(xy[:, 1], xy[:, 0])))
    return float(abs(np.sum(step[touching[1:] & touching[:-1]])))


def torque_limit_excess(trace: Trace, ctrlrange: np.ndarray) -> float:
    """Largest amount [N·m] by which a requested torque exceeded its actuator's ``ctrlrange`` (0 if never)."""
    if not len(trace):
        return 0.0
    lo, hi = np.asarray(ctrlrange, dtype=float).T
    requested = trace.ctrl_requested
    with np.errstate(invalid="ignore"):
        excess = np.maximum(requested - hi, lo - requested)
    excess = np.where(np.isfinite(excess), excess, np.inf)
    return float(max(0.0, excess.max()))


def nullspace_posture_error(model, qpos, q_ref, body: str = "end_effector") -> float:
    """|n . (q - q_ref)| [rad]: the part of the posture error the task cannot see (n: nullspace of J(q)).

    For a 7-joint arm with a 6-D task, J (6, 7) has a one-dimensional nullspace
    (the elbow's self-motion). A posture term that pulls towards ``q_ref``
    drives this component to zero whatever the tip is doing.
    """
    import mujoco

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, jac_rot, model.body(body).id)
    _, _, vt = np.linalg.svd(np.vstack([jac_pos, jac_rot]))
    return float(abs(vt[-1] @ (np.asarray(qpos, dtype=float) - np.asarray(q_ref, dtype=float))))
