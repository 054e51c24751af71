"""The lab's tasks as data: Step 4's waypoints, Step 5's set-point, Step 6's paths.

Every target is placed from the model (home pose, table height), never from
a hard-coded number, so the same code works on every scene variant.
"""

from __future__ import annotations

import mujoco
import numpy as np

from forcelab import scene

STEP4_PENETRATION = 0.02  # [m] the press waypoint is this far below the contact height
STEP4_LIFT = 0.01  # [m] the last waypoint is this far above it
STEP4_REACH = 0.10  # [m] the second waypoint is this far along +x from home
STEP5_FORCE = 10.0  # [N] Step 5's push (F_des = [0, 0, -10, 0, 0, 0])
STEP6_FORCE = 5.0  # [N] Step 6's normal force
STEP6_RADIUS = 0.05  # [m] Step 6's circle
STEP6_POINTS = 50  # waypoints on the circle (the last equals the first)


def home_pose(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Tip position (3,) [m] and orientation (4,) [w, x, y, z] at the ``home`` keyframe (``data`` is left as it was)."""
    scratch = mujoco.MjData(model)
    scene.reset_home(model, scratch)
    ee = model.body(scene.EE_BODY).id
    return scratch.xpos[ee].copy(), scratch.xquat[ee].copy()


def step4_waypoints(model: mujoco.MjModel, data: mujoco.MjData) -> list[np.ndarray]:
    """Step 4: home, 10 cm along +x, 2 cm below the contact height (a press), then 1 cm above it."""
    x_home, _ = home_pose(model, data)
    z_contact = scene.contact_height(model, data)
    over = x_home + np.array([STEP4_REACH, 0.0, 0.0])
    return [
        x_home.copy(),
        over.copy(),
        np.array([over[0], over[1], z_contact - STEP4_PENETRATION]),
        np.array([over[0], over[1], z_contact + STEP4_LIFT]),
    ]


def step5_setpoint(model: mujoco.MjModel, data: mujoco.MjData, force: float = STEP5_FORCE):
    """Step 5: (x_des, quat_des, F_des): straight below home, on the table surface; push down with ``force`` [N]."""
    x_home, quat_home = home_pose(model, data)
    x_des = np.array([x_home[0], x_home[1], scene.contact_height(model, data)])
    F_des = np.array([0.0, 0.0, -float(force), 0.0, 0.0, 0.0])
    return x_des, quat_home, F_des


def circle_path(center_xy, radius: float = STEP6_RADIUS, points: int = STEP6_POINTS) -> np.ndarray:
    """(points, 2) [m] XY waypoints once round a circle, starting and ending at angle 0."""
    theta = np.linspace(0.0, 2.0 * np.pi, points)
    center_xy = np.asarray(center_xy, dtype=float)[:2]
    return center_xy + radius * np.column_stack([np.cos(theta), np.sin(theta)])


def step6_path(model: mujoco.MjModel, data: mujoco.MjData, radius: float = STEP6_RADIUS) -> np.ndarray:
    """Step 6: the circle of ``radius`` [m] centred below the home tip position."""
    x_home, _ = home_pose(model, data)
    return circle_path(x_home[:2], radius)


def tip_load_as_joint_torque(variant: scene.SceneVariant, force_world) -> np.ndarray:
    """(nv,) [N·m] the constant joint torques that equal ``force_world`` [N] at the tip, at the home posture."""
    model, data = scene.make_scene(variant)
    jac_pos = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, None, model.body(scene.EE_BODY).id)
    return jac_pos.T @ np.asarray(force_world, dtype=float)
