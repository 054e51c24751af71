"""Closed-loop runs that can be reproduced: episodes, recording and replay.

An :class:`Episode` says everything a run starts from: the scene variant,
the start posture and any constant disturbance. :func:`record_run` runs a
controller (any function that calls ``mujoco.mj_step``) on a fresh episode
and records, at every step, the torques it applied and the ground truth
(tip pose, contact force from ``mj_contactForce``). MuJoCo is deterministic,
so :func:`replay` of the recorded torques on the same episode reproduces the
run exactly; the grader measures the replay in its own process and never
trusts the state the controller's process reports.

After ``mj_step`` MuJoCo's positions, contacts and sensors describe the state
at the *start* of that step; a :class:`Trace` row is what ``data`` holds just
after step k, i.e. what the controller sees when it computes step k + 1.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from collections.abc import Callable

import mujoco
import numpy as np

from forcelab import contact_metrics, scene

_MJ_STEP = mujoco.mj_step  # the real one, kept before anyone wraps it


@dataclasses.dataclass(frozen=True)
class Episode:
    """The start of a reproducible run."""

    variant: scene.SceneVariant = scene.NOMINAL
    joint_torque_bias: tuple[float, ...] | None = None  # [N·m] (nv,) unmodelled constant joint torques
    tip_force: tuple[float, float, float] | None = None  # [N] constant external force at the tip, world
    tip_torque: tuple[float, float, float] | None = None  # [N·m] constant external torque at the tip, world

    def as_dict(self) -> dict:
        return {
            "variant": self.variant.as_dict(),
            "joint_torque_bias": self.joint_torque_bias,
            "tip_force": self.tip_force,
            "tip_torque": self.tip_torque,
        }

    @classmethod
    def from_dict(cls, values: dict | None) -> Episode:
        values = dict(values or {})

        def floats(key):
            return None if values.get(key) is None else tuple(float(v) for v in values[key])

        return cls(
            variant=scene.SceneVariant.from_dict(values.get("variant")),
            joint_torque_bias=floats("joint_torque_bias"),
            tip_force=floats("tip_force"),
            tip_torque=floats("tip_torque"),
        )


def start(episode: Episode | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A fresh model and data at the episode's start state, disturbances applied."""
    episode = episode or Episode()
    model, data = scene.make_scene(episode.variant)
    if episode.joint_torque_bias is not None:
        data.qfrc_applied[:] = episode.joint_torque_bias
    if episode.tip_force is not None or episode.tip_torque is not None:
        scene.apply_tip_wrench(model, data, episode.tip_force or np.zeros(3), episode.tip_torque)
    return model, data


@dataclasses.dataclass
class Trace:
    """Ground truth of a run, one row per ``mj_step``; see the module docstring for the timing."""

    time: np.ndarray  # (N,) [s]
    qpos: np.ndarray  # (N, nq) [rad]
    tip_pos: np.ndarray  # (N, 3) [m] end_effector origin, world
    tip_quat: np.ndarray  # (N, 4) [w, x, y, z]
    contact_force: np.ndarray  # (N, 3) [N] force the tip applies on the table, world (pushing down: z < 0)
    n_contacts: np.ndarray  # (N,) tip-table contacts
    ctrl: np.ndarray  # (N, nu) [N·m] torques applied during the step (after MuJoCo's clamping to ctrlrange)
    ctrl_requested: np.ndarray  # (N, nu) [N·m] what the controller wrote into data.ctrl
    # the flat tool only (arm-flat-tool.xml; None otherwise):
    foot_forces: np.ndarray | None = None  # (N, 4) [N] each foot's normal force on the table (positive), foot1..4
    contact_cop: np.ndarray | None = None  # (N, 2) [m] true CoP, world x, y from the end_effector origin
    foot_force_world: np.ndarray | None = None  # (N, 4, 3) [N] each foot's force on the table, world (0: off)
    foot_point_world: np.ndarray | None = None  # (N, 4, 3) [m] where it acts (MuJoCo's contact position; 0: off)

    def __len__(self) -> int:
        return len(self.time)

    @property
    def normal_force(self) -> np.ndarray:
        """(N,) [N] how hard the tip pushes on the table (positive)."""
        return -self.contact_force[:, 2]


TORQUE_TOLERANCE = 1e-6  # [N·m] how far outside ctrlrange a commanded torque may be (rounding)


class TorqueLimitFault(RuntimeError):
    """A controller commanded a torque that is not a number (NaN or inf): the run stops here.

    A finite command outside an actuator's ``ctrlrange`` does not stop the run: the
    motor applies it saturated at its limit (MuJoCo clamps ``ctrl`` the same way), and
    the command is kept in the trace (``Trace.ctrl_requested``), where the torque-limit
    checks find it (:func:`torque_limit_violation`).
    """


def torque_bounds(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(nu,) lowest and highest allowed commands [N·m] (±inf for an actuator without ctrlrange), tolerance included."""
    limited = model.actuator_ctrllimited.astype(bool)
    lo, hi = model.actuator_ctrlrange.T
    return (np.where(limited, lo - TORQUE_TOLERANCE, -np.inf), np.where(limited, hi + TORQUE_TOLERANCE, np.inf))


def torque_fault(model: mujoco.MjModel, ctrl_requested: np.ndarray, time: float, bounds=None) -> str | None:
    """Why ``ctrl_requested`` (nu,) [N·m] stops the run (a NaN or inf command), or None.

    ``bounds`` is accepted for the callers that pass :func:`torque_bounds`; a finite
    command out of range is applied saturated and is not a fault.
    """
    if all(map(math.isfinite, np.asarray(ctrl_requested, dtype=float).tolist())):  # per step: cheaper than numpy's
        return None
    for joint, value in enumerate(np.asarray(ctrl_requested, dtype=float)):
        if not np.isfinite(value):
            return f"at t = {time:.3f} s {model.actuator(joint).name} was commanded {value} N·m (NaN or inf)"
    return None


@dataclasses.dataclass(frozen=True)
class TorqueViolation:
    """The largest excursion of a run's torque commands beyond the actuators' ``ctrlrange``."""

    excess: float  # [N·m] by how much the command left the range (0: never)
    actuator: str  # its name
    time: float  # [s] when (the time at the start of that step)
    commanded: float  # [N·m] what was commanded
    low: float  # [N·m] the actuator's range
    high: float
    steps: int  # how many steps had at least one command out of range

    def describe(self) -> str:
        """The violation in a student's words: joint, time, amount and range."""
        return (
            f"{self.actuator} was commanded {self.commanded:.4g} N·m at t = {self.time:.3f} s, "
            f"{self.excess:.3g} N·m outside its range [{self.low:g}, {self.high:g}] N·m "
            f"({self.steps} step{'s' if self.steps != 1 else ''} out of range in all; applied saturated)"
        )


def torque_limit_violation(model: mujoco.MjModel, trace: Trace) -> TorqueViolation:
    """Where the run's commands (``trace.ctrl_requested``) left the actuators' ranges the most."""
    lo, hi = model.actuator_ctrlrange.T
    limited = model.actuator_ctrllimited.astype(bool)
    requested = trace.ctrl_requested
    if not len(trace):
        return TorqueViolation(0.0, "", 0.0, 0.0, 0.0, 0.0, 0)
    with np.errstate(invalid="ignore"):
        excess = np.where(limited, np.maximum(requested - hi, lo - requested), 0.0)
    excess = np.where(np.isfinite(excess), excess, np.inf)
    row, joint = np.unravel_index(int(np.argmax(excess)), excess.shape)
    worst = float(max(0.0, excess[row, joint]))
    if worst <= TORQUE_TOLERANCE:
        return TorqueViolation(0.0, "", 0.0, 0.0, 0.0, 0.0, 0)
    dt = float(model.opt.timestep)
    return TorqueViolation(
        worst,
        model.actuator(int(joint)).name,
        float(trace.time[row] - dt),
        float(requested[row, joint]),
        float(lo[joint]),
        float(hi[joint]),
        int(np.count_nonzero((excess > TORQUE_TOLERANCE).any(axis=1))),
    )


class Recorder:
    """Appends one row of ground truth per step; :meth:`trace` makes the arrays.

    With ``truth=False`` it keeps the torque commands and counts the steps only:
    the student's process, whose state the grader never reads (it measures its own
    replay), records no ground truth (:meth:`trace` is then unavailable).
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, truth: bool = True):
        self.model, self.data = model, data
        self.truth = truth
        self.steps = 0  # steps taken (= rows recorded when ``truth``)
        self.ee = model.body(scene.EE_BODY).id
        self._table = model.geom(scene.TABLE_GEOM).id
        self.rows: list[tuple] = []
        self.requested: list[np.ndarray] = []  # every torque command, the faulting one included
        self.fault: str | None = None
        self.bounds = torque_bounds(model)
        self._limited = model.actuator_ctrllimited.astype(bool)
        self.flat_tool = scene.is_flat_tool(model)
        self._feet = [model.geom(name).id for name in scene.FOOT_GEOMS] if self.flat_tool else []
        self.feet_rows: list[tuple[np.ndarray, np.ndarray]] = []

    def check(self, ctrl_requested: np.ndarray) -> str | None:
        """Record the command; the safety rule's reason to stop before stepping with it, or None."""
        self.requested.append(ctrl_requested)
        self.fault = torque_fault(self.model, ctrl_requested, self.data.time, self.bounds)
        return self.fault

    def sample(self, ctrl_requested: np.ndarray) -> None:
        self.steps += 1
        data = self.data
        if not self.truth:
            if data.ncon or self.flat_tool:
                scene.refuse_if_withheld()  # raises, as recording the truth would, for a function graded blind
            return
        if data.ncon or self.flat_tool:
            forces, points, geoms = scene.contacts_between(self.model, data, self._table, self.ee)
        if data.ncon:  # what scene.tip_contact_force gives, without looking the ids up at every step
            force, count = forces.sum(axis=0), len(forces)
        else:
            force, count = np.zeros(3), 0
        if self.flat_tool:
            per_foot_force, per_foot_point = np.zeros((len(self._feet), 3)), np.zeros((len(self._feet), 3))
            for force_world, point_world, geom in zip(forces, points, geoms):
                per_foot_force[self._feet.index(geom)] += force_world
                per_foot_point[self._feet.index(geom)] = point_world
            cop = contact_metrics.center_of_pressure_truth(forces, points, data.xpos[self.ee])
            self.feet_rows.append((per_foot_force, per_foot_point, cop))
        self.rows.append(
            (
                data.time,
                data.qpos.copy(),
                data.xpos[self.ee].copy(),
                data.xquat[self.ee].copy(),
                force,
                count,
                ctrl_requested,
            )
        )

    def trace(self) -> Trace:
        if not self.truth:
            raise RuntimeError("this Recorder kept the torque commands only (truth=False)")
        nq, nu = self.model.nq, self.model.nu
        if not self.rows:
            empty = np.zeros((0,))
            return Trace(
                empty,
                np.zeros((0, nq)),
                np.zeros((0, 3)),
                np.zeros((0, 4)),
                np.zeros((0, 3)),
                np.zeros((0,), int),
                np.zeros((0, nu)),
                np.zeros((0, nu)),
            )
        time, qpos, tip_pos, tip_quat, force, count, requested = (np.array(column) for column in zip(*self.rows))
        lo, hi = self.model.actuator_ctrlrange.T
        applied = np.where(self._limited, np.clip(requested, lo, hi), requested)  # MuJoCo clamps ctrl the same way
        trace = Trace(time, qpos, tip_pos, tip_quat, force, count, applied, requested)
        if self.flat_tool:
            trace.foot_force_world = np.array([row[0] for row in self.feet_rows]).reshape(-1, len(self._feet), 3)
            trace.foot_point_world = np.array([row[1] for row in self.feet_rows]).reshape(-1, len(self._feet), 3)
            trace.contact_cop = np.array([row[2] for row in self.feet_rows]).reshape(-1, 2)
            trace.foot_forces = -trace.foot_force_world[:, :, 2]
        return trace


@contextlib.contextmanager
def recording(model: mujoco.MjModel, data: mujoco.MjData, recorder: Recorder, max_steps: int | None = None):
    """Within the block, every ``mujoco.mj_step(model, data)`` on this ``data`` is recorded.

    Steps of any other MjData pass through unrecorded. After ``max_steps``
    recorded steps a :class:`StepLimitExceeded` is raised; a NaN or inf torque
    command raises :class:`TorqueLimitFault` before that step is taken (a
    finite command out of range is applied saturated, and recorded).
    """
    original = mujoco.mj_step

    def mj_step(m, d, nstep=1):
        if d is not data:
            return original(m, d, nstep)
        for _ in range(int(nstep)):
            if max_steps is not None and recorder.steps >= max_steps:
                raise StepLimitExceeded(f"more than {max_steps} simulation steps")
            requested = np.array(d.ctrl, dtype=float)
            fault = recorder.check(requested)
            if fault:
                raise TorqueLimitFault(fault)
            _MJ_STEP(model, d)
            recorder.sample(requested)

    mujoco.mj_step = mj_step
    try:
        yield recorder
    finally:
        mujoco.mj_step = original


class StepLimitExceeded(RuntimeError):
    """A run asked for more simulation steps than it was allowed."""


@dataclasses.dataclass
class Run:
    trace: Trace
    returned: object  # what the driving function returned (None after a fault)
    final_qpos: np.ndarray
    fault: str | None = None  # why the run was stopped early (a NaN or inf torque command), if it was
    requested: np.ndarray | None = None  # (M, nu) every torque command, a faulting last one included


def record_run(
    episode: Episode | None, drive: Callable[[mujoco.MjModel, mujoco.MjData], object], max_steps: int | None = None
) -> Run:
    """Start ``episode``, call ``drive(model, data)`` and record every step it takes."""
    model, data = start(episode)
    recorder = Recorder(model, data)
    returned = None
    try:
        with recording(model, data, recorder, max_steps):
            returned = drive(model, data)
    except TorqueLimitFault:
        pass
    requested = np.array(recorder.requested).reshape(-1, model.nu)
    return Run(recorder.trace(), returned, data.qpos.copy(), recorder.fault, requested)


def drive_torques(compute_torques: Callable[[], np.ndarray], steps: int):
    """A ``drive`` for :func:`record_run`: ``steps`` times, write ``compute_torques()`` into ctrl and step."""

    def drive(model, data):
        for _ in range(steps):
            data.ctrl[:] = compute_torques()
            mujoco.mj_step(model, data)

    return drive


def replay(episode: Episode | None, ctrl_requested: np.ndarray) -> Run:
    """Re-run ``episode`` applying the recorded torque commands (N, nu), under the same rule (NaN or inf stops)."""
    model, data = start(episode)
    recorder = Recorder(model, data)
    requested = np.asarray(ctrl_requested, dtype=float).reshape(-1, model.nu)
    for row in requested:
        if recorder.check(row):
            break
        data.ctrl[:] = row
        _MJ_STEP(model, data)
        recorder.sample(row)
    return Run(recorder.trace(), None, data.qpos.copy(), recorder.fault, requested)
