"""The extension references' figures (07 admittance control, 08 variable impedance), beside the issue's targets.

Run it from the repository root::

    .venv/bin/python benchmarks/extensions.py

It runs ``solutions/admittance_controller.py`` and ``solutions/variable_impedance.py`` (generated from
the instructor notebooks of ``lab07_extensions``) through the experiments the notebooks and the
grader use (:mod:`forcelab.extensions`), measured on the ground truth of each run (the tip's pose and
MuJoCo's tip-table contact force; never the wrist sensor). Rows marked "(teaching)" are figures the
notebooks quote, printed beside the number the issue quotes; the others have pass/fail targets, and
the script exits with status 1 if one is missed. ``tests/test_extensions_admittance_figures.py``
asserts the pass/fail rows through :func:`extension_figures` (``teaching=False``).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from forcelab import extensions, scene, sim, tasks
from forcelab.experiments import DT

ROOT = Path(__file__).resolve().parent.parent
SOLUTIONS = ROOT / "solutions"

STIFFNESS_TOLERANCE = 0.03  # [-] rendered static stiffness within 3 % of K_a
FREQUENCY_TOLERANCE = 0.10  # [-] step response natural frequency within 10 % of sqrt(K_a / M_a)
OVERSHOOT_TOLERANCE = 0.05  # [-] overshoot within 5 points of the model's
STEP_DAMPING_RATIO = 0.2  # [-] of the step-response test (an overshoot worth measuring)
FRICTION_TOLERANCE = 0.001  # [m] static error with joint friction within 1 mm of the friction-free case
RIPPLE_LIMIT = 0.5  # [N] force std while pressing the shipped table
TRACKING_LIMIT = 0.002  # [m] free-space tracking error at 10 cm/s
APPROACH_LIMIT = 1.5  # [s] from 5 cm above the expected surface to contact
PEAK_RATIO_LIMIT = 2.0  # [-] first-contact peak over the steady contact force
STEADY_TOLERANCE = 0.10  # [-] steady contact force within 10 % of K_contact x penetration
JUMP_LIMIT = 1.0  # [N] force change within 10 ms of a stiffness change
LEDGER_TOLERANCE = 0.01  # [-] the tank's bookkeeping closes within 1 % of its throughput
TABLE_OFFSETS = (-tasks.SURFACE_UNCERTAINTY, 0.0, tasks.SURFACE_UNCERTAINTY)  # [m] hidden table heights
INNER_STIFFNESSES = (3000.0, 10000.0)  # [N/m] inner loops without integral, for the series-compliance figure
MAP_MASSES = (0.5, 2.0, 5.0, 10.0)  # [kg] the stability map's virtual masses
MAP_TIMECONSTS = (0.004, 0.01, 0.02)  # [s] the stability map's table solref timeconsts
IMPACTS = ((200.0, 0.02, 12.7), (200.0, 0.05, 51.0), (200.0, 0.10, 141.0), (2000.0, 0.05, 105.0))  # K, v, issue's N


class Row(NamedTuple):
    group: str  # "admittance", "variable_impedance", "teaching"
    name: str
    measured: float
    unit: str
    target: str
    passed: bool


GROUPS = {
    "admittance": "07 · Admittance control",
    "variable_impedance": "08 · Variable impedance",
    "teaching": "Figures the notebooks quote (no pass/fail)",
}


def reference_lab() -> extensions.ExtensionLab:
    """The reference solutions (core and extensions) from ``solutions/`` (put first on ``sys.path``)."""
    if str(SOLUTIONS) not in sys.path:
        sys.path.insert(0, str(SOLUTIONS))
    return extensions.ExtensionLab.from_modules()


def _within(group, name, value, unit, expected, tolerance, scale=1.0) -> Row:
    ok = abs(value - expected) <= tolerance * abs(expected)
    return Row(group, name, value * scale, unit, f"{expected * scale:.4g} {unit} ± {tolerance:.0%}", bool(ok))


def _below(group, name, value, unit, limit, scale=1.0) -> Row:
    return Row(group, name, value * scale, unit, f"< {limit * scale:g} {unit}", bool(value < limit))


def _teaching(name, value, unit, quoted) -> Row:
    return Row("teaching", name, float(value), unit, f"issue quotes {quoted}", True)


def admittance_rows(lab) -> list[Row]:
    rows = []
    for axis in range(6):
        load = 5.0 if axis < 3 else 0.5  # [N] or [N·m]
        push = extensions.AdmittancePush(axis=axis, load=load, duration=2.0)
        figures = push.run(lab).figures
        commanded = push.stiffness[0 if axis < 3 else 1]
        unit = "N/m" if axis < 3 else "N·m/rad"
        label = ("x", "y", "z", "rx", "ry", "rz")[axis]
        rows.append(_within("admittance", f"rendered static stiffness, {label}", figures["stiffness"], unit, commanded,
                            STIFFNESS_TOLERANCE))  # fmt: skip

    mass, stiffness = push.mass[0], push.stiffness[0]
    step = extensions.AdmittancePush(
        axis=0, load=5.0, damping=(2 * STEP_DAMPING_RATIO * np.sqrt(mass * stiffness), 2.0), duration=3.0
    )
    figures, expected = step.run(lab).figures, step.expected()
    label = f"5 N step, M_a {mass:g} kg, zeta {STEP_DAMPING_RATIO:g}: natural frequency"
    rows.append(_within("admittance", label, figures["natural_frequency"], "rad/s", expected["natural_frequency"],
                        FREQUENCY_TOLERANCE))  # fmt: skip
    rows.append(
        Row("admittance", "5 N step: overshoot", figures["overshoot"] * 100, "%",
            f"{expected['overshoot'] * 100:.1f} % ± {OVERSHOOT_TOLERANCE * 100:g} points",
            bool(abs(figures["overshoot"] - expected["overshoot"]) <= OVERSHOOT_TOLERANCE))
    )  # fmt: skip

    deflections = {}
    for controller in ("admittance", "impedance"):
        for label, variant in (("free", None), ("friction", extensions.FRICTION_VARIANT)):
            push = extensions.AdmittancePush(axis=0, load=5.0, variant=variant, controller=controller, duration=3.0)
            deflections[controller, label] = push.run(lab).figures["deflection"]
    change = abs(deflections["admittance", "friction"] - deflections["admittance", "free"])
    rows.append(_below("admittance", "joint friction 1 N·m: static error change under 5 N (admittance)", change, "mm",
                       FRICTION_TOLERANCE, 1e3))  # fmt: skip
    change_impedance = abs(deflections["impedance", "friction"] - deflections["impedance", "free"])
    rows.append(Row("teaching", "joint friction 1 N·m: static error change, notebook-3 impedance, same K",
                    change_impedance * 1e3, "mm", "(comparison)", True))  # fmt: skip

    press = extensions.AdmittancePress().run(lab).figures
    rows.append(_below("admittance", "10 N press on the shipped table (reference M_a): force ripple",
                       press["force_std"], "N std", RIPPLE_LIMIT))  # fmt: skip
    rows.append(Row("teaching", "10 N press: steady force", press["steady_force"], "N", "10 N", True))
    return rows


def _deflection_without_inner_integral(lab, Kp_times_mass: float, mass: float) -> float:
    """Static deflection [m] under 5 N along x, the reference's inner loop without its integral.

    ``Kp_times_mass`` [N/m]: the inner PD's gain is this over Lambda_xx (the arm's task-space mass
    along x). ``mass`` [kg]: the virtual mass; a huge one freezes the compliant frame, so the
    deflection is the inner loop's own.
    """
    episode = sim.Episode(tip_force=(5.0, 0.0, 0.0))

    def drive(model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        ids = scene.ids(model)
        controller = lab.AdmittanceController(model, data, ids["ee_body"], ids["force_sensor"])
        controller.set_admittance((mass, 0.05), extensions.ADMITTANCE_DEFAULT_STIFFNESS)
        jac_pos, jac_rot = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacBody(model, data, jac_pos, jac_rot, ids["ee_body"])
        J = np.vstack([jac_pos, jac_rot])
        J_Minv = np.zeros_like(J)
        mujoco.mj_solveM(model, data, J_Minv, J)
        Lambda_xx = np.linalg.inv(J_Minv @ J.T)[0, 0]  # [kg]
        controller.Ki_inner = 0.0
        controller.Kp_inner = Kp_times_mass / Lambda_xx  # [1/s²]
        controller.Kd_inner = 2.0 * np.sqrt(controller.Kp_inner)  # [1/s]
        for _ in range(int(round(3.0 / DT))):
            data.ctrl[:] = controller.compute_torques(x_home, quat_home, None, DT)
            mujoco.mj_step(model, data)

    run = sim.record_run(episode, drive)
    model, data = sim.start(episode)
    x_home, _ = tasks.home_pose(model, data)
    return float(run.trace.tip_pos[-50:, 0].mean() - x_home[0])


def inner_loop_rows(lab) -> list[Row]:
    """The inner loop's compliance adds in series: without the integral, K_a = 300 N/m renders less.

    The inner loop's own stiffness K_inner is measured with the compliant frame frozen (a huge
    virtual mass); its gain is scaled once so that K_inner is the target (Lambda_xx Kp alone is not
    the static stiffness: the other joints and the nullspace yield too). The rendered stiffness with
    M_a = 5 kg is then compared with 1 / (1/K_a + 1/K_inner).
    """
    rows = []
    K_a = extensions.ADMITTANCE_DEFAULT_STIFFNESS[0]
    for inner, quoted in zip(INNER_STIFFNESSES, ("273 N/m over 3000 N/m", "291 N/m over 10000 N/m")):
        gain = inner * inner / (5.0 / _deflection_without_inner_integral(lab, inner, 1e9))  # linear in the gain
        K_inner = 5.0 / _deflection_without_inner_integral(lab, gain, 1e9)
        rendered = 5.0 / _deflection_without_inner_integral(lab, gain, extensions.ADMITTANCE_DEFAULT_MASS[0])
        series = 1.0 / (1.0 / K_a + 1.0 / K_inner)
        rows.append(_teaching(f"no inner integral, inner loop measured at {K_inner:.0f} N/m: rendered K_a 300 N/m "
                              f"(series formula {series:.0f} N/m)", rendered, "N/m", quoted))  # fmt: skip
    return rows


def variable_impedance_rows(lab) -> list[Row]:
    rows = []
    group = "variable_impedance"
    for offset in TABLE_OFFSETS:
        f = extensions.VariableImpedanceTask(table_offset=offset).run(lab).figures
        table = f"table {offset * 1e3:+.0f} mm"
        rows += [
            _below(group, f"{table}: free-space tracking error at 10 cm/s", f["free_tracking_error"], "mm",
                   TRACKING_LIMIT, 1e3),
            _below(group, f"{table}: approach from 5 cm above the expected surface to contact", f["approach_time"],
                   "s", APPROACH_LIMIT),
            Row(group, f"{table}: first-contact peak / steady force ({f['first_peak']:.1f}/{f['steady_force']:.2f} N)",
                f["peak_ratio"], "x", f"< {PEAK_RATIO_LIMIT:g}x", bool(f["peak_ratio"] < PEAK_RATIO_LIMIT)),
            _within(group, f"{table}: steady contact force vs K_contact x penetration", f["steady_force"], "N",
                    f["expected_force"], STEADY_TOLERANCE),
            Row(group, f"{table}: tank lowest value above tank_min", f["tank_margin"], "J", ">= 0",
                bool(f["tank_margin"] >= 0.0)),
            _below(group, f"{table}: tank ledger residual", f["ledger_residual"], "of throughput", LEDGER_TOLERANCE),
        ]  # fmt: skip
    f = extensions.TankAdversary().run(lab).figures
    available = f["tank_available"]  # [J] what the tank could pay (above tank_min) when the adversary asked
    rows += [
        _below(group, "adversary (K_z x10 at 2 cm): largest force jump within 10 ms of a stiffness change",
               f["force_jump"], "N", JUMP_LIMIT),
        Row(group, f"adversary: energy paid (ground truth 1/2 dK e^2; {f['energy_requested']:.3f} J asked)",
            f["energy_paid"], "J", f"<= tank content {available:.3f} J", bool(f["energy_paid"] <= available + 1e-6)),
        Row(group, "adversary: tank drop vs the energy paid", f["tank_drop"], "J", f"{f['energy_paid']:.4f} J ± 5 %",
            bool(abs(f["tank_drop"] - f["energy_paid"]) <= 0.05 * abs(f["energy_paid"]) + 1e-6)),
        Row(group, "adversary: tank lowest value above tank_min", f["tank_margin"], "J", ">= 0",
            bool(f["tank_margin"] >= 0.0)),
        _below(group, "adversary: tank ledger residual", f["ledger_residual"], "of throughput", LEDGER_TOLERANCE),
        Row("teaching", "adversary: K_z before -> after (throttled by the tank)", f["stiffness_after"], "N/m",
            f"from {f['stiffness_before']:.0f} N/m, asked x10", True),
    ]  # fmt: skip
    return rows


def teaching_rows(lab) -> list[Row]:
    """The figures the notebooks quote: the stability map, the inner loop in series, the impacts."""
    rows = []
    for timeconst in MAP_TIMECONSTS:
        ripples = [
            extensions.AdmittancePress(mass=(m, 0.05), table_solref=(timeconst, 1.0), duration=2.0)
            .run(lab)
            .figures["force_std"]
            for m in MAP_MASSES
        ]
        cells = ", ".join(f"{m:g} kg: {r:.2g}" for m, r in zip(MAP_MASSES, ripples))
        stable = [m for m, r in zip(MAP_MASSES, ripples) if r < RIPPLE_LIMIT]
        rows.append(Row("teaching", f"stability map, table timeconst {timeconst * 1e3:g} ms: ripple [N] ({cells})",
                        min(stable) if stable else float("nan"), "kg", "lightest stable M_a", True))  # fmt: skip
    rows += inner_loop_rows(lab)
    for stiffness, speed, quoted in IMPACTS:
        f = extensions.ImpactPress(stiffness=stiffness, speed=speed).run(lab).figures
        rows.append(_teaching(f"impedance K {stiffness:g} N/m, set-point at {speed * 100:g} cm/s, 5 cm deep: "
                              f"first-contact peak (steady {f['steady_force']:.1f} N)", f["first_peak"], "N",
                              f"{quoted:g} N"))  # fmt: skip
    rows.append(_teaching("reference ForceController aimed 10 cm below home (lab text), 10 N: first-contact peak",
                          force_controller_lab_target_peak(), "N", "about 139 N"))  # fmt: skip
    return rows


def force_controller_lab_target_peak() -> float:
    """First-contact peak [N] of the core reference ForceController aimed where the lab text aims (10 cm below home)."""
    from force_controller import ForceController  # the reference, from solutions/

    def drive(model, data):
        ids = scene.ids(model)
        controller = ForceController(model, data, ids["ee_body"], ids["force_sensor"])
        controller.set_force_axis("z")
        x_home, quat_home = tasks.home_pose(model, data)
        x_des = x_home - np.array([0.0, 0.0, 0.1])
        F_des = np.array([0.0, 0.0, -10.0, 0.0, 0.0, 0.0])
        for _ in range(int(round(3.0 / DT))):
            data.ctrl[:] = controller.compute_torques(x_des, quat_home, F_des, DT)
            mujoco.mj_step(model, data)

    trace = sim.record_run(sim.Episode(), drive).trace
    first = np.flatnonzero(trace.normal_force > 0)
    return float(trace.normal_force[first[0] : first[0] + int(0.5 / DT)].max()) if first.size else 0.0


def extension_figures(lab=None, teaching: bool = True) -> list[Row]:
    """Every row; ``teaching=False`` leaves out the figures without a target (the slower half)."""
    lab = lab or reference_lab()
    return admittance_rows(lab) + variable_impedance_rows(lab) + (teaching_rows(lab) if teaching else [])


def main() -> int:
    lab = reference_lab()
    started = time.perf_counter()
    rows = []
    for group, function in (
        ("07", admittance_rows),
        ("08", variable_impedance_rows),
        ("teaching", teaching_rows),
    ):
        t0 = time.perf_counter()
        rows += function(lab)
        print(f"[{group} measured in {time.perf_counter() - t0:.1f} s]")
    width = max(len(row.name) for row in rows)
    for group, title in GROUPS.items():
        print(f"\n{title}")
        for row in (r for r in rows if r.group == group):
            mark = "    " if group == "teaching" else ("PASS" if row.passed else "FAIL")
            print(f"  [{mark}] {row.name:<{width}}  {row.measured:10.4g} {row.unit:<14} target {row.target}")
    failed = [row for row in rows if not row.passed]
    print(f"\n{len(rows) - len(failed)} of {len(rows)} rows pass; {time.perf_counter() - started:.0f} s in all")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
