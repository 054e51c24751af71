"""The lab's experiments, each one reproducible: what to run, and what to measure.

An experiment has two halves, so that the grader can run them in different
processes:

* :meth:`Experiment.drive` runs the student's code (``lab``) on a fresh
  episode; it is all that runs in the controller's process;
* :meth:`Experiment.measure` turns a ground-truth :class:`~forcelab.sim.Trace`
  into figures (floats). The grader calls it on its own replay of the run.

:meth:`Experiment.run` does both in this process: that is what the notebooks
use, so a student measures exactly what the grader measures.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable
from typing import ClassVar

import mujoco
import numpy as np

from forcelab import manifest, metrics, scene, sim, tasks

DT = 0.002  # [s] the scene's timestep; the lab's functions take it as ``dt``


class StudentCode:
    """A dataclass of the student's functions and classes, ``None`` where missing (subclass it, as :class:`Lab`).

    ``MODULE_NAMES`` are the student modules :meth:`from_modules` imports from ``sys.path``.
    """

    MODULE_NAMES: ClassVar[tuple[str, ...]] = tuple(manifest.LAB07.module_names)

    @classmethod
    def from_namespace(cls, namespace: dict):
        """From a dict such as a notebook's ``globals()``."""
        return cls(**{field.name: namespace.get(field.name) for field in dataclasses.fields(cls)})

    @classmethod
    def from_modules(cls):
        """From the student modules (``MODULE_NAMES``) found on ``sys.path``."""
        namespace = {}
        for module_name in cls.MODULE_NAMES:
            try:
                module = importlib.import_module(module_name)
            except ImportError:
                continue
            namespace.update(vars(module))
        return cls.from_namespace(namespace)


@dataclasses.dataclass
class Lab(StudentCode):
    """The student's code, whatever of it exists (``None`` where missing)."""

    compute_jacobian: Callable | None = None
    ImpedanceController: type | None = None
    run_impedance_control: Callable | None = None
    ForceController: type | None = None
    run_force_control: Callable | None = None
    surface_following: Callable | None = None


@dataclasses.dataclass
class Result:
    figures: dict[str, float]
    trace: sim.Trace
    returned: object
    fault: str | None = None  # the run was stopped early (a NaN or inf torque command)


# The SI unit of every figure an experiment measures ("-": a fraction), for printing them with their units.
FIGURE_UNITS = {
    "angle_in_contact": "rad",
    "angle_swept": "rad",
    "contact_kept": "-",
    "deflection": "m",
    "duration": "s",
    "expected_steady_force": "N",
    "final_error": "m",
    "final_speed": "m/s",
    "first_contact_time": "s",
    "force_mean": "N",
    "force_std": "N",
    "max_position_error": "m",
    "nullspace_posture_error": "rad",
    "orientation_drift": "rad",
    "overshoot": "-",
    "peak_force": "N",
    "position_drift": "m",
    "posture_error": "rad",
    "posture_error_end": "rad",
    "posture_error_start": "rad",
    "radial_max": "m",
    "radial_rms": "m",
    "rise_time": "s",
    "settling_time": "s",
    "steady_force": "N",
    "steady_state_error": "N",
    "steady_std": "N",
    "stiffness": "N/m",
    "tip_error_end": "m",
    "tip_excursion": "m",
    "torque_excess": "N·m",
    "xy_drift": "m",
}
_SHOWN_AS = {"m": ("mm", 1e3), "-": ("%", 100.0)}  # lab-sized lengths in mm, fractions in %


def figure_text(name: str, value: float) -> str:
    """``value`` of the figure ``name`` with its unit, e.g. ``0.2623 mm`` for radial_rms = 0.0002623 (m)."""
    unit = FIGURE_UNITS[name]
    shown, factor = _SHOWN_AS.get(unit, (unit, 1.0))
    return f"{value * factor:.4g} {shown}"


def print_figures(figures: dict[str, float], names=None) -> None:
    """One line per figure, with its unit: ``radial_rms          0.2623 mm``."""
    for name in names or figures:
        print(f"{name:18s} {figure_text(name, figures[name])}")


class Experiment:
    """Base class; subclasses are dataclasses of their parameters."""

    kind = "experiment"

    @property
    def episode(self) -> sim.Episode:
        return sim.Episode()

    @property
    def planned_steps(self) -> int | None:
        """How many steps the run takes when the code does what the lab asks (None: up to the student's code)."""
        duration = getattr(self, "duration", None)
        return int(round(duration / DT)) if duration is not None else None

    @property
    def max_steps(self) -> int:
        """The most steps the run may take (a safety stop, not the plan)."""
        return self.planned_steps + 10 if self.planned_steps is not None else 20_000

    def drive(self, lab: Lab, model: mujoco.MjModel, data: mujoco.MjData):
        raise NotImplementedError

    def measure(self, trace: sim.Trace, model: mujoco.MjModel, data: mujoco.MjData) -> dict[str, float]:
        raise NotImplementedError

    def run(self, lab: Lab) -> Result:
        """Drive and measure in this process (the notebooks' way)."""
        run = sim.record_run(self.episode, lambda model, data: self.drive(lab, model, data), self.max_steps)
        model, data = sim.start(self.episode)
        if run.fault:
            print(f"{type(self).__name__}: the run was stopped early: {run.fault}")
        return Result(self.measure(run.trace, model, data), run.trace, run.returned, run.fault)

    def spec(self) -> dict:
        """JSON-able description: ``make(spec)`` rebuilds the experiment."""
        return {"kind": self.kind, "params": dataclasses.asdict(self)}


def _impedance_controller(lab: Lab, model, data, gains):
    controller = lab.ImpedanceController(model, data, model.body(scene.EE_BODY).id)
    if gains is not None:
        controller.set_impedance(*gains)
    return controller


def _force_controller(lab: Lab, model, data, axis="z", overrides=None):
    ids = scene.ids(model)
    controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
    controller.set_force_axis(axis)
    for name, value in (overrides or {}).items():
        setattr(controller, name, value)
    return controller


def _with_start(variant: dict | None, start_offset) -> scene.SceneVariant:
    variant = dict(variant or {})
    if start_offset is not None:
        variant["home_offset"] = start_offset
    return scene.SceneVariant.from_dict(variant)


def _hold(controller, model, data, x_des, quat_des, steps):
    for _ in range(steps):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des)
        mujoco.mj_step(model, data)


def _settled(trace: sim.Trace, seconds: float) -> slice:
    return metrics.window_from_end(trace, seconds)


@dataclasses.dataclass
class Hold(Experiment):
    """Hold the home pose with the impedance controller, from home plus ``start_offset`` [rad]."""

    start_offset: tuple[float, ...] | None = None
    duration: float = 2.0  # [s]
    gains: tuple[float, float, float, float] | None = None  # (K_pos, K_ori, D_pos, D_ori); None: the controller's own
    variant: dict | None = None
    kind = "hold"

    @property
    def episode(self):
        return sim.Episode(variant=_with_start(self.variant, self.start_offset))

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        controller = _impedance_controller(lab, model, data, self.gains)
        _hold(controller, model, data, x_home, quat_home, int(round(self.duration / DT)))

    def measure(self, trace, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        if not len(trace):
            return {
                "position_drift": float("inf"),
                "orientation_drift": float("inf"),
                "posture_error": float("inf"),
                "nullspace_posture_error": float("inf"),
                "max_position_error": float("inf"),
                "torque_excess": float("inf"),
            }
        end = _settled(trace, 0.05)
        q_home = model.key(scene.HOME_KEY).qpos
        return {
            "position_drift": float(metrics.position_error(trace, x_home, rows=end).mean()),  # [m]
            "orientation_drift": float(metrics.orientation_drift(trace, quat_home, rows=end).mean()),  # [rad]
            "posture_error": float(np.linalg.norm(trace.qpos[-1] - q_home)),  # [rad]
            "nullspace_posture_error": metrics.nullspace_posture_error(model, trace.qpos[-1], q_home),  # [rad]
            "max_position_error": float(metrics.position_error(trace, x_home).max()),  # [m]
            "torque_excess": metrics.torque_limit_excess(trace, model.actuator_ctrlrange),  # [N·m]
        }


@dataclasses.dataclass
class StaticPush(Experiment):
    """Hold home while a constant force [N] (or torque [N·m]) pushes the tip; measure the deflection.

    ``axis`` 0-2 is a force along world x, y, z; 3-5 a torque about them.
    """

    axis: int = 0
    load: float = 5.0
    gains: tuple[float, float, float, float] | None = None
    duration: float = 2.0
    variant: dict | None = None
    start_offset: tuple[float, ...] | None = None  # [rad] start away from home: the controller recovers first
    kind = "static_push"

    @property
    def episode(self):
        wrench = np.zeros(6)
        wrench[self.axis] = self.load
        return sim.Episode(
            variant=_with_start(self.variant, self.start_offset),
            tip_force=tuple(wrench[:3]) if self.axis < 3 else None,
            tip_torque=tuple(wrench[3:]) if self.axis >= 3 else None,
        )

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        controller = _impedance_controller(lab, model, data, self.gains)
        _hold(controller, model, data, x_home, quat_home, int(round(self.duration / DT)))

    def measure(self, trace, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        if len(trace) < 3:
            return {
                "posture_error": float("inf"),
                "nullspace_posture_error": float("inf"),
                "deflection": 0.0,
                "stiffness": float("inf"),
                "off_axis": float("inf"),
                "final_speed": float("inf"),
            }
        end = _settled(trace, 0.1)
        if self.axis < 3:
            deflection = trace.tip_pos[end, self.axis].mean() - x_home[self.axis]  # [m]
            off_axis = np.delete(trace.tip_pos[end].mean(axis=0) - x_home, self.axis)
        else:
            rotvec = np.array([metrics.rotation_vector(quat_home, q) for q in trace.tip_quat[end]]).mean(axis=0)
            deflection = rotvec[self.axis - 3]  # [rad]
            off_axis = np.delete(rotvec, self.axis - 3)
        speed = np.abs(np.diff(trace.tip_pos[end], axis=0)).max() / DT if len(trace) > 2 else np.inf
        stiffness = self.load / deflection if abs(deflection) > 1e-12 else float("inf")
        q_home = model.key(scene.HOME_KEY).qpos
        return {
            "posture_error": float(np.linalg.norm(trace.qpos[-1] - q_home)),  # [rad]
            "nullspace_posture_error": metrics.nullspace_posture_error(model, trace.qpos[-1], q_home),  # [rad]
            "deflection": float(deflection),
            "stiffness": float(stiffness),  # [N/m] or [N·m/rad]
            "off_axis": float(np.linalg.norm(off_axis)),
            "final_speed": float(speed),  # [m/s] still moving at the end?
        }


SETTLING_BAND = 0.05  # [-] of the set-point: a force regulation has settled once it stays within it
IMPACT_WINDOW = 0.3  # [s] after first contact: the impact transient, whose peak is measured apart
HOLD_STIFFNESS = 2000.0  # [N/m] of the lab's own pose hold (used where the student's controller must not matter)


def hold_pose_torques(model, data, x_des, quat_des) -> np.ndarray:
    """Torques (nu,) [N·m] of a plain stiff Cartesian PD with gravity compensation: the lab's own arm holder.

    Used by experiments that test something else than the student's
    controller (the sensor conversion): it keeps the arm where the test needs it.
    """
    ee = model.body(scene.EE_BODY).id
    jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, jac_rot, ee)
    J = np.vstack([jac_pos, jac_rot])
    error = np.concatenate([x_des - data.xpos[ee], metrics.rotation_vector(data.xquat[ee], quat_des)])
    stiffness = np.array([HOLD_STIFFNESS] * 3 + [100.0] * 3)
    damping = np.array([150.0] * 3 + [10.0] * 3)
    tau = J.T @ (stiffness * error - damping * (J @ data.qvel)) + data.qfrc_bias - 5.0 * data.qvel
    return np.clip(tau, *model.actuator_ctrlrange.T)


@dataclasses.dataclass
class StepResponse(Experiment):
    """Hold home, then at ``step_time`` [s] step the set-point ``step`` [m] along x; watch the tip settle."""

    step: float = 0.01
    gains: tuple[float, float, float, float] | None = None
    duration: float = 1.5  # [s] after the step
    step_time: float = 0.0  # [s]
    start_offset: tuple[float, ...] | None = None  # [rad] start away from home (recovered before the step)
    kind = "step_response"

    @property
    def episode(self):
        return sim.Episode(variant=_with_start(None, self.start_offset))

    @property
    def planned_steps(self):
        return int(round(self.step_time / DT)) + int(round(self.duration / DT))

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        controller = _impedance_controller(lab, model, data, self.gains)
        _hold(controller, model, data, x_home, quat_home, int(round(self.step_time / DT)))
        _hold(controller, model, data, x_home + np.array([self.step, 0, 0]), quat_home, int(round(self.duration / DT)))

    def measure(self, trace, model, data):
        x_home, _ = tasks.home_pose(model, data)
        after = slice(int(round(self.step_time / DT)), None)
        travel = trace.tip_pos[after, 0] - x_home[0]
        if len(travel) < 2:
            return {
                "overshoot": float("inf"),
                "final_error": float("inf"),
                "rise_time": float("inf"),
                "nullspace_posture_error": float("inf"),
            }
        end = _settled(trace, 0.1)
        reached = travel >= 0.9 * self.step
        return {
            "overshoot": float(max(0.0, travel.max() - self.step) / self.step),  # [-] fraction of the step
            "final_error": float(abs(trace.tip_pos[end, 0].mean() - x_home[0] - self.step)),  # [m]
            "rise_time": float(np.argmax(reached) * DT) if reached.any() else float("inf"),  # [s]
            "nullspace_posture_error": metrics.nullspace_posture_error(
                model, trace.qpos[-1], model.key(scene.HOME_KEY).qpos
            ),  # [rad]
        }


@dataclasses.dataclass
class NullspacePosture(Experiment):
    """Start with the elbow moved in the nullspace (tip in place); the posture should return, the tip stay."""

    offset: float = 0.3  # [rad] size of the nullspace joint offset
    duration: float = 3.0
    kind = "nullspace_posture"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant(home_offset=tuple(nullspace_offset(self.offset))))

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        controller = _impedance_controller(lab, model, data, None)
        _hold(controller, model, data, x_home, quat_home, int(round(self.duration / DT)))

    def measure(self, trace, model, data):
        x_home, _ = tasks.home_pose(model, data)
        q_home = model.key(scene.HOME_KEY).qpos
        distance = metrics.position_error(trace, x_home)
        return {
            "posture_error_start": float(np.linalg.norm(trace.qpos[0] - q_home)),  # [rad]
            "posture_error_end": float(np.linalg.norm(trace.qpos[-1] - q_home)),  # [rad]
            "nullspace_posture_error": metrics.nullspace_posture_error(model, trace.qpos[-1], q_home),  # [rad]
            "tip_excursion": float(distance.max() - distance[0]) if len(distance) else 0.0,  # [m] beyond the start
            "tip_error_end": float(distance[-1]) if len(distance) else 0.0,  # [m]
        }


def nullspace_offset(size: float) -> np.ndarray:
    """(nv,) [rad] joint offset of norm ``size`` along the home posture's nullspace direction.

    The tip stays put to first order.
    """
    model, data = scene.make_scene()
    jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_pos, jac_rot, model.body(scene.EE_BODY).id)
    _, _, vt = np.linalg.svd(np.vstack([jac_pos, jac_rot]))
    direction = vt[-1] * np.sign(vt[-1][np.argmax(np.abs(vt[-1]))])
    return size * direction


@dataclasses.dataclass
class Step4Contact(Experiment):
    """Step 4: the student's ``run_impedance_control`` along the Step 4 waypoints, one stiffness setting."""

    gains: tuple[float, float, float, float] = (200.0, 20.0, 40.0, 4.0)
    duration_per_point: float = 1.0
    variant: dict | None = None
    kind = "step4_contact"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant.from_dict(self.variant))

    @property
    def planned_steps(self):
        return 4 * int(round(self.duration_per_point / DT))

    def drive(self, lab, model, data):
        _, quat_home = tasks.home_pose(model, data)
        controller = _impedance_controller(lab, model, data, self.gains)
        return lab.run_impedance_control(
            controller, tasks.step4_waypoints(model, data), quat_home, duration_per_point=self.duration_per_point, dt=DT
        )

    def measure(self, trace, model, data):
        per_point = int(round(self.duration_per_point / DT))
        press = slice(2 * per_point, 3 * per_point)
        steady = slice(3 * per_point - int(round(0.2 / DT)), 3 * per_point)
        force = trace.normal_force
        z_press = tasks.step4_waypoints(model, data)[2][2]
        penetration = scene.contact_height(model, data) - z_press  # [m] commanded
        return {
            "peak_force": float(force.max()) if len(force) else 0.0,  # [N]
            "press_peak_force": float(force[press].max()) if len(force[press]) else 0.0,
            "steady_force": float(force[steady].mean()) if len(force[steady]) else 0.0,  # [N]
            "expected_steady_force": float(self.gains[0] * penetration),  # [N] K x commanded penetration
            "lifted_off": float(force[-int(round(0.2 / DT)) :].max() < 1e-6) if len(force) else 0.0,
            "torque_excess": metrics.torque_limit_excess(trace, model.actuator_ctrlrange),
            "steps": float(len(trace)),
        }


@dataclasses.dataclass
class ForceRegulation(Experiment):
    """Step 5: push on the table below home with ``force`` [N] for ``duration`` [s].

    ``bias`` [N] adds an unmodelled constant joint torque equal to J^T [0, 0, bias]
    at home (a payload the controller does not know about, pulling up).
    ``overrides`` sets controller attributes (e.g. ``{"K_i": 0.0}``).
    ``use_run_function`` drives with the student's ``run_force_control``
    instead of calling ``compute_torques`` every step. ``start_offset`` [rad]
    starts the arm away from home (the set-point stays home's orientation).
    """

    force: float = tasks.STEP5_FORCE
    duration: float = 3.0
    bias: float = 0.0
    overrides: dict | None = None
    use_run_function: bool = False
    variant: dict | None = None
    start_offset: tuple[float, ...] | None = None  # [rad] start away from home (e.g. the tool tilted)
    kind = "force_regulation"

    @property
    def episode(self):
        variant = scene.SceneVariant.from_dict(self.variant)
        bias = None
        if self.bias:
            bias = tuple(tasks.tip_load_as_joint_torque(variant, np.array([0.0, 0.0, self.bias])))
        return sim.Episode(variant=_with_start(self.variant, self.start_offset), joint_torque_bias=bias)

    def drive(self, lab, model, data):
        controller = _force_controller(lab, model, data, "z", self.overrides)
        x_des, quat_des, F_des = tasks.step5_setpoint(model, data, self.force)
        if self.use_run_function:
            return lab.run_force_control(controller, x_des, quat_des, F_des, duration=self.duration, dt=DT)
        for _ in range(int(round(self.duration / DT))):
            data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, DT)
            mujoco.mj_step(model, data)
        return None

    def measure(self, trace, model, data):
        x_des, quat_des, _ = tasks.step5_setpoint(model, data, self.force)
        first = metrics.first_contact_index(trace)
        if first is None:
            return {"contact": 0.0, "steady_state_error": float("inf"), "first_contact_time": float("inf")}
        after = slice(first, None)
        peak_window = slice(first, first + int(round(IMPACT_WINDOW / DT)))
        mean, std = metrics.steady_normal_force(trace, 0.5)
        return {
            "contact": 1.0,
            "first_contact_time": float(trace.time[first] - trace.time[0]),  # [s]
            "peak_force": metrics.peak_normal_force(trace, peak_window.start, peak_window.stop),  # [N]
            "steady_force": mean,  # [N]
            "steady_state_error": abs(mean - self.force),  # [N]
            "steady_std": std,  # [N]
            "settling_time": metrics.settling_time(trace, self.force, SETTLING_BAND * self.force, first),  # [s]
            # after the first-contact transient (IMPACT_WINDOW)
            "overshoot": max(0.0, metrics.peak_normal_force(trace, peak_window.stop) - self.force) / self.force,
            "contact_kept": metrics.contact_kept_fraction(trace, first),
            "xy_drift": float(metrics.position_error(trace, x_des, axes=(0, 1), rows=after).max()),  # [m]
            "orientation_drift": float(metrics.orientation_drift(trace, quat_des, rows=after).max()),  # [rad]
            "torque_excess": metrics.torque_limit_excess(trace, model.actuator_ctrlrange),
        }


@dataclasses.dataclass
class SensorReading(Experiment):
    """``get_measured_force`` against ground truth, the arm held still by a joint-space PD (not the student's).

    ``tip_force`` / ``tip_torque`` load the tip from outside; ``press`` [N]
    makes the arm push down on the table with about that force.
    """

    tip_force: tuple[float, float, float] | None = None
    tip_torque: tuple[float, float, float] | None = None
    press: float = 0.0
    duration: float = 1.0
    variant: dict | None = None
    kind = "sensor_reading"

    @property
    def episode(self):
        return sim.Episode(
            variant=scene.SceneVariant.from_dict(self.variant), tip_force=self.tip_force, tip_torque=self.tip_torque
        )

    def drive(self, lab, model, data):
        ids = scene.ids(model)
        controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
        x_hold, quat_hold = tasks.home_pose(model, data)
        if self.press:  # hold a point below the surface: a stiff spring presses with about `press` newtons
            x_hold[2] = scene.contact_height(model, data) - self.press / HOLD_STIFFNESS
        readings = []
        for _ in range(int(round(self.duration / DT))):
            data.ctrl[:] = hold_pose_torques(model, data, x_hold, quat_hold)
            mujoco.mj_step(model, data)
            readings.append(np.asarray(controller.get_measured_force(), dtype=float).reshape(-1)[:6])
        return {"measured": np.array(readings)}

    def measure(self, trace, model, data):
        if not len(trace):
            return {f"{kind}_true_{axis}": float("nan") for kind in "ft" for axis in "xyz"}
        end = _settled(trace, 0.1)
        f_true = trace.contact_force[end].mean(axis=0)
        if self.tip_force is not None:
            f_true = f_true - np.asarray(self.tip_force)  # the robot resists the external push
        t_true = -np.asarray(self.tip_torque) if self.tip_torque is not None else np.zeros(3)
        return {"f_true_" + a: float(v) for a, v in zip("xyz", f_true)} | {
            "t_true_" + a: float(v) for a, v in zip("xyz", t_true)
        }


@dataclasses.dataclass
class SurfaceFollow(Experiment):
    """Step 6: the student's ``surface_following`` on a circle of ``radius`` [m] round home + ``center_offset``."""

    radius: float = tasks.STEP6_RADIUS
    center_offset: tuple[float, float] = (0.0, 0.0)
    force: float = tasks.STEP6_FORCE
    variant: dict | None = None
    kind = "surface_follow"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant.from_dict(self.variant))

    @property
    def planned_steps(self):
        return None  # the student's surface_following decides how long to settle and slide

    @property
    def max_steps(self):
        return int(round(20.0 / DT))

    def center(self, model, data):
        x_home, _ = tasks.home_pose(model, data)
        return x_home[:2] + np.asarray(self.center_offset, dtype=float)

    def drive(self, lab, model, data):
        _, quat_home = tasks.home_pose(model, data)
        controller = _force_controller(lab, model, data, "z")
        path = tasks.circle_path(self.center(model, data), self.radius)
        return lab.surface_following(controller, path, quat_home, self.force, dt=DT)

    def measure(self, trace, model, data):
        _, quat_home = tasks.home_pose(model, data)
        first = metrics.first_contact_index(trace)
        if first is None:
            return {"contact": 0.0, "contact_kept": 0.0, "angle_swept": 0.0, "angle_in_contact": 0.0}
        window = slice(min(len(trace) - 1, first + int(round(0.5 / DT))), None)
        force = trace.normal_force[window]
        radial = metrics.radial_error(trace, self.center(model, data), self.radius, rows=window)
        return {
            "contact": 1.0,
            "contact_kept": metrics.contact_kept_fraction(trace, first),  # [-]
            "force_mean": float(force.mean()),  # [N]
            "force_std": float(force.std()),  # [N]
            "radial_rms": float(np.sqrt(np.mean(radial**2))),  # [m]
            "radial_max": float(np.abs(radial).max()),  # [m]
            "angle_swept": metrics.angle_swept(trace, self.center(model, data), rows=window),  # [rad]
            "angle_in_contact": metrics.angle_swept_in_contact(trace, self.center(model, data), rows=window),  # [rad]
            "orientation_drift": float(metrics.orientation_drift(trace, quat_home, rows=window).max()),  # [rad]
            "duration": float(trace.time[-1] - trace.time[first]),  # [s]
            "torque_excess": metrics.torque_limit_excess(trace, model.actuator_ctrlrange),
        }


@dataclasses.dataclass
class PressOnUnknownTable(Experiment):
    """Push down with about ``force`` [N] on a table whose top is really at ``table_top_z`` [m].

    The controller believes the top is at ``believed_top_z`` [m]. ``mode="impedance"``: your
    ImpedanceController with ``gains``, set-point lowered over 1.5 s to force / K_pos below the
    believed contact height. ``mode="force"``: your ForceController, x_des on the believed surface.
    """

    mode: str = "force"
    table_top_z: float = 0.40  # [m] where the table really is
    believed_top_z: float = 0.40  # [m] where the controller thinks it is
    force: float = 10.0  # [N]
    gains: tuple = (500.0, 50.0, 100.0, 10.0)  # impedance mode: (K_pos, K_ori, D_pos, D_ori)
    duration: float = 4.0  # [s]
    kind = "press_on_unknown_table"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant(table_top_z=self.table_top_z))

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        z_believed = self.believed_top_z + scene.tip_radius(model)  # [m] believed contact height
        ids = scene.ids(model)
        steps = int(round(self.duration / DT))
        if self.mode == "impedance":
            controller = lab.ImpedanceController(model, data, ids["ee_body"])
            controller.set_impedance(*self.gains)
            z_press = z_believed - self.force / self.gains[0]
            for k in range(steps):
                s = min(1.0, k * DT / 1.5)  # 0 -> 1 over 1.5 s
                x_des = np.array([x_home[0], x_home[1], (1 - s) * x_home[2] + s * z_press])
                data.ctrl[:] = controller.compute_torques(x_des, quat_home)
                mujoco.mj_step(model, data)
        else:
            controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
            controller.set_force_axis("z")
            x_des = np.array([x_home[0], x_home[1], z_believed])
            F_des = np.array([0.0, 0.0, -self.force, 0.0, 0.0, 0.0])
            for _ in range(steps):
                data.ctrl[:] = controller.compute_torques(x_des, quat_home, F_des, DT)
                mujoco.mj_step(model, data)

    def measure(self, trace, model, data):
        if not len(trace):
            return {"steady_force": float("nan"), "steady_std": float("nan"), "peak_force": float("nan")}
        mean, std = metrics.steady_normal_force(trace, 0.5)
        return {"steady_force": mean, "steady_std": std, "peak_force": metrics.peak_normal_force(trace)}


KINDS = {
    cls.kind: cls
    for cls in (
        Hold,
        StaticPush,
        StepResponse,
        NullspacePosture,
        Step4Contact,
        ForceRegulation,
        SensorReading,
        SurfaceFollow,
        PressOnUnknownTable,
    )
}


def make(spec: dict) -> Experiment:
    """Rebuild an experiment from :meth:`Experiment.spec` (the core lab's or an extension's)."""
    if spec["kind"] not in KINDS:  # the extensions' experiments (notebooks 07-08, then 09-10)
        from forcelab import estimation_contact, extensions

        return extensions.make(spec) if spec["kind"] in extensions.KINDS else estimation_contact.make(spec)
    cls = KINDS[spec["kind"]]
    params = dict(spec.get("params") or {})
    for name in ("gains", "start_offset", "center_offset", "tip_force", "tip_torque"):
        if params.get(name) is not None:
            params[name] = tuple(float(v) for v in params[name])
    return cls(**params)
