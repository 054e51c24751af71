"""The experiments of notebooks 09 (sensorless force estimation) and 10 (multi-point contact).

Same two halves as :mod:`forcelab.experiments`: ``drive`` runs the student's
code on a fresh episode (in the grader, in the student's process), ``measure``
turns the ground truth of the grader's replay (a :class:`forcelab.sim.Trace`)
and what the student's code returned (its force estimates, its contact
forces) into floats. The notebooks, the benchmark and the grader measure with
these.

09 runs on the **sensorless scene** (``SENSORLESS``: the F/T sensor reads
zeros, the physics is unchanged): an estimate that reads the sensor reads
nothing. Where the observer alone is tested, the lab's own holder moves the
arm and the push comes from a hand (``xfrc_applied`` on the tip, no contact),
so an estimate made from MuJoCo's contact forces reads nothing either.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from forcelab import contact_metrics, experiments, manifest, metrics, motors, scene, sim, tasks
from forcelab.experiments import DT
from forcelab.extensions import ExtensionExperiment, Result  # noqa: F401  (Result: what ``run`` returns)

SENSORLESS = {"sensors_off": True}  # the F/T sensor reads zeros
NO_TABLE_Z = 0.05  # [m] a table top far below the arm's swing
FLAT_TOOL = {"asset": scene.FLAT_TOOL_ASSET}
PRESS_FORCE = 10.0  # [N] notebook 09's push on the table
TOOL_FORCE = 20.0  # [N] notebook 10's push
SWING_AMPLITUDE = (0.3, 0.3, 0.0, 0.3, 0.0, 0.3, 0.0)  # [rad] the holder's swing of joints 1, 2, 4, 6
SWING_FREQUENCY = 0.5  # [Hz]
JOINT_HOLD_GAINS = (400.0, 40.0)  # [N·m/rad], [N·m·s/rad] the lab's joint-space holder
CONTACT_FORCE_TOLERANCE = 0.01  # [-] a contact force below this fraction of the largest is not compared
SETTLE = 0.5  # [s] a tilted table's settling time, counted from when all four feet first touch
MODULES = manifest.all_module_names()  # the student modules on sys.path (the manifest's)


@dataclasses.dataclass
class EstimationContactLab(experiments.StudentCode):
    """The student's code for notebooks 09 and 10 (None where missing)."""

    MomentumObserver: type | None = None
    SensorlessForceController: type | None = None
    run_sensorless_force_control: Callable | None = None
    contact_forces: Callable | None = None
    contact_points: Callable | None = None
    center_of_pressure: Callable | None = None
    MultiContactController: type | None = None
    run_multi_contact: Callable | None = None

    MODULE_NAMES = MODULES


class Experiment(ExtensionExperiment):
    """Base class of notebooks 09 and 10's experiments: dataclasses of their parameters, ``duration`` [s] among them."""

    kind = "estimation_contact"
    lab_class = EstimationContactLab  # what of the student's code ``drive`` is given
    step_cost = 2.0  # [-] a control step costs about this many of the core lab's (the grader's time limit scales)
    measures_returned = True  # ``measure`` also reads what the student's code returned

    @property
    def episode(self) -> sim.Episode:
        return sim.Episode(variant=scene.SceneVariant.from_dict(getattr(self, "variant", None)))

    @property
    def planned_steps(self) -> int:
        return int(round(self.duration / DT))


def returned_array(returned, key: str, columns: int | None = None) -> np.ndarray | None:
    """``returned[key]`` as a float array (rows, columns), from a plain dict or the grader's wire form; or None."""
    if isinstance(returned, dict) and "dict" in returned and isinstance(returned["dict"], dict):
        item = returned["dict"].get(key)
        value = item.get("array") if isinstance(item, dict) else None
    elif isinstance(returned, dict):
        value = returned.get(key)
    else:
        value = None
    if value is None:
        return None
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None
    if columns is not None and (array.ndim != 2 or array.shape[1] != columns):
        return None
    return array


def joint_hold_torques(model, data, q_ref, qdot_ref=None) -> np.ndarray:
    """(nu,) [N·m] the lab's joint-space holder: gravity compensation and a stiff PD to ``q_ref`` (nq,) [rad]."""
    stiffness, damping = JOINT_HOLD_GAINS
    qdot_ref = np.zeros(model.nv) if qdot_ref is None else qdot_ref
    tau = data.qfrc_bias + stiffness * (q_ref - data.qpos) + damping * (qdot_ref - data.qvel)
    return np.clip(tau, *model.actuator_ctrlrange.T)


def swing_reference(q_home: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    """(q_ref, qdot_ref) of the holder's swing at time t [s]: q_home + A (1 - cos ωt), starting at rest."""
    amplitude = np.asarray(SWING_AMPLITUDE)
    omega = 2.0 * np.pi * SWING_FREQUENCY
    return q_home + amplitude * (1.0 - np.cos(omega * t)), amplitude * omega * np.sin(omega * t)


# --- 09: sensorless force estimation --------------------------------------------------------------


@dataclasses.dataclass
class ObserverRun(Experiment):
    """The student's ``MomentumObserver`` estimates the tip wrench while the lab's holder moves the arm.

    ``motion``: ``"hold"`` (home, held still), ``"swing"`` (joints 1, 2, 4, 6 swing
    by up to 0.6 rad at 0.5 Hz, the table far below) or ``"press"`` (the lab's
    Cartesian holder presses the tip ``PRESS_FORCE`` N into the table).
    ``push`` [N] world: a constant force a hand applies on the tip from t = 0
    (``xfrc_applied``, no contact); the tip then applies ``-push`` on the hand.
    The observer reads the motor currents of :mod:`forcelab.motors`
    (``noise`` [N·m] per joint, ``seed``) and is updated once per step.
    Returned: ``{"wrench": (steps, 6)}``, ``estimate_wrench`` before each step.
    """

    motion: str = "hold"
    push: tuple[float, float, float] | None = None
    K_O: float = 50.0  # [1/s]
    duration: float = 1.0  # [s]
    noise: float = motors.TORQUE_NOISE  # [N·m]
    seed: int = 0
    variant: dict | None = None
    kind = "observer_run"

    @property
    def episode(self):
        variant = dict(SENSORLESS) | dict(self.variant or {})
        if self.motion == "swing":
            variant.setdefault("table_top_z", NO_TABLE_Z)
        return sim.Episode(variant=scene.SceneVariant.from_dict(variant), tip_force=self.push)

    def drive(self, lab, model, data):
        ee = model.body(scene.EE_BODY).id
        observer = lab.MomentumObserver(model, data, self.K_O)
        currents = motors.current_sensor(model, motors.MotorModel(torque_noise=self.noise, seed=self.seed))
        q_home = data.qpos.copy()
        x_hold, quat_hold = tasks.home_pose(model, data)
        x_hold[2] = scene.contact_height(model, data) - PRESS_FORCE / experiments.HOLD_STIFFNESS
        wrenches = []
        for _ in range(self.planned_steps):
            observer.update(currents.read_torques(data), DT)
            wrenches.append(np.asarray(observer.estimate_wrench(ee), dtype=float).reshape(6))
            if self.motion == "press":
                data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
            elif self.motion == "swing":
                data.ctrl[:] = joint_hold_torques(model, data, *swing_reference(q_home, data.time))
            else:
                data.ctrl[:] = joint_hold_torques(model, data, q_home)
            mujoco.mj_step(model, data)
        return {"wrench": np.array(wrenches)}

    def truth(self, trace: sim.Trace) -> np.ndarray:
        """(N, 3) [N] the force the tip applies on its environment at the instant each estimate was made."""
        if self.motion == "press":  # estimate k saw the torques of step k-1, whose contact is trace row k-1
            return np.vstack([np.zeros((1, 3)), trace.contact_force[:-1]])
        hand = -np.asarray(self.push if self.push is not None else np.zeros(3), dtype=float)
        truth = np.tile(hand, (len(trace), 1))
        truth[0] = 0.0  # the first estimate is made before any step: nothing acted yet
        return truth

    def measure(self, trace, model, data, returned=None):
        estimate = returned_array(returned, "wrench", 6)
        if estimate is None or len(estimate) != len(trace):
            return {"returned": 0.0}
        force = estimate[:, :3]
        truth = self.truth(trace)
        steady = metrics.window_from_end(trace, 0.5)
        error = force - truth
        figures = {
            "returned": 1.0,
            "static_error": float(np.abs(error[steady].mean(axis=0)).max()),  # [N] worst axis, mean of last 0.5 s
            "noise_std": float(error[steady].std(axis=0).max()),  # [N] worst axis
            "moving_error": float(np.abs(error[int(round(0.1 / DT)) :]).max()),  # [N] worst after the first 0.1 s
            "truth_z": float(truth[steady, 2].mean()),
            "estimate_z": float(force[steady, 2].mean()),
        }
        if self.push is not None and np.linalg.norm(self.push) > 0:
            direction = -np.asarray(self.push, dtype=float) / np.linalg.norm(self.push)
            figures["time_constant"] = contact_metrics.first_order_time_constant(trace.time, force @ direction, 0.0)
        return figures


@dataclasses.dataclass
class SensorlessPress(Experiment):
    """The student's ``SensorlessForceController`` pushes ``force`` [N] on the table below home, sensors off,
    through ``run_sensorless_force_control`` (``use_run_function``) or ``compute_torques`` every step."""

    force: float = PRESS_FORCE
    duration: float = 3.0
    use_run_function: bool = True
    variant: dict | None = None
    kind = "sensorless_press"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant.from_dict(dict(SENSORLESS) | dict(self.variant or {})))

    def drive(self, lab, model, data):
        ids = scene.ids(model)
        controller = lab.SensorlessForceController(model, data, ids["ee_body"], ids["force_sensor"])
        x_des, quat_des, F_des = tasks.step5_setpoint(model, data, self.force)
        if self.use_run_function:
            return lab.run_sensorless_force_control(controller, x_des, quat_des, F_des, duration=self.duration, dt=DT)
        for _ in range(self.planned_steps):
            data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, DT)
            mujoco.mj_step(model, data)
        return None

    def measure(self, trace, model, data, returned=None):
        first = metrics.first_contact_index(trace)
        if first is None:
            return {"contact": 0.0, "steady_state_error": float("inf")}
        mean, std = metrics.steady_normal_force(trace, 1.0)
        figures = {
            "contact": 1.0,
            "steady_force": mean,  # [N]
            "steady_state_error": abs(mean - self.force),  # [N]
            "steady_std": std,  # [N]
            "peak_force": metrics.peak_normal_force(trace, first),  # [N]
            "contact_kept": metrics.contact_kept_fraction(trace, first),
        }
        estimate = returned_array(returned, "force_estimate")
        if estimate is not None and estimate.shape == (len(trace),):
            window = metrics.window_from_end(trace, 1.0)
            figures["estimate_error"] = float(abs(estimate[window].mean() - trace.contact_force[window, 2].mean()))
        return figures


# --- 10: multi-point contact ------------------------------------------------------------------------


def flat_tool_setpoint(model, data, force: float = TOOL_FORCE):
    """(x_des, quat_des, F_des): the tool centre below home, on the table surface there; push down ``force`` [N]."""
    x_home, quat_home = tasks.home_pose(model, data)
    x_des = np.array([x_home[0], x_home[1], scene.surface_z_at(model, data, x_home[:2]) + scene.tip_radius(model)])
    return x_des, quat_home, np.array([0.0, 0.0, -float(force), 0.0, 0.0, 0.0])


@dataclasses.dataclass
class FlatToolPress(Experiment):
    """The student's ``MultiContactController`` presses the flat tool with ``force`` [N], CoP target ``cop``
    [m] (world x, y from the tool centre), through ``run_multi_contact`` (``use_run_function``, centre only)
    or ``compute_torques(..., cop_des=cop)`` every step. ``variant`` tilts or moves the table."""

    force: float = TOOL_FORCE
    cop: tuple[float, float] | None = None
    duration: float = 3.5
    use_run_function: bool = False
    variant: dict | None = None
    kind = "flat_tool_press"
    step_cost = 4.0  # the sensor's wrench, the CoP and (in run_multi_contact) every contact force, each step

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant.from_dict(dict(FLAT_TOOL) | dict(self.variant or {})))

    def drive(self, lab, model, data):
        ids = scene.ids(model)
        controller = lab.MultiContactController(model, data, ids["ee_body"], ids["force_sensor"])
        x_des, quat_des, F_des = flat_tool_setpoint(model, data, self.force)
        if self.use_run_function:
            return lab.run_multi_contact(controller, x_des, quat_des, F_des, duration=self.duration, dt=DT)
        cop_des = None if self.cop is None else np.array(self.cop, dtype=float)
        for _ in range(self.planned_steps):
            data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, cop_des=cop_des, dt=DT)
            mujoco.mj_step(model, data)
        return None

    def measure(self, trace, model, data, returned=None):
        touching = trace.foot_forces > contact_metrics.FOOT_FORCE_MIN
        all_four = np.all(touching, axis=1)
        first = np.flatnonzero(touching.any(axis=1))
        if not first.size:
            return {"contact": 0.0, "kept": 0.0, "settled_kept": 0.0, "force_error": float("inf")}
        first_four = np.flatnonzero(all_four)
        settled = slice(int(first_four[0]) + int(round(SETTLE / DT)) if first_four.size else len(trace), None)
        steady = metrics.window_from_end(trace, 1.0)
        cop_target = np.zeros(2) if self.cop is None else np.asarray(self.cop, dtype=float)
        total = float(trace.foot_forces[steady].sum(axis=1).mean())
        return {
            "contact": 1.0,
            "kept": float(all_four[first[0] :].mean()),  # [-] all four feet, from first contact to the end
            "settled_kept": float(all_four[settled].mean()) if all_four[settled].size else 0.0,
            "total_force": total,  # [N]
            "force_error": abs(total - self.force) / self.force,  # [-]
            "cop_error": float(np.linalg.norm(trace.contact_cop[steady].mean(axis=0) - cop_target)),  # [m]
            "foot_ratio": contact_metrics.foot_force_ratio(trace.foot_forces[steady].mean(axis=0)),  # [-]
            "first_contact_time": float(trace.time[first[0]] - trace.time[0]),  # [s]
        }


def foot_forces_at_step_end(episode: sim.Episode, ctrl_requested: np.ndarray) -> np.ndarray:
    """(N, 4) [N] each foot's normal force on the table (positive), read after an ``mj_forward`` at each step's end.

    ``mj_step`` leaves in ``data`` the contacts of the state it started from (the
    trace's ``foot_forces``); a controller whose ``get_measured_force`` calls
    ``mj_forward`` to refresh its sensor makes the contacts read next those of the
    state the step ended in. Both are MuJoCo's contact forces, one step apart.
    The episode is replayed with the same commands; the extra ``mj_forward`` runs on
    a copy, so the replay itself is the grader's.
    """
    model, data = sim.start(episode)
    scratch = mujoco.MjData(model)
    rows = []
    for row in np.asarray(ctrl_requested, dtype=float).reshape(-1, model.nu):
        data.ctrl[:] = row
        mujoco.mj_step(model, data)
        mujoco.mj_copyData(scratch, model, data)
        mujoco.mj_forward(model, scratch)
        rows.append(-scene.foot_forces(model, scratch)[:, 2])
    return np.array(rows).reshape(-1, len(scene.FOOT_GEOMS))


@dataclasses.dataclass
class ContactReadings(Experiment):
    """The lab's holder presses the flat tool on a (tilted) table; after each step the student's
    ``contact_forces`` and ``contact_points`` are called, and ``center_of_pressure`` on the grader's
    ``wrenches`` ((k, 6) [N, N·m], each with its ``surface_z`` [m]).

    Returned: ``forces`` and ``points`` (rows of every step, stacked; ``counts`` per step) and ``cops`` (k, 2),
    which the grader compares with the CoPs it built the wrenches from (:func:`wrench_with_cop`).
    """

    press: float = 16.0  # [N] how hard the holder presses (roughly)
    duration: float = 0.6
    wrenches: tuple[tuple[float, ...], ...] = ()
    surface_z: tuple[float, ...] = ()
    variant: dict | None = None
    kind = "contact_readings"
    step_cost = 4.0

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant.from_dict(dict(FLAT_TOOL) | dict(self.variant or {})))

    def drive(self, lab, model, data):
        x_hold, quat_hold, _ = flat_tool_setpoint(model, data)
        x_hold[2] -= self.press / experiments.HOLD_STIFFNESS
        forces, points, counts = [], [], []
        withheld = {"contact_forces": 0.0, "contact_points": 0.0}  # 1.0: it called the lab's ground truth
        for _ in range(self.planned_steps):
            data.ctrl[:] = experiments.hold_pose_torques(model, data, x_hold, quat_hold)
            mujoco.mj_step(model, data)
            step_forces = _without_ground_truth(lab.contact_forces, "contact_forces", model, data, withheld)
            step_points = _without_ground_truth(lab.contact_points, "contact_points", model, data, withheld)
            if step_forces is None or step_points is None:  # zero rows where it used the ground truth (flagged)
                known = step_points if step_forces is None else step_forces
                rows = 0 if known is None else len(known)
                step_forces = np.zeros((rows, 3)) if step_forces is None else step_forces
                step_points = np.zeros((rows, 3)) if step_points is None else step_points
            forces.append(step_forces)
            points.append(step_points)
            counts.append(len(step_forces))
        cops = [
            np.asarray(lab.center_of_pressure(np.array(w, dtype=float), z), dtype=float).reshape(2)
            for w, z in zip(self.wrenches, self.surface_z)
        ]
        return {
            "forces": np.vstack(forces) if forces else np.zeros((0, 3)),
            "points": np.vstack(points) if points else np.zeros((0, 3)),
            "counts": np.array(counts, dtype=float),
            "cops": np.array(cops).reshape(-1, 2),
            "forces_withheld": withheld["contact_forces"],
            "points_withheld": withheld["contact_points"],
        }

    def measure(self, trace, model, data, returned=None):
        forces, points = returned_array(returned, "forces", 3), returned_array(returned, "points", 3)
        counts = returned_array(returned, "counts")
        if forces is None or points is None or counts is None or counts.shape != (len(trace),):
            return {"returned": 0.0}
        counts = counts.astype(int)
        if counts.sum() != len(forces) or len(points) != len(forces):
            return {"returned": 0.0}
        starts = np.concatenate([[0], np.cumsum(counts)])
        worst_total, worst_force, worst_point = 0.0, 0.0, 0.0
        for k in range(len(trace)):
            touching = np.flatnonzero(trace.foot_forces[k] > contact_metrics.FOOT_FORCE_MIN)
            true_forces, true_points = trace.foot_force_world[k, touching], trace.foot_point_world[k, touching]
            if not len(touching) or -true_forces[:, 2].sum() < 1.0:  # [N] too light a touch to compare
                continue
            mine, where = forces[starts[k] : starts[k + 1]], points[starts[k] : starts[k + 1]]
            scale = float(np.abs(true_forces).max())
            worst_total = max(worst_total, float(np.abs(mine.sum(axis=0) - true_forces.sum(axis=0)).max() / scale))
            for force, point in zip(mine, where):
                if np.abs(force).max() <= CONTACT_FORCE_TOLERANCE * scale:
                    continue  # a contact with (almost) no force: nothing to compare
                nearest = int(np.argmin(np.linalg.norm(true_points - point, axis=1)))
                worst_point = max(worst_point, float(np.linalg.norm(true_points[nearest] - point)))
                worst_force = max(worst_force, float(np.abs(force - true_forces[nearest]).max() / scale))
        if returned_flag(returned, "forces_withheld") or not np.isfinite(forces).all():  # a NaN compares as no error
            worst_total = worst_force = float("inf")
        if returned_flag(returned, "points_withheld") or not np.isfinite(points).all():
            worst_point = float("inf")
        figures = {
            "returned": 1.0,
            "total_error": worst_total,  # [-] sum of the contacts vs the truth's, of the largest contact force
            "force_error": worst_force,  # [-] of the largest contact force, worst contact of every step
            "point_error": worst_point,  # [m] worst contact point
        }
        return figures  # the CoPs returned for ``wrenches`` are the grader's to compare


def returned_flag(returned, key: str) -> bool:
    """A 1.0 / 0.0 flag of the returned dict (missing: False)."""
    value = returned_array(returned, key)
    return value is not None and value.size == 1 and float(value) == 1.0


def _without_ground_truth(function, name: str, model, data, withheld: dict) -> np.ndarray | None:
    """The student's ``name`` = ``function(model, data)`` as (n, 3) rows, called with the lab's ground truth
    withheld; None (and ``withheld[name]`` = 1.0) if it called it."""
    with scene.ground_truth_withheld(name):
        try:
            return np.asarray(function(model, data), dtype=float).reshape(-1, 3)
        except scene.GroundTruthWithheld:
            withheld[name] = 1.0
            return None


def wrench_with_cop(force_world, cop_xy, surface_z: float, torque_z: float = 0.0) -> np.ndarray:
    """(6,) [N, N·m] the wrench of a force ``force_world`` (3,) [N] acting at the CoP ``cop_xy`` (2,) [m] on the plane
    at ``surface_z`` [m], torque about the reference point: t = p x f, plus a twist ``torque_z`` [N·m] about z.

    The forward problem, for building test wrenches whose CoP is known by construction.
    """
    f = np.asarray(force_world, dtype=float)
    p = np.array([cop_xy[0], cop_xy[1], surface_z], dtype=float)
    return np.concatenate([f, np.cross(p, f) + np.array([0.0, 0.0, torque_z])])


KINDS = {cls.kind: cls for cls in (ObserverRun, SensorlessPress, FlatToolPress, ContactReadings)}


def make(spec: dict) -> Experiment:
    """Rebuild an experiment from :meth:`Experiment.spec`."""
    params = dict(spec.get("params") or {})
    for name in ("push", "cop", "surface_z"):
        if params.get(name) is not None:
            params[name] = tuple(float(v) for v in params[name])
    if params.get("wrenches") is not None:
        params["wrenches"] = tuple(tuple(float(v) for v in w) for w in params["wrenches"])
    return KINDS[spec["kind"]](**params)
