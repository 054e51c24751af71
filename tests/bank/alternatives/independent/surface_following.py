"""Surface following: slide the tip along an XY path on the table while pressing (Lab 07-02, Step 6).

An independent solution. World axes, SI units. It only uses the force
controller's public interface (``compute_torques``, ``get_measured_force``,
``model``, ``data``, ``ee_body_id``), so it works with any ``ForceController``
that follows the lab's API.

How it runs:

1. CONTACT: the set-point is the first waypoint on the surface; the force
   controller's own guarded approach makes contact. We wait until the
   measured normal force has stayed within ``SETTLE_TOLERANCE`` of the target
   for ``SETTLE_TIME`` (at most ``CONTACT_TIMEOUT``).
2. SLIDE: the XY set-point moves CONTINUOUSLY along the polyline of
   waypoints at ``SLIDE_SPEED`` with a smooth (cosine) speed-up and
   slow-down, instead of jumping from waypoint to waypoint; the chord of a
   50-point circle is 0.1 mm inside the arc.
3. DWELL: the set-point rests on the last waypoint for ``DWELL_TIME``.

The height set-point is the contact height looked up from the model: top of
the ``table`` geom plus the radius of the tip's sphere (the ``end_effector``
origin is the sphere's centre).
"""

from __future__ import annotations

import mujoco
import numpy as np

TABLE_GEOM = "table"
TIP_GEOM = "tip"

SLIDE_SPEED = 0.05  # [m/s] set-point speed along the path
SLIDE_RAMP_TIME = 0.3  # [s] cosine speed-up at the start and slow-down at the end
SETTLE_TOLERANCE = 0.05  # [-] contact is "established" within this fraction of F_normal ...
SETTLE_TIME = 0.15  # [s] ... held this long
CONTACT_TIMEOUT = 4.0  # [s] give up waiting and slide anyway
DWELL_TIME = 0.2  # [s] on the last waypoint


def contact_height(model, data, ee_body_id):
    """World z [m] of the end-effector origin when its spherical tip rests on the table top.

    Table top: highest point of the ``table`` box (centre + half-extents
    projected on world z); tip radius: the ``tip`` sphere, or the first sphere
    geom of the end-effector body.
    """
    table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TABLE_GEOM)
    R_table = data.geom_xmat[table].reshape(3, 3)
    top_z = float(data.geom_xpos[table][2] + np.abs(R_table[2, :]) @ model.geom_size[table])
    tip = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TIP_GEOM)
    if tip < 0:
        spheres = [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == ee_body_id and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        ]
        tip = spheres[0]
    return top_z + float(model.geom_size[tip][0])


def _path_sampler(points_xy):
    """Arc-length parametrisation of the XY polyline: (length [m], function s -> (2,) point)."""
    points_xy = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    seg = np.linalg.norm(np.diff(points_xy, axis=0), axis=1)
    cumulative = np.concatenate([[0.0], np.cumsum(seg)])

    def at(s):
        s = min(max(s, 0.0), cumulative[-1])
        i = int(np.clip(np.searchsorted(cumulative, s, side="right") - 1, 0, max(len(seg) - 1, 0)))
        if not len(seg) or seg[i] == 0.0:
            return points_xy[min(i, len(points_xy) - 1)].copy()
        return points_xy[i] + (s - cumulative[i]) / seg[i] * (points_xy[i + 1] - points_xy[i])

    return float(cumulative[-1]), at


def _arc_length_profile(length, speed, ramp, t):
    """Distance [m] along the path at time ``t`` [s] for a trapezoid-like speed profile with cosine ramps."""
    if length <= 0.0:
        return 0.0
    ramp = min(ramp, 0.5 * length / speed)  # short paths: the ramps meet
    cruise = length / speed - ramp  # [s] duration at full speed (the two half-ramps cover one ramp of travel)
    total = cruise + ramp

    def ramp_distance(tau):  # distance covered during a speed-up of tau seconds
        return speed * (tau - ramp / np.pi * np.sin(np.pi * tau / ramp)) / 2.0

    if t <= 0.0:
        return 0.0
    if t < ramp:
        return ramp_distance(t)
    if t < total:
        return ramp_distance(ramp) + speed * (t - ramp)
    if t < total + ramp:
        return length - ramp_distance(total + ramp - t)  # the slow-down mirrors the speed-up
    return length


def surface_following(controller, x_path, quat_des, F_normal, dt=0.002):
    """Slide along ``x_path`` ((N, 2) [m] world XY waypoints) pressing ``F_normal`` [N] (> 0) on the table.

    ``quat_des`` (4,) [w, x, y, z] is held throughout. Returns one row per
    ``mj_step``: ``time`` [s], ``x``, ``y``, ``z`` [m] tip position, and
    ``force_z`` [N] the measured world-z force the tip applies on the table
    (negative while pushing).
    """
    model, data = controller.model, controller.data
    ee = controller.ee_body_id
    F_des = np.array([0.0, 0.0, -float(F_normal), 0.0, 0.0, 0.0])
    z_surface = contact_height(model, data, ee)
    length, point_at = _path_sampler(x_path)
    history = {"time": [], "x": [], "y": [], "z": [], "force_z": []}

    def step(xy):
        x_set = np.array([xy[0], xy[1], z_surface])
        data.ctrl[:] = controller.compute_torques(x_set, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        f_z = float(np.asarray(controller.get_measured_force(), dtype=float).reshape(-1)[2])
        tip = data.xpos[ee]
        history["time"].append(data.time)
        history["x"].append(float(tip[0]))
        history["y"].append(float(tip[1]))
        history["z"].append(float(tip[2]))
        history["force_z"].append(f_z)
        return f_z

    # 1. make contact at the first waypoint and let the force settle
    start_xy = point_at(0.0)
    settled_for, waited = 0.0, 0.0
    while waited < CONTACT_TIMEOUT and settled_for < SETTLE_TIME:
        f_z = step(start_xy)
        waited += dt
        within = abs(-f_z - F_normal) <= SETTLE_TOLERANCE * abs(F_normal)
        settled_for = settled_for + dt if within else 0.0

    # 2. slide along the path at a steady speed
    slide_time = length / SLIDE_SPEED + SLIDE_RAMP_TIME if length > 0 else 0.0
    for k in range(int(np.ceil(slide_time / dt))):
        step(point_at(_arc_length_profile(length, SLIDE_SPEED, SLIDE_RAMP_TIME, (k + 1) * dt)))

    # 3. rest on the last waypoint
    end_xy = point_at(length)
    for _ in range(int(round(DWELL_TIME / dt))):
        step(end_xy)

    return {key: np.array(value) for key, value in history.items()}
