"""Public self-checks of notebook 08 (variable impedance): the interface, the rate limit and the tank's ledger.

The grader runs the whole press-and-slide task on hidden table heights and an adversarial stiffness
schedule; these checks take a few control steps in free air.
"""

from __future__ import annotations

import numpy as np

from forcelab import scene, tasks
from forcelab.selfcheck._common import Report, stop_if_not_implemented

DT = 0.002  # [s]
LEDGER_TOLERANCE = 1e-6  # [J]


def _controller(VariableImpedanceController):
    model, data = scene.make_scene()
    ids = scene.ids(model)
    return VariableImpedanceController(model, data, ids["ee_body"], ids["force_sensor"])


def _check_interface(VariableImpedanceController) -> tuple[bool, str]:
    controller = _controller(VariableImpedanceController)
    missing = [
        name
        for name in ("phase_stiffness", "K", "phase", "tank_energy", "tank_min", "tank_max", "stiffness_rate")
        if not hasattr(controller, name)
    ]
    if missing:
        return False, f"missing attributes: {', '.join(missing)}"
    if set(controller.phase_stiffness) != {"free", "approach", "contact", "retract"}:
        return False, f"phase_stiffness has phases {sorted(controller.phase_stiffness)}"
    if np.asarray(controller.K, dtype=float).shape != (6,):
        return False, f"K has shape {np.asarray(controller.K).shape}, expected (6,) (the diagonal)"
    if not controller.tank_min <= controller.tank_energy <= controller.tank_max:
        return False, f"tank_energy {controller.tank_energy} J is outside [tank_min, tank_max]"
    return True, "phases, K (6,), tank within its bounds"


def _check_rate_limit(VariableImpedanceController) -> tuple[bool, str]:
    """Ask for a much softer free-space stiffness: K may change by at most stiffness_rate * dt in one step."""
    controller = _controller(VariableImpedanceController)
    data = controller.data
    x, quat = data.xpos[controller.ee_body_id].copy(), data.xquat[controller.ee_body_id].copy()
    before = np.asarray(controller.K, dtype=float).copy()
    target = list(controller.phase_stiffness["free"])
    target[0] = before[0] / 10.0
    controller.phase_stiffness["free"] = target
    tau = np.asarray(controller.compute_torques(x, quat, DT), dtype=float)
    if tau.shape != (controller.model.nu,):
        return False, f"compute_torques returned shape {tau.shape}, expected ({controller.model.nu},)"
    step = abs(float(np.asarray(controller.K, dtype=float)[0] - before[0]))
    allowed = controller.stiffness_rate * DT
    if step > allowed * (1 + 1e-6):
        return False, f"K_x changed by {step:.4g} N/m in one step; the rate limit allows {allowed:.4g} N/m"
    return True, f"K_x changed by {step:.3g} N/m in one step (limit {allowed:.3g})"


def _check_run(run_variable_impedance, VariableImpedanceController) -> tuple[bool, str]:
    controller = _controller(VariableImpedanceController)
    model, data = controller.model, controller.data
    task = tasks.press_and_slide(model, data)
    short = type(task)(task.segments[:1], task.quat, task.expected_contact_z)
    history = run_variable_impedance(controller, short, DT)
    steps = int(round(short.duration / DT))
    expected = {"time": (steps,), "x": (steps, 3), "force": (steps, 3), "K": (steps, 6), "tank_energy": (steps,)}
    for key in ("tank_inflow", "tank_paid", "tank_spilled", "phase"):
        expected[key] = (steps,)
    for key, shape in expected.items():
        if key not in history:
            return False, f"the history has no '{key}' (keys: {sorted(history)})"
        if np.asarray(history[key]).shape != shape:
            return False, f"history['{key}'] has shape {np.asarray(history[key]).shape}, expected {shape}"
    energy = np.asarray(history["tank_energy"], dtype=float)
    inflow, paid, spilled = (np.asarray(history[k], dtype=float) for k in ("tank_inflow", "tank_paid", "tank_spilled"))
    initial = energy[0] - inflow[0] + paid[0] + spilled[0]
    residual = np.abs(energy - (initial + inflow - paid - spilled)).max()
    if residual > LEDGER_TOLERANCE:
        return False, f"the tank's ledger does not close: energy - (initial + in - paid - spilled) = {residual:.3g} J"
    return True, "run_variable_impedance records every key; the tank's ledger closes"


def run_all(VariableImpedanceController, run_variable_impedance=None) -> None:
    """All public checks of notebook 08; raises SelfCheckFailed if any fails."""
    namespace = getattr(getattr(VariableImpedanceController, "compute_torques", None), "__globals__", {})
    run_variable_impedance = run_variable_impedance or namespace.get("run_variable_impedance")
    stop_if_not_implemented(lambda: _controller(VariableImpedanceController), "VariableImpedanceController.__init__")
    report = Report("Public self-checks of the variable impedance controller (the grader runs more)")
    report.run("attributes: phases, stiffness, tank", lambda: _check_interface(VariableImpedanceController))
    report.run("compute_torques: stiffness rate limit", lambda: _check_rate_limit(VariableImpedanceController))
    if run_variable_impedance is not None:
        report.run(
            "run_variable_impedance: history and ledger",
            lambda: _check_run(run_variable_impedance, VariableImpedanceController),
        )
    report.finish()
