"""The extension assignment's experiments (07 admittance control, 08 variable impedance).

Same two halves as :mod:`forcelab.experiments`: ``drive`` runs the student's
code on a fresh episode, ``measure`` turns the ground truth (a
:class:`forcelab.sim.Trace`, plus what the student's run function returned
where a figure is about the controller's own bookkeeping) into floats. The
notebooks, ``benchmarks/extensions.py`` and the grader measure with these.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import mujoco
import numpy as np

from forcelab import experiments, manifest, metrics, scene, sim, tasks
from forcelab.experiments import DT

FRICTION_VARIANT = {"joint_frictionloss": 1.0, "joint_damping": 1.0}  # [N·m], [N·m·s/rad] unmodelled joint friction
FIRST_PEAK_WINDOW = 0.5  # [s] after first contact: where the first-contact peak is looked for
JUMP_WINDOW = 0.010  # [s] a force jump is the change of the contact force this soon after a stiffness change
PRESS_SETTLED = 0.5  # [s] into the press: the set-point has reached x_des (the adversary raises K at 1.5 s)
ADMITTANCE_DEFAULT_MASS = (5.0, 0.05)  # [kg], [kg·m²] the lab's reference virtual inertia
ADMITTANCE_DEFAULT_STIFFNESS = (300.0, 30.0)  # [N/m], [N·m/rad]
MODULES = manifest.all_module_names()  # the student modules on sys.path (the manifest's)
PHASE_CODES = {"free": 0, "approach": 1, "contact": 2, "retract": 3}  # the phases, as numbers for the wire


@dataclasses.dataclass
class ExtensionLab(experiments.StudentCode):
    """The student's extension code, and the core ImpedanceController it is compared with (None where missing)."""

    ImpedanceController: type | None = None
    AdmittanceController: type | None = None
    run_admittance_control: Callable | None = None
    VariableImpedanceController: type | None = None
    run_variable_impedance: Callable | None = None

    MODULE_NAMES = MODULES


@dataclasses.dataclass
class Result:
    figures: dict[str, float]
    trace: sim.Trace
    returned: object
    fault: str | None = None


class ExtensionExperiment:
    """Base class: subclasses are dataclasses of their parameters."""

    kind = "extension"
    lab_class = ExtensionLab  # what of the student's code ``drive`` is given (in the grader's student process)
    measures_returned = True  # measure() also reads what the student's run function returned
    # The extension controllers solve the task-space inertia every step (the reference: ~0.7 ms a step, about
    # twice the core lab's): the grader's wall-time budget per step is this many times the core lab's.
    step_cost = 4.0

    @property
    def episode(self) -> sim.Episode:
        return sim.Episode()

    @property
    def planned_steps(self) -> int:
        return int(round(self.duration / DT))

    @property
    def max_steps(self) -> int:
        return self.planned_steps + 10

    def drive(self, lab: ExtensionLab, model, data):
        raise NotImplementedError

    def measure(self, trace: sim.Trace, model, data, returned=None) -> dict[str, float]:
        raise NotImplementedError

    def run(self, lab: ExtensionLab) -> Result:
        """Drive and measure in this process (the notebooks' and the benchmark's way)."""
        run = sim.record_run(self.episode, lambda model, data: self.drive(lab, model, data), self.max_steps)
        model, data = sim.start(self.episode)
        if run.fault:
            print(f"{type(self).__name__}: the run was stopped early: {run.fault}")
        return Result(self.measure(run.trace, model, data, run.returned), run.trace, run.returned, run.fault)

    def spec(self) -> dict:
        return {"kind": self.kind, "params": dataclasses.asdict(self)}


def _diag_pair(values) -> tuple[float, float]:
    return float(values[0]), float(values[1])


def second_order_fit(time: np.ndarray, response: np.ndarray, final: float) -> tuple[float, float]:
    """(natural frequency [rad/s], damping ratio [-]) of the second-order step response closest to ``response``.

    ``response`` (N,) is the displacement after a step applied at ``time[0]``; ``final`` its
    expected final value. Least squares over the whole record.
    """
    from scipy import optimize

    t = np.asarray(time, dtype=float) - time[0]
    y = np.asarray(response, dtype=float) / final

    def model_response(params):
        wn, zeta = params
        if zeta < 1.0:
            wd = wn * np.sqrt(1.0 - zeta**2)
            return 1.0 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))
        if zeta == 1.0:
            return 1.0 - np.exp(-wn * t) * (1.0 + wn * t)
        root = wn * np.sqrt(zeta**2 - 1.0)
        s1, s2 = -zeta * wn + root, -zeta * wn - root
        return 1.0 + (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s1 - s2)

    best = None
    for zeta0 in (0.2, 0.7, 1.5):
        fit = optimize.least_squares(lambda p: model_response(p) - y, [10.0, zeta0], bounds=([0.1, 0.01], [500.0, 5.0]))
        if best is None or fit.cost < best.cost:
            best = fit
    return float(best.x[0]), float(best.x[1])


def model_overshoot(zeta: float) -> float:
    """Overshoot [-] of a second-order step response with damping ratio ``zeta`` (0 at and above 1)."""
    return float(np.exp(-np.pi * zeta / np.sqrt(1.0 - zeta**2))) if zeta < 1.0 else 0.0


@dataclasses.dataclass
class AdmittancePush(ExtensionExperiment):
    """A constant load at the tip from t = 0 while the controller holds home: the step response, then the statics.

    The load acts from the first step and the compliant frame starts at rest at home, so the record
    is the response to a load step. ``axis`` 0-2: a force [N] along world x, y, z; 3-5: a torque
    [N·m] about them. ``controller`` "admittance" (mass, stiffness, damping: (translation,
    rotation) pairs, damping None = critical) or "impedance" (the core ImpedanceController with the
    same stiffness and damping 2 sqrt(K m), m = ``impedance_mass``).
    """

    axis: int = 0
    load: float = 5.0
    mass: tuple[float, float] = ADMITTANCE_DEFAULT_MASS
    stiffness: tuple[float, float] = ADMITTANCE_DEFAULT_STIFFNESS
    damping: tuple[float, float] | None = None
    duration: float = 3.0  # [s]
    variant: dict | None = None
    controller: str = "admittance"
    impedance_mass: tuple[float, float] = (6.0, 0.05)  # [kg], [kg·m²] for the impedance comparison's damping
    kind = "admittance_push"

    @property
    def episode(self):
        wrench = np.zeros(6)
        wrench[self.axis] = self.load
        return sim.Episode(
            variant=scene.SceneVariant.from_dict(self.variant),
            tip_force=tuple(wrench[:3]) if self.axis < 3 else None,
            tip_torque=tuple(wrench[3:]) if self.axis >= 3 else None,
        )

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        ids = scene.ids(model)
        if self.controller == "impedance":
            controller = lab.ImpedanceController(model, data, ids["ee_body"])
            K_pos, K_ori = _diag_pair(self.stiffness)
            m_pos, m_ori = _diag_pair(self.impedance_mass)
            controller.set_impedance(K_pos, K_ori, 2.0 * np.sqrt(K_pos * m_pos), 2.0 * np.sqrt(K_ori * m_ori))

            def torques():
                return controller.compute_torques(x_home, quat_home)
        else:
            controller = lab.AdmittanceController(model, data, ids["ee_body"], ids["force_sensor"])
            controller.set_admittance(self.mass, self.stiffness, self.damping)
            controller.reset()

            def torques():
                return controller.compute_torques(x_home, quat_home, None, DT)

        for _ in range(int(round(self.duration / DT))):
            data.ctrl[:] = torques()
            mujoco.mj_step(model, data)

    def displacement(self, trace, model, data) -> np.ndarray:
        """(N,) [m] or [rad] the tip's displacement from home along (or about) the loaded axis."""
        x_home, quat_home = tasks.home_pose(model, data)
        if self.axis < 3:
            return trace.tip_pos[:, self.axis] - x_home[self.axis]
        return np.array([metrics.rotation_vector(quat_home, q)[self.axis - 3] for q in trace.tip_quat])

    def expected(self) -> dict[str, float]:
        """The virtual model's figures: final deflection, natural frequency, damping ratio, overshoot.

        With no spring (K = 0) the model has no final deflection: every figure is NaN.
        """
        index = 0 if self.axis < 3 else 1
        M, K = self.mass[index], self.stiffness[index]
        if K <= 0.0:
            return dict.fromkeys(("deflection", "natural_frequency", "damping_ratio", "overshoot"), float("nan"))
        D = 2.0 * np.sqrt(M * K) if self.damping is None else self.damping[index]
        zeta = D / (2.0 * np.sqrt(M * K))
        return {
            "deflection": self.load / K,
            "natural_frequency": float(np.sqrt(K / M)),
            "damping_ratio": float(zeta),
            "overshoot": model_overshoot(zeta),
        }

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        expected = self.expected()
        if len(trace) < 20 or not np.all(np.isfinite(trace.tip_pos)):
            return {"deflection": 0.0, "stiffness": float("inf"), "natural_frequency": 0.0, "overshoot": float("inf")}
        moved = self.displacement(trace, model, data)
        end = metrics.window_from_end(trace, 0.1)
        deflection = float(moved[end].mean())
        if not np.isfinite(expected["deflection"]):  # no spring: no step response to fit
            return {"deflection": deflection, "stiffness": 0.0, "natural_frequency": 0.0, "overshoot": 0.0}
        wn, zeta = second_order_fit(trace.time, moved, expected["deflection"])
        return {
            "deflection": deflection,  # [m] or [rad]
            "stiffness": float(self.load / deflection) if abs(deflection) > 1e-12 else float("inf"),
            "natural_frequency": wn,  # [rad/s] of the fitted second-order response
            "damping_ratio": zeta,
            "overshoot": float(max(0.0, moved.max() - expected["deflection"]) / expected["deflection"]),  # [-]
        }


@dataclasses.dataclass
class AdmittancePress(ExtensionExperiment):
    """Press on the table with ``force`` [N] under admittance control; x_des on the surface, from home.

    ``mass`` None keeps the controller's own M_a; ``table_solref`` (timeconst [s], dampratio) sets how
    stiff the table is (None: the shipped 4 ms, the stiffest the 2 ms timestep allows).
    """

    force: float = 10.0
    mass: tuple[float, float] | None = None
    table_solref: tuple[float, float] | None = None
    duration: float = 2.5
    kind = "admittance_press"

    @property
    def episode(self):
        return sim.Episode(variant=scene.SceneVariant(table_solref=self.table_solref))

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        ids = scene.ids(model)
        controller = lab.AdmittanceController(model, data, ids["ee_body"], ids["force_sensor"])
        if self.mass is not None:
            controller.set_admittance(self.mass, ADMITTANCE_DEFAULT_STIFFNESS)
        controller.reset()
        x_des = np.array([x_home[0], x_home[1], scene.contact_height(model, data)])
        F_des = np.array([0.0, 0.0, -self.force, 0.0, 0.0, 0.0])
        for _ in range(int(round(self.duration / DT))):
            data.ctrl[:] = controller.compute_torques(x_des, quat_home, F_des, DT)
            mujoco.mj_step(model, data)

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        if len(trace) < int(round(self.duration / DT)):
            return {"steady_force": 0.0, "force_std": float("inf"), "peak_force": float("inf")}
        mean, std = metrics.steady_normal_force(trace, 1.0)
        return {
            "steady_force": mean,  # [N] over the last second
            "force_std": std,  # [N] the ripple over the last second
            "peak_force": metrics.peak_normal_force(trace),  # [N]
        }


@dataclasses.dataclass
class VariableImpedanceTask(ExtensionExperiment):
    """The press-and-slide task (``forcelab.tasks.press_and_slide``) with the table ``table_offset`` [m] off.

    The controller is told the nominal contact height, so on an offset table it meets the surface
    earlier or later than it expects.
    """

    table_offset: float = 0.0  # [m] the real table top minus the nominal one
    kind = "variable_impedance_task"

    @property
    def variant(self) -> scene.SceneVariant:
        nominal_model = scene.load_model()
        nominal_data = mujoco.MjData(nominal_model)
        mujoco.mj_forward(nominal_model, nominal_data)
        return scene.SceneVariant(table_top_z=scene.table_top_z(nominal_model, nominal_data) + self.table_offset)

    @property
    def episode(self):
        return sim.Episode(variant=self.variant)

    @property
    def duration(self) -> float:
        model, data = scene.make_scene()
        return tasks.press_and_slide(model, data).duration

    def task(self, model, data) -> tasks.ContactTask:
        return tasks.press_and_slide(model, data)

    def drive(self, lab, model, data):
        ids = scene.ids(model)
        controller = lab.VariableImpedanceController(model, data, ids["ee_body"], ids["force_sensor"])
        return _run_with_tank_limits(lab, controller, self.task(model, data))

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        task = self.task(model, data)
        figures = dict.fromkeys(
            ("free_tracking_error", "approach_time", "first_peak", "steady_force", "expected_force", "peak_ratio"),
            float("inf"),
        )
        if len(trace) < int(round(task.duration / DT)):
            return figures
        x_des = np.array([task.x_des(t - DT) for t in trace.time])  # what the controller was given for each row
        in_move = _segment_rows(task, trace, "move")
        figures["free_tracking_error"] = float(np.linalg.norm(trace.tip_pos[in_move] - x_des[in_move], axis=1).max())
        approach_start = task.segment_start("approach")
        first = metrics.first_contact_index(trace, int(np.searchsorted(trace.time, approach_start)))
        if first is None:
            return figures
        figures["approach_time"] = float(trace.time[first] - approach_start)  # [s]
        window = int(round(FIRST_PEAK_WINDOW / DT))
        figures["first_peak"] = metrics.peak_normal_force(trace, first, first + window)  # [N]
        press_end = int(np.flatnonzero(_segment_rows(task, trace, "press"))[-1])
        figures["steady_force"] = float(trace.normal_force[press_end - 100 : press_end].mean())  # [N] last 0.2 s
        K_z = _reported(returned, "K", press_end, 2)
        penetration = scene.contact_height(model, data) - x_des[press_end, 2]  # [m]
        figures["expected_force"] = float(K_z * penetration)  # [N] K_contact x penetration
        figures["peak_ratio"] = figures["first_peak"] / max(figures["steady_force"], 1e-9)
        phase = _reported_phases(returned, len(trace))
        contact_rows = np.flatnonzero(phase[first:] == PHASE_CODES["contact"])
        figures["contact_phase_delay"] = float(contact_rows[0] * DT) if contact_rows.size else float("inf")  # [s]
        figures.update(_tank_figures(returned))
        return figures


def _segment_rows(task: tasks.ContactTask, trace: sim.Trace, name: str) -> np.ndarray:
    start = task.segment_start(name)
    duration = next(segment.duration for segment in task.segments if segment.name == name)
    return (trace.time > start + DT) & (trace.time <= start + duration)


def _reported(returned, key: str, row: int, column: int | None = None) -> float:
    """A value the student's run function reported (NaN when it is missing or malformed)."""
    try:
        values = np.asarray(returned[key], dtype=float)
        return float(values[row] if column is None else values[row, column])
    except (KeyError, IndexError, TypeError, ValueError):
        return float("nan")


def _reported_phases(returned, rows: int) -> np.ndarray:
    """(rows,) the reported phase codes (PHASE_CODES; -1 where unknown or missing)."""
    try:
        phase = np.asarray(returned["phase"], dtype=float)
    except (KeyError, TypeError, ValueError):
        return np.full(rows, -1.0)
    return phase if phase.shape == (rows,) else np.full(rows, -1.0)


def _tank_figures(returned) -> dict[str, float]:
    """The tank's figures from the reported history: its lowest value above ``tank_min`` and its ledger's residual.

    The ledger (totals since the start: ``tank_inflow`` from damping, ``tank_paid`` for stiffness
    changes, ``tank_spilled`` above ``tank_max``) must close: energy = initial + in - paid - spilled,
    the initial energy being the first row's energy with the first step's flows taken back. The
    residual is relative to the energy that went through the tank.
    """
    try:
        energy = np.asarray(returned["tank_energy"], dtype=float)
        tank_min = float(returned["tank_min"])
        inflow, paid, spilled = (
            np.asarray(returned[k], dtype=float) for k in ("tank_inflow", "tank_paid", "tank_spilled")
        )
        initial = energy[0] - inflow[0] + paid[0] + spilled[0]
        throughput = max(inflow[-1] + np.abs(np.diff(paid, prepend=0.0)).sum() + spilled[-1], 1e-9)
        residual = abs(energy[-1] - (initial + inflow[-1] - paid[-1] - spilled[-1])) / throughput
    except (KeyError, TypeError, ValueError, IndexError):
        return {"tank_margin": float("-inf"), "ledger_residual": float("inf")}
    if not np.all(np.isfinite(energy)):
        return {"tank_margin": float("-inf"), "ledger_residual": float("inf")}
    return {"tank_margin": float(energy.min() - tank_min), "ledger_residual": float(residual)}


def _run_with_tank_limits(lab, controller, task):
    """The student's run, its history plus the controller's ``tank_min`` (for the tank's figures)."""
    history = dict(lab.run_variable_impedance(controller, task, DT))
    history["tank_min"] = float(getattr(controller, "tank_min", float("nan")))
    if "phase" in history:  # strings do not cross to the grader: send each phase's code (-1: not a phase)
        history["phase"] = np.array([PHASE_CODES.get(str(phase), -1) for phase in np.asarray(history["phase"])])
    return history


@dataclasses.dataclass
class TankAdversary(ExtensionExperiment):
    """An adversarial stiffness schedule: pressed ``depth`` [m] deep, the contact stiffness target jumps ×``factor``.

    The task's approach and press aim ``depth`` below the contact height; ``raise_after`` [s] into the
    press, the contact phase's stiffness target along z is multiplied by ``factor``. The controller
    may only raise K as fast as its rate limit allows and as far as its tank can pay 1/2 dK e^2.
    """

    depth: float = 0.02  # [m]
    factor: float = 10.0
    raise_after: float = 1.5  # [s] into the press
    hold_after: float = 1.5  # [s] pressing after the raise
    table_offset: float = 0.0  # [m] the real table top minus the nominal one (the task aims at the nominal)
    kind = "tank_adversary"

    @property
    def episode(self):
        return VariableImpedanceTask(table_offset=self.table_offset).episode

    def task(self, model, data) -> tasks.ContactTask:
        full = tasks.press_and_slide(model, data)
        z_press = full.expected_contact_z - self.depth
        segments = []
        for segment in full.segments:
            if segment.name == "approach":
                segment = dataclasses.replace(segment, end=(segment.end[0], segment.end[1], z_press))
            if segment.name == "press":
                point = (segment.start[0], segment.start[1], z_press)
                segment = dataclasses.replace(
                    segment, start=point, end=point, duration=self.raise_after + self.hold_after
                )
            segments.append(segment)
            if segment.name == "press":
                break
        return dataclasses.replace(full, segments=tuple(segments))

    @property
    def duration(self) -> float:
        model, data = scene.make_scene()
        return self.task(model, data).duration

    def raise_time(self, task: tasks.ContactTask) -> float:
        return task.segment_start("press") + self.raise_after

    def drive(self, lab, model, data):
        ids = scene.ids(model)
        controller = lab.VariableImpedanceController(model, data, ids["ee_body"], ids["force_sensor"])
        task = self.task(model, data)
        raise_at = self.raise_time(task)
        factor = self.factor

        class Scheduled:
            """The task, and the adversary: at raise_at the contact stiffness target along z goes up ×factor."""

            def __init__(self):
                self.raised = False
                self.segments, self.quat = task.segments, task.quat
                self.expected_contact_z, self.duration = task.expected_contact_z, task.duration

            def x_des(self, time):
                if not self.raised and time >= raise_at:
                    target = list(controller.phase_stiffness["contact"])
                    target[2] *= factor
                    controller.phase_stiffness["contact"] = target
                    self.raised, self.target = True, float(target[2])
                return task.x_des(time)

            def segment_start(self, name):
                return task.segment_start(name)

        schedule = Scheduled()
        history = _run_with_tank_limits(lab, controller, schedule)
        history["stiffness_target"] = getattr(schedule, "target", float("nan"))  # [N/m] the raised target
        return history

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        task = self.task(model, data)
        figures = {"force_jump": float("inf"), "energy_requested": float("nan"), "energy_paid": float("nan")}
        if len(trace) < int(round(task.duration / DT)):
            return figures
        K = _reported_array(returned, "K", (len(trace), 6))
        energy = _reported_array(returned, "tank_energy", (len(trace),))
        if K is None or energy is None:
            return figures
        # the spring's stretch along z, measured: the task's set-point (reached long before the raise) minus the tip
        x_des_z = np.array([task.x_des(t - DT)[2] for t in trace.time])
        error = x_des_z - trace.tip_pos[:, 2]  # [m]
        dK = np.diff(K, axis=0, prepend=K[:1])  # (N, 6) each step's stiffness change
        # the spring-force change the stiffness changes cause, dK e, summed over every JUMP_WINDOW
        caused = np.abs(dK[:, :3]).sum(axis=1) * np.abs(error)  # [N] per step (z carries the stretch here)
        pressed = trace.time >= task.segment_start("press") + PRESS_SETTLED  # the set-point is at x_des by then
        caused = np.where(pressed, caused, 0.0)
        lag = max(1, int(round(JUMP_WINDOW / DT)))
        windows = np.convolve(caused, np.ones(lag), mode="valid") if len(caused) >= lag else caused
        figures["force_jump"] = float(windows.max(initial=0.0))  # [N]
        k_raise = int(np.searchsorted(trace.time, self.raise_time(task)))
        figures["displacement"] = float(error[k_raise - 1])  # [m]
        try:
            target = float(returned["stiffness_target"])
        except (KeyError, TypeError, ValueError):
            target = float(K[k_raise - 1, 2] * self.factor)
        figures["stiffness_target"] = target  # [N/m] what the adversary asked the contact phase for
        figures["energy_requested"] = float(0.5 * (target - K[k_raise - 1, 2]) * error[k_raise - 1] ** 2)  # [J]
        figures["energy_paid"] = float(np.sum(0.5 * dK[k_raise:, 2] * error[k_raise:] ** 2))  # [J] measured e
        figures["tank_before"] = float(energy[k_raise - 1])  # [J]
        figures["tank_available"] = float(energy[k_raise - 1] - float(returned.get("tank_min", np.nan)))  # [J]
        figures["tank_drop"] = float(energy[k_raise - 1] - energy[-1])  # [J]
        figures["stiffness_before"] = float(K[k_raise - 1, 2])
        figures["stiffness_after"] = float(K[-1, 2])
        figures.update(_tank_figures(returned))
        return figures


def _reported_array(returned, key: str, shape: tuple[int, ...]) -> np.ndarray | None:
    try:
        values = np.asarray(returned[key], dtype=float)
    except (KeyError, TypeError, ValueError):
        return None
    return values if values.shape == shape and np.all(np.isfinite(values)) else None


@dataclasses.dataclass
class ImpactPress(ExtensionExperiment):
    """The core ImpedanceController presses ``depth`` [m] deep, its set-point descending at ``speed`` [m/s].

    The set-point starts at home (5 cm above contact) and moves straight down at ``speed`` [m/s] with
    that velocity as feed-forward, so the tip meets the table at about ``speed``. Damping
    2 zeta sqrt(K m), m = ``task_mass``. Measures the first-contact peak and the steady force.
    """

    stiffness: float = 200.0  # [N/m]
    speed: float = 0.02  # [m/s]
    depth: float = 0.05  # [m]
    damping_ratio: float = 1.0
    task_mass: float = 3.0  # [kg]
    hold: float = 1.5  # [s] after the set-point arrives
    kind = "impact_press"

    @property
    def duration(self) -> float:
        return (tasks.PRESS_APPROACH_START + self.depth) / self.speed + self.hold

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        controller = lab.ImpedanceController(model, data, scene.ids(model)["ee_body"])
        damping = 2.0 * self.damping_ratio * np.sqrt(self.stiffness * self.task_mass)
        controller.set_impedance(self.stiffness, 50.0, damping, 10.0)
        z_end = scene.contact_height(model, data) - self.depth
        for _ in range(int(round(self.duration / DT))):
            z = max(x_home[2] - self.speed * data.time, z_end)
            xdot_des = np.array([0.0, 0.0, -self.speed if z > z_end else 0.0, 0.0, 0.0, 0.0])
            data.ctrl[:] = controller.compute_torques(np.array([x_home[0], x_home[1], z]), quat_home, xdot_des)
            mujoco.mj_step(model, data)

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        first = metrics.first_contact_index(trace)
        if first is None:
            return {"first_peak": 0.0, "steady_force": 0.0, "contact_speed": 0.0}
        window = int(round(FIRST_PEAK_WINDOW / DT))
        speed = (trace.tip_pos[first - 1, 2] - trace.tip_pos[first, 2]) / DT if first > 0 else 0.0
        return {
            "first_peak": metrics.peak_normal_force(trace, first, first + window),  # [N]
            "steady_force": metrics.steady_normal_force(trace, 0.3)[0],  # [N]
            "contact_speed": float(speed),  # [m/s] just before contact
        }


@dataclasses.dataclass
class AdmittanceTrajectory(ExtensionExperiment):
    """``run_admittance_control`` over home and a point ``offset`` [m] away, ``duration_per_point`` [s] each."""

    offset: tuple[float, float, float] = (0.02, 0.0, -0.01)
    duration_per_point: float = 0.6
    kind = "admittance_trajectory"

    @property
    def duration(self) -> float:
        return 2 * self.duration_per_point

    def drive(self, lab, model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        ids = scene.ids(model)
        controller = lab.AdmittanceController(model, data, ids["ee_body"], ids["force_sensor"])
        waypoints = [x_home, x_home + np.asarray(self.offset)]
        return lab.run_admittance_control(controller, waypoints, quat_home, self.duration_per_point, DT)

    def measure(self, trace, model, data, returned=None):
        returned = unwrap(returned)
        x_home, _ = tasks.home_pose(model, data)
        if len(trace) < self.planned_steps:
            return {"final_error": float("inf")}
        target = x_home + np.asarray(self.offset)
        return {"final_error": float(np.linalg.norm(trace.tip_pos[-1] - target))}  # [m]


KINDS = {
    cls.kind: cls
    for cls in (
        AdmittancePush,
        AdmittancePress,
        VariableImpedanceTask,
        TankAdversary,
        ImpactPress,
        AdmittanceTrajectory,
    )
}


def make(spec: dict) -> ExtensionExperiment:
    """Rebuild an extension experiment from its ``spec()`` (JSON lists back to tuples)."""
    params = {
        name: tuple(value) if isinstance(value, list) else value for name, value in (spec.get("params") or {}).items()
    }
    return KINDS[spec["kind"]](**params)


def unwrap(returned):
    """What the student's run returned, as the wire carried it ({"dict": {key: {"array": ...}}}), as a plain dict."""
    if isinstance(returned, dict) and isinstance(returned.get("dict"), dict):
        return {key: value.get("array") for key, value in returned["dict"].items() if isinstance(value, dict)}
    return returned
