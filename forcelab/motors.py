"""What a real torque-controlled arm tells you about its joint torques: motor currents.

A joint drive does not measure torque; it measures its motor's current, and
the torque is ``torque_constant * current`` (the constant folds in the gear
ratio, so it is in N·m at the joint per A). The measured current carries
noise and is quantized by the drive's ADC. :class:`CurrentSensor` models that
for the scene's seven motors: it reads the torque the motors actually applied
during the last ``mj_step`` (``data.actuator_force``, after MuJoCo clamped
``ctrl`` to ``ctrlrange``), divides by the torque constant, adds Gaussian
noise from its own seeded stream and rounds to the ADC's resolution.

The noise stream is seedable and private (a ``numpy.random.Generator``), so
a run repeats exactly and the physics never depends on it: the noise is in
the *measurement* only. Notebook 09 builds a force estimate on these
currents, without the wrist sensor.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np

TORQUE_CONSTANTS = (5.0, 5.0, 5.0, 5.0, 1.0, 1.0, 1.0)  # [N·m/A] at the joint (gear included), joints 1-7
CURRENT_RESOLUTION = 0.002  # [A] one ADC count
TORQUE_NOISE = 0.05  # [N·m] standard deviation of the current noise, expressed as joint torque


@dataclasses.dataclass(frozen=True)
class MotorModel:
    """The drives' numbers: torque constants, ADC resolution, noise (as joint torque) and the noise seed."""

    torque_constants: tuple[float, ...] = TORQUE_CONSTANTS  # [N·m/A] (nu,)
    current_resolution: float = CURRENT_RESOLUTION  # [A] quantization step (0: none)
    torque_noise: float = TORQUE_NOISE  # [N·m] std of the noise on every joint, as torque
    seed: int = 0

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict | None) -> MotorModel:
        values = dict(values or {})
        if "torque_constants" in values:
            values["torque_constants"] = tuple(float(v) for v in values["torque_constants"])
        return cls(**values)


class CurrentSensor:
    """The motor currents of the scene's arm, one reading per control step.

    ``read(data)`` -> (nu,) [A]: the currents during the last ``mj_step``.
    ``torques(currents)`` -> (nu,) [N·m]: the joint torques they stand for,
    ``torque_constants * currents``. ``read_torques(data)`` does both.
    """

    def __init__(self, model: mujoco.MjModel, motors: MotorModel | dict | None = None):
        motors = motors if isinstance(motors, MotorModel) else MotorModel.from_dict(motors)
        if len(motors.torque_constants) != model.nu:
            raise ValueError(f"{len(motors.torque_constants)} torque constants for {model.nu} motors")
        self.model = model
        self.motors = motors
        self.torque_constants = np.array(motors.torque_constants, dtype=float)  # [N·m/A] (nu,)
        self.current_noise = motors.torque_noise / self.torque_constants  # [A] (nu,) std
        self.rng = np.random.default_rng(motors.seed)

    def read(self, data: mujoco.MjData) -> np.ndarray:
        """(nu,) [A] measured motor currents: applied torque / torque constant, plus noise, quantized."""
        true_currents = data.actuator_force / self.torque_constants
        measured = true_currents + self.current_noise * self.rng.standard_normal(self.model.nu)
        step = self.motors.current_resolution
        return np.round(measured / step) * step if step > 0 else measured

    def torques(self, currents: np.ndarray) -> np.ndarray:
        """(nu,) [N·m] the joint torques that ``currents`` (nu,) [A] stand for."""
        return self.torque_constants * np.asarray(currents, dtype=float)

    def read_torques(self, data: mujoco.MjData) -> np.ndarray:
        """(nu,) [N·m] the joint torques the drives report for the last step (noisy, quantized)."""
        return self.torques(self.read(data))


def current_sensor(model: mujoco.MjModel, motors: MotorModel | dict | None = None) -> CurrentSensor:
    """The arm's current sensor with the lab's drive numbers (or ``motors``)."""
    return CurrentSensor(model, motors if motors is not None else DEFAULT_MOTORS)


DEFAULT_MOTORS = MotorModel()
