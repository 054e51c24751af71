"""Public self-checks of ``surface_following`` (notebook 05).

One short closed-loop run (about 1.3 s simulated): the table is raised to
just below the tip, and the tip slides along an arc of the Step 6 circle
(the first 8 of its 49 segments, about 60 degrees) while pressing with 5 N.
What ``surface_following`` returns is compared with MuJoCo's ground truth of
the same run: the tip's position and the contact force from ``mj_contactForce``.
"""

from __future__ import annotations

import importlib

import numpy as np

from forcelab import metrics, scene, sim, tasks
from forcelab.selfcheck._common import Report

DT = 0.002  # [s]
GAP = 0.003  # [m] the table is raised to this far below the tip at home
SEGMENTS = 8  # of the Step 6 circle's 49
KEYS = ("time", "x", "y", "z", "force_z")


def _force_controller_class():
    try:
        return importlib.import_module("force_controller").ForceController
    except ImportError as error:
        raise ImportError(
            "no force_controller module: run forcelab.use_student_code() first (it builds force_controller.py "
            "from your saved 04_force_control.ipynb)"
        ) from error


class _ShortRun:
    """One run of ``surface_following`` along the arc; the returned history, its trace and the arc."""

    def __init__(self, surface_following, ForceController, force: float = tasks.STEP6_FORCE):
        self.force = force
        nominal_model, nominal_data = scene.make_scene()
        x_home, self.quat_des = tasks.home_pose(nominal_model, nominal_data)
        self.variant = scene.SceneVariant(table_top_z=float(x_home[2] - scene.tip_radius(nominal_model) - GAP))
        # the circle's first waypoint (angle 0) is straight below the tip at home
        self.center_xy = x_home[:2] - np.array([tasks.STEP6_RADIUS, 0.0])
        self.path_xy = tasks.circle_path(self.center_xy)[: SEGMENTS + 1]
        self.arc_angle = float(2 * np.pi * SEGMENTS / (tasks.STEP6_POINTS - 1))  # [rad]
        returned = {}

        def drive(model, data):
            ids = scene.ids(model)
            controller = ForceController(model, data, ids["ee_body"], ids["force_sensor"])
            controller.set_force_axis("z")
            returned["history"] = surface_following(controller, self.path_xy, self.quat_des, force, dt=DT)

        self.trace = sim.record_run(sim.Episode(variant=self.variant), drive, max_steps=int(round(8.0 / DT))).trace
        self.history = returned.get("history")
        self.first_contact = metrics.first_contact_index(self.trace)


def _columns(run: _ShortRun) -> dict[str, np.ndarray]:
    history = run.history
    if not isinstance(history, dict):
        raise ValueError(f"surface_following returned a {type(history).__name__}, expected a dict of arrays")
    missing = [key for key in KEYS if key not in history]
    if missing:
        raise ValueError(f"the history has no key {', '.join(map(repr, missing))} (expected {', '.join(KEYS)})")
    return {key: np.asarray(history[key], dtype=float) for key in KEYS}


def _check_keys(run: _ShortRun):
    columns = _columns(run)
    lengths = {key: column.shape for key, column in columns.items()}
    if any(column.ndim != 1 for column in columns.values()) or len({shape for shape in lengths.values()}) != 1:
        return False, f"each entry should be a 1-D array, all of the same length; shapes: {lengths}"
    if not len(columns["time"]):
        return False, "the history is empty"
    if not all(np.all(np.isfinite(column)) for column in columns.values()):
        return False, "the history contains NaN or inf"
    if np.any(np.diff(columns["time"]) <= 0):
        return False, "history['time'] must increase step by step"
    return True, ""


def _check_rows(run: _ShortRun):
    columns = _columns(run)
    steps, rows = len(run.trace), len(columns["time"])
    if abs(rows - steps) > 1:
        return False, f"the run took {steps} simulation steps but the history has {rows} rows: record every step"
    tip = np.column_stack([columns["x"], columns["y"], columns["z"]])
    n = min(rows, steps)
    gap = np.linalg.norm(tip[-n:] - run.trace.tip_pos[-n:], axis=1).max()
    if gap > 1e-3:
        return False, (
            f"history x, y, z are up to {gap * 1e3:.1f} mm away from where the tip was: record the tip's "
            "position (data.xpos of the end_effector body), not the set-point"
        )
    return True, ""


def _check_contact(run: _ShortRun):
    if run.first_contact is None:
        return False, (
            f"the tip never touched the table, {GAP * 1e3:.0f} mm below it: F_normal > 0 means pushing, "
            "i.e. F_des = [0, 0, -F_normal, 0, 0, 0]"
        )
    kept = metrics.contact_kept_fraction(run.trace, run.first_contact)
    if kept < 0.95:
        return False, f"after the first touch the tip was in contact only {kept:.0%} of the time: it lifted off"
    return True, ""


def _check_force(run: _ShortRun):
    if run.first_contact is None:
        return False, "no contact (see above)"
    columns = _columns(run)
    window = slice(run.first_contact + int(round(0.3 / DT)), None)
    normal = run.trace.normal_force[window]
    if not normal.size:
        return False, "the run ended right after the first touch"
    if abs(normal.mean() - run.force) > 0.3 * run.force:
        return False, f"asked for {run.force:g} N, the tip pressed with {normal.mean():.2f} N on average while sliding"
    samples = len(run.trace) - window.start  # compare the last samples: the history may start one step off
    recorded = columns["force_z"][-samples:]
    true = run.trace.contact_force[-samples:, 2]
    if abs(recorded.mean() - true.mean()) > 1.0:
        return False, (
            f"the tip's force on the table along world z was {true.mean():+.2f} N on average, history['force_z'] "
            f"says {recorded.mean():+.2f} N: record component 2 of controller.get_measured_force() "
            "(negative while pushing down)"
        )
    return True, ""


def _check_path(run: _ShortRun):
    if run.first_contact is None:
        return False, "no contact (see above)"
    after = slice(run.first_contact, None)
    swept = metrics.angle_swept(run.trace, run.center_xy, rows=after)
    if swept < 0.7 * run.arc_angle:
        return False, (
            f"the path is an arc of {np.degrees(run.arc_angle):.0f} degrees round the circle's centre; "
            f"the tip went {np.degrees(swept):.0f} degrees"
        )
    radial = metrics.radial_error(run.trace, run.center_xy, tasks.STEP6_RADIUS, rows=after)
    rms = float(np.sqrt(np.mean(radial**2)))
    if rms > 0.004:
        return False, f"the tip was {rms * 1e3:.1f} mm (rms) off the {tasks.STEP6_RADIUS * 1e2:.0f} cm circle"
    drift = float(metrics.orientation_drift(run.trace, run.quat_des, rows=after).max())
    if drift > 0.1:
        return False, f"the tip tilted up to {np.degrees(drift):.1f} degrees from quat_des: hold the orientation"
    return True, ""


def run_all(surface_following, ForceController=None) -> None:
    """The public checks of ``surface_following``, with your ``ForceController`` (from force_controller.py)."""
    report = Report("Self-checks of surface_following")
    state = {}

    def start():
        controller_class = ForceController or _force_controller_class()
        state["run"] = _ShortRun(surface_following, controller_class)
        return _check_keys(state["run"])

    if report.run("returns time, x, y, z, force_z of equal length", start):
        run = state["run"]
        report.run("one row per step, the tip's own position", lambda: _check_rows(run))
        report.run("touches the table and keeps contact", lambda: _check_contact(run))
        report.run("presses with about F_normal, force_z measured", lambda: _check_force(run))
        report.run("follows the arc, holds the orientation", lambda: _check_path(run))
    report.finish()
