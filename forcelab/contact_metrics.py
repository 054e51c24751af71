"""Ground-truth figures for the extensions: several contacts, and a force estimate against the truth.

These measure what the wrist sensor cannot see: how a push is shared between
the flat tool's feet and where the centre of pressure really is (from each
contact's force, :func:`forcelab.scene.tool_contacts`), and how a force
estimate follows the true force (its time constant).
"""

from __future__ import annotations

import numpy as np

FOOT_FORCE_MIN = 1e-6  # [N] a foot with less normal force than this is off the table


def center_of_pressure_truth(forces_world: np.ndarray, points_world: np.ndarray, origin_world) -> np.ndarray:
    """(2,) [m] the true CoP in world x, y relative to ``origin_world`` (3,), from each contact's force and point.

    forces_world (n, 3) [N], the forces the feet apply on the table; points_world
    (n, 3) [m] where they act. The CoP is the normal-force-weighted mean of the
    points; zeros when nothing touches.
    """
    forces_world = np.asarray(forces_world, dtype=float).reshape(-1, 3)
    normal = -forces_world[:, 2]  # [N] pushing down on the table: positive
    if normal.sum() <= FOOT_FORCE_MIN:
        return np.zeros(2)
    points = np.asarray(points_world, dtype=float).reshape(-1, 3)
    return (normal @ points[:, :2]) / normal.sum() - np.asarray(origin_world, dtype=float)[:2]


def foot_force_ratio(foot_normal_forces: np.ndarray) -> float:
    """Largest over smallest foot normal force [-] (inf when a foot is off the table); (4,) [N] in."""
    foot_normal_forces = np.asarray(foot_normal_forces, dtype=float)
    smallest = foot_normal_forces.min()
    return float(foot_normal_forces.max() / smallest) if smallest > FOOT_FORCE_MIN else float("inf")


def first_order_time_constant(time: np.ndarray, response: np.ndarray, step_time: float) -> float:
    """Time constant [s] of a first-order rise after a step at ``step_time`` [s], fitted from 10 % to 90 %.

    ``response`` (N,) starts at ~0 before the step and settles at the mean of
    its last 10 % of samples. ln(1 - y / y_final) is fitted by a line against
    time over the 10-90 % part of the rise; a pure delay (the one control step
    an estimate needs to see a new torque) shifts that line, not its slope.
    """
    time, response = np.asarray(time, dtype=float), np.asarray(response, dtype=float)
    after = time >= step_time
    final = response[-max(1, len(response) // 10) :].mean()
    if abs(final) < 1e-12:
        return float("inf")
    fraction = response / final
    rising = after & (fraction > 0.1) & (fraction < 0.9)
    first_settled = np.flatnonzero(after & (fraction >= 0.9))
    if first_settled.size:
        rising &= time < time[first_settled[0]]
    if rising.sum() < 2:
        return float("nan")
    slope = np.polyfit(time[rising], np.log(1.0 - fraction[rising]), 1)[0]
    return float(-1.0 / slope) if slope < 0 else float("inf")
