"""The lab's tasks as data: Step 4's waypoints, Step 5's set-point, Step 6's paths, the extensions' contact task.

Every target is placed from the model (home pose, table height), never from
a hard-coded number, so the same code works on every scene variant.
"""

from __future__ import annotations

import dataclasses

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


# The variable-impedance task (extension 08): move, approach the table, press, slide, lift off.
PRESS_MOVE = 0.10  # [m] free-space move along +x
PRESS_MOVE_SPEED = 0.10  # [m/s]
PRESS_APPROACH_START = 0.05  # [m] the approach starts this far above the expected contact height
PRESS_DEPTH = 0.05  # [m] x_des ends this far below the expected contact height (where Step 5 aims)
PRESS_APPROACH_SPEED = 0.10  # [m/s] of x_des (the controller decides how fast the tip really goes)
PRESS_HOLD = 1.5  # [s] pressing, before the slide
PRESS_SLIDE = 0.05  # [m] along +x while pressing
PRESS_SLIDE_SPEED = 0.05  # [m/s]
PRESS_LIFT = 0.05  # [m] x_des ends this far above the expected contact height
PRESS_RAMP = 0.1  # [s] each move accelerates and decelerates over this time
SURFACE_UNCERTAINTY = 0.005  # [m] how far the real table may be from the expected one (hidden variants)


@dataclasses.dataclass(frozen=True)
class Segment:
    """One piece of a task: x_des travels from ``start`` to ``end`` (3,) [m] in ``duration`` [s] (a trapezoid)."""

    name: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    duration: float  # [s]


@dataclasses.dataclass(frozen=True)
class ContactTask:
    """A timed set-point x_des(t) (3,) [m] with a fixed orientation, and where the table is expected.

    ``expected_contact_z`` [m] is the world z of the tip centre when it just touches the table
    *as the controller is told*; the real table may be ``SURFACE_UNCERTAINTY`` higher or lower.
    """

    segments: tuple[Segment, ...]
    quat: tuple[float, float, float, float]  # [w, x, y, z]
    expected_contact_z: float  # [m]
    ramp: float = PRESS_RAMP  # [s]

    @property
    def duration(self) -> float:
        return float(sum(segment.duration for segment in self.segments))

    def segment_start(self, name: str) -> float:
        """Time [s] at which the first segment called ``name`` begins."""
        elapsed = 0.0
        for segment in self.segments:
            if segment.name == name:
                return elapsed
            elapsed += segment.duration
        raise KeyError(name)

    def x_des(self, time: float) -> np.ndarray:
        """(3,) [m] the set-point at ``time`` [s] (the last one after the end)."""
        elapsed = 0.0
        for segment in self.segments:
            if time < elapsed + segment.duration:
                fraction = _trapezoid_fraction(time - elapsed, segment.duration, self.ramp)
                return np.asarray(segment.start) + fraction * (np.asarray(segment.end) - np.asarray(segment.start))
            elapsed += segment.duration
        return np.asarray(self.segments[-1].end, dtype=float)


def _trapezoid_fraction(t: float, duration: float, ramp: float) -> float:
    """Fraction [0, 1] of a move done at ``t`` [s]: constant acceleration over ``ramp``, cruise, deceleration."""
    if duration <= 0.0:
        return 1.0
    ramp = min(ramp, duration / 2.0)
    cruise_speed = 1.0 / (duration - ramp)  # [1/s] so that the whole move covers 1
    t = min(max(t, 0.0), duration)
    if t < ramp:
        return 0.5 * cruise_speed / ramp * t**2
    if t > duration - ramp:
        return 1.0 - 0.5 * cruise_speed / ramp * (duration - t) ** 2
    return cruise_speed * (t - ramp / 2.0)


def _move_time(distance: float, speed: float, ramp: float = PRESS_RAMP) -> float:
    """Duration [s] of a trapezoidal move of ``distance`` [m] that cruises at ``speed`` [m/s]."""
    return distance / speed + ramp


def press_and_slide(model: mujoco.MjModel, data: mujoco.MjData, expected_contact_z: float | None = None) -> ContactTask:
    """The variable-impedance task: 10 cm in free space at 10 cm/s, approach, press, slide 5 cm, lift off.

    The approach aims ``PRESS_DEPTH`` below where contact is expected (where the lab text's Step 5
    aims). ``expected_contact_z`` [m] defaults to the shipped scene's contact height, whatever
    table ``model`` has: on a hidden variant the controller is told the nominal height.
    """
    x_home, quat_home = home_pose(model, data)
    if expected_contact_z is None:
        nominal_model, nominal_data = scene.make_scene()
        expected_contact_z = scene.contact_height(nominal_model, nominal_data)
    start = x_home
    moved = start + np.array([PRESS_MOVE, 0.0, 0.0])
    above = np.array([moved[0], moved[1], expected_contact_z + PRESS_APPROACH_START])
    pressed = np.array([moved[0], moved[1], expected_contact_z - PRESS_DEPTH])
    slid = pressed + np.array([PRESS_SLIDE, 0.0, 0.0])
    lifted = np.array([slid[0], slid[1], expected_contact_z + PRESS_LIFT])
    segments = [
        Segment("rest", tuple(start), tuple(start), 0.2),
        Segment("move", tuple(start), tuple(moved), _move_time(PRESS_MOVE, PRESS_MOVE_SPEED)),
        Segment("settle", tuple(moved), tuple(above), 0.3),
        Segment(
            "approach",
            tuple(above),
            tuple(pressed),
            _move_time(PRESS_APPROACH_START + PRESS_DEPTH, PRESS_APPROACH_SPEED),
        ),
        Segment("press", tuple(pressed), tuple(pressed), PRESS_HOLD),
        Segment("slide", tuple(pressed), tuple(slid), _move_time(PRESS_SLIDE, PRESS_SLIDE_SPEED)),
        Segment("hold", tuple(slid), tuple(slid), 0.5),
        Segment("lift", tuple(slid), tuple(lifted), _move_time(PRESS_DEPTH + PRESS_LIFT, PRESS_APPROACH_SPEED)),
        Segment("after", tuple(lifted), tuple(lifted), 0.5),
    ]
    return ContactTask(tuple(segments), tuple(float(v) for v in quat_home), float(expected_contact_z))
