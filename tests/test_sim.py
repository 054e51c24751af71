"""Reproducible runs: recording, replay, step limits, episodes, disturbances and the ground-truth contact force."""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import pytest

from forcelab import experiments, metrics, scene, sim, tasks
from forcelab.scene import SceneVariant

DT = 0.002  # [s]
GRAVITY = 9.81  # [m/s^2]

# A variant with every knob turned, and a start posture away from home: nothing in it is the shipped default.
VARIANT = SceneVariant(
    name="replay-test",
    table_top_z=0.41,
    friction=0.3,
    probe_mass=0.5,
    home_offset=(0.02, -0.01, 0.015, 0.01, -0.02, 0.01, 0.03),
)


def assert_traces_identical(a: sim.Trace, b: sim.Trace) -> None:
    assert len(a) == len(b), f"{len(a)} rows recorded, {len(b)} replayed"
    for field in dataclasses.fields(sim.Trace):
        recorded, replayed = getattr(a, field.name), getattr(b, field.name)
        if recorded is None and replayed is None:  # a flat-tool field, on the core scene
            continue
        assert recorded.shape == replayed.shape, field.name
        assert np.array_equal(recorded, replayed), f"trace.{field.name} differs between the run and its replay"


# --- record and replay ---------------------------------------------------------------------------


def test_replaying_the_recorded_torques_of_surface_following_is_bit_identical(reference_lab):
    lab = reference_lab
    episode = sim.Episode(variant=VARIANT, joint_torque_bias=(0.2, -0.1, 0.0, 0.1, 0.0, 0.05, 0.0))

    def drive(model, data):
        ids = scene.ids(model)
        controller = lab.ForceController(model, data, ids["ee_body"], ids["force_sensor"])
        controller.set_force_axis("z")
        x_home, quat_home = tasks.home_pose(model, data)
        path = tasks.circle_path(x_home[:2], radius=0.03, points=9)  # a short circle: 0.8 s of sliding
        return lab.surface_following(controller, path, quat_home, 5.0, dt=DT)

    run = sim.record_run(episode, drive)
    first = metrics.first_contact_index(run.trace)
    assert first is not None, "the run never touched the table"
    x_home, _ = tasks.home_pose(*sim.start(episode))
    assert metrics.angle_swept(run.trace, x_home[:2], rows=slice(first, None)) > np.pi, "the tip did not slide"
    replayed = sim.replay(episode, run.trace.ctrl_requested)
    assert_traces_identical(run.trace, replayed.trace)
    assert np.array_equal(run.final_qpos, replayed.final_qpos)


def test_replay_is_bit_identical_when_the_controller_calls_mj_forward_between_steps(reference_lab):
    lab = reference_lab
    episode = sim.Episode(variant=VARIANT)

    def drive(model, data):
        x_home, quat_home = tasks.home_pose(model, data)
        x_press = np.array([x_home[0], x_home[1], scene.contact_height(model, data) - 0.005])  # 5 mm into the table
        controller = lab.ImpedanceController(model, data, model.body("end_effector").id)
        for _ in range(600):
            mujoco.mj_forward(model, data)  # refresh kinematics and sensors to the current qpos first
            data.ctrl[:] = controller.compute_torques(x_press, quat_home)
            mujoco.mj_step(model, data)
            mujoco.mj_forward(model, data)

    run = sim.record_run(episode, drive)
    assert len(run.trace) == 600
    assert run.trace.n_contacts.any()
    replayed = sim.replay(episode, run.trace.ctrl_requested)
    assert_traces_identical(run.trace, replayed.trace)
    assert np.array_equal(run.final_qpos, replayed.final_qpos)


def test_a_trace_row_is_what_the_controller_sees_after_each_step():
    model = scene.load_model()
    top = model.actuator_ctrlrange[:, 1]

    def drive(model, data):
        for _ in range(5):
            data.ctrl[:] = top  # every actuator at its upper limit: allowed
            mujoco.mj_step(model, data)

    run = sim.record_run(None, drive)
    np.testing.assert_allclose(run.trace.time, DT * np.arange(1, 6))
    np.testing.assert_array_equal(run.trace.ctrl_requested, np.broadcast_to(top, (5, model.nu)))
    assert run.fault is None


def test_a_torque_beyond_the_actuator_range_is_applied_saturated_and_recorded_as_commanded():
    model = scene.load_model()
    command = model.actuator_ctrlrange[:, 1].copy()

    def drive(model, data, joint5=12.5):
        for step in range(10):
            data.ctrl[:] = command
            if step == 3:
                data.ctrl[4] = joint5  # [N·m] joint5's limit is 12 N·m
            mujoco.mj_step(model, data)

    run = sim.record_run(None, drive)
    assert run.fault is None and len(run.trace) == 10, "a finite command out of range does not stop the run"
    assert run.trace.ctrl_requested[3, 4] == 12.5 and run.trace.ctrl[3, 4] == 12.0
    saturated = sim.record_run(None, lambda model, data: drive(model, data, joint5=12.0))
    np.testing.assert_array_equal(run.trace.qpos, saturated.trace.qpos)  # the motor gave its limit, 12 N·m
    violation = sim.torque_limit_violation(model, run.trace)
    assert violation.actuator == "joint5" and violation.excess == pytest.approx(0.5) and violation.steps == 1
    assert violation.time == pytest.approx(3 * DT) and violation.commanded == 12.5
    assert "joint5" in violation.describe() and "12.5" in violation.describe() and "[-12, 12]" in violation.describe()
    assert sim.torque_limit_violation(model, saturated.trace).excess == 0.0
    replayed = sim.replay(None, run.requested)
    np.testing.assert_array_equal(replayed.trace.qpos, run.trace.qpos)


def test_a_nan_torque_stops_the_run():
    def drive(model, data):
        data.ctrl[:] = np.nan
        mujoco.mj_step(model, data)

    run = sim.record_run(None, drive)
    assert len(run.trace) == 0
    assert "NaN" in run.fault


def test_steps_of_another_mjdata_inside_the_recording_are_not_recorded():
    scratch_model = scene.load_model()
    scratch = mujoco.MjData(scratch_model)

    def drive(model, data):
        for _ in range(10):
            mujoco.mj_step(model, data)
            mujoco.mj_step(scratch_model, scratch)  # e.g. a student's look-ahead simulation
        mujoco.mj_step(scratch_model, scratch, 5)

    run = sim.record_run(None, drive)
    assert len(run.trace) == 10
    assert scratch.time == pytest.approx(15 * DT)  # the scratch data was still stepped


def test_nstep_steps_are_each_recorded():
    run = sim.record_run(None, lambda model, data: mujoco.mj_step(model, data, 7))
    assert len(run.trace) == 7


def test_the_step_limit_stops_a_run_and_restores_mj_step():
    original = mujoco.mj_step
    zero = sim.drive_torques(lambda: np.zeros(7), steps=100)
    assert len(sim.record_run(None, zero, max_steps=100).trace) == 100  # exactly the limit is allowed
    with pytest.raises(sim.StepLimitExceeded, match="more than 99"):
        sim.record_run(None, zero, max_steps=99)
    assert mujoco.mj_step is original, "mujoco.mj_step is still wrapped after the run"


def test_an_exception_in_the_drive_restores_mj_step():
    original = mujoco.mj_step

    def drive(model, data):
        mujoco.mj_step(model, data)
        raise ZeroDivisionError("a student's bug")

    with pytest.raises(ZeroDivisionError):
        sim.record_run(None, drive)
    assert mujoco.mj_step is original


# --- episodes and disturbances -------------------------------------------------------------------


def test_an_episode_survives_a_json_round_trip():
    episode = sim.Episode(
        variant=VARIANT,
        joint_torque_bias=tuple(0.1 * np.arange(7)),
        tip_force=(1.0, -2.0, 3.0),
        tip_torque=(0.0, 0.1, 0.0),
    )
    assert sim.Episode.from_dict(json.loads(json.dumps(episode.as_dict()))) == episode
    assert sim.Episode.from_dict(sim.Episode().as_dict()) == sim.Episode()
    assert sim.Episode.from_dict(None) == sim.Episode()


def test_a_joint_torque_bias_accelerates_the_arm_at_rest_as_m_inverse_tau():
    bias = np.array([3.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.5])  # [N·m]
    model, data = sim.start(sim.Episode(joint_torque_bias=tuple(bias)))
    np.testing.assert_array_equal(data.qfrc_applied, bias)
    mujoco.mj_forward(model, data)  # ctrl holds the arm against gravity: only the bias is left
    qacc_expected = np.zeros(model.nv)
    mujoco.mj_solveM(model, data, qacc_expected.reshape(1, -1), bias.reshape(1, -1))
    np.testing.assert_allclose(data.qacc, qacc_expected, rtol=1e-9, atol=1e-9)


def test_a_tip_force_acts_at_the_tip_as_j_transpose_f():
    force = np.array([2.0, -1.0, -5.0])  # [N] world
    model, data = sim.start(sim.Episode(tip_force=tuple(force)))
    mujoco.mj_forward(model, data)
    jac_tip = np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jac_tip, None, model.body("end_effector").id)
    tau = jac_tip.T @ force
    qacc_expected = np.zeros(model.nv)
    mujoco.mj_solveM(model, data, qacc_expected.reshape(1, -1), tau.reshape(1, -1))
    np.testing.assert_allclose(data.qacc, qacc_expected, rtol=1e-9, atol=1e-9)


def test_disturbances_stay_applied_for_the_whole_run():
    episode = sim.Episode(joint_torque_bias=(1.0,) * 7, tip_force=(2.0, -1.0, -5.0))
    seen = []

    def drive(model, data):
        ee = model.body("end_effector").id
        for _ in range(100):
            mujoco.mj_step(model, data)
            seen.append((data.qfrc_applied.copy(), data.xfrc_applied[ee, :3].copy()))

    sim.record_run(episode, drive)
    for qfrc_applied, tip_force in seen:
        np.testing.assert_array_equal(qfrc_applied, 1.0)
        np.testing.assert_array_equal(tip_force, [2.0, -1.0, -5.0])


# --- the ground-truth contact force --------------------------------------------------------------


def test_pressing_down_with_10_n_puts_10_n_on_the_table_pointing_down(reference_lab):
    result = experiments.ForceRegulation(force=10.0, duration=3.0).run(reference_lab)
    trace = result.trace
    last = slice(len(trace) - 250, None)  # the last 0.5 s
    assert np.all(trace.n_contacts[last] == 1)
    f_on_table = trace.contact_force[last].mean(axis=0)
    np.testing.assert_allclose(f_on_table, [0.0, 0.0, -10.0], atol=0.02)  # f_z = -10 N: down, onto the table
    np.testing.assert_allclose(trace.normal_force[last], 10.0, atol=0.02)


def test_the_table_carries_the_probe_weight_plus_a_push_when_the_arm_does_not_hold_them(reference_lab):
    push = 5.0  # [N] straight down on the tip
    episode = sim.Episode(tip_force=(0.0, 0.0, -push))

    def drive(model, data):
        ee, probe = model.body("end_effector").id, model.body("probe").id
        controller = reference_lab.ImpedanceController(model, data, ee)
        x_home, quat_home = tasks.home_pose(model, data)
        x_surface = np.array([x_home[0], x_home[1], scene.contact_height(model, data)])
        probe_weight = model.body_subtreemass[probe] * model.opt.gravity  # [N] world
        jac_probe_com = np.zeros((3, model.nv))
        for k in range(1500):
            if k == 500:  # on the table now: no spring along z, the tip just rests there
                controller.K[2, 2] = 0.0
            mujoco.mj_jacSubtreeCom(model, data, jac_probe_com, probe)
            # the controller compensates gravity; give the probe's weight back to the tip
            data.ctrl[:] = controller.compute_torques(x_surface, quat_home) + jac_probe_com.T @ probe_weight
            mujoco.mj_step(model, data)

    trace = sim.record_run(episode, drive).trace
    expected = 0.45 * GRAVITY + push  # [N]
    assert trace.n_contacts[-1] == 1
    assert trace.normal_force[-1] == pytest.approx(expected, abs=1e-3)
    np.testing.assert_allclose(trace.contact_force[-1], [0.0, 0.0, -expected], atol=2e-3)


def test_no_contact_reads_zero_force():
    model, data = scene.make_scene()
    force, count = scene.tip_contact_force(model, data)
    assert count == 0
    np.testing.assert_array_equal(force, np.zeros(3))
