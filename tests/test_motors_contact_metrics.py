"""The motor-current model (what a real arm reports about its torques) and the multi-contact figures."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from forcelab import contact_metrics, estimation_contact, motors, scene


@pytest.fixture(scope="module")
def pressed():
    """The core scene at home with a steady torque command, stepped once (actuator_force is what was applied)."""
    model, data = scene.make_scene()
    data.ctrl[:] = data.qfrc_bias + np.linspace(-1.0, 1.0, model.nu)  # [N·m]
    mujoco.mj_step(model, data)
    return model, data


def test_noise_free_currents_times_the_torque_constant_give_the_applied_torque_to_one_adc_count(pressed):
    model, data = pressed
    sensor = motors.current_sensor(model, motors.MotorModel(torque_noise=0.0))
    currents = sensor.read(data)
    np.testing.assert_allclose(currents * sensor.torque_constants, data.actuator_force,
                               atol=0.5 * motors.CURRENT_RESOLUTION * max(motors.TORQUE_CONSTANTS))  # fmt: skip
    assert np.allclose(currents / motors.CURRENT_RESOLUTION, np.round(currents / motors.CURRENT_RESOLUTION))


def test_a_torque_above_the_limit_is_read_as_the_clamped_torque_the_motor_applied():
    model, data = scene.make_scene()
    data.ctrl[:] = 1000.0  # [N·m] MuJoCo clamps to ctrlrange
    mujoco.mj_step(model, data)
    exact = motors.MotorModel(torque_noise=0.0, current_resolution=0.0)
    torques = motors.current_sensor(model, exact).read_torques(data)
    np.testing.assert_allclose(torques, model.actuator_ctrlrange[:, 1])


def test_the_noise_is_0_05_nm_per_joint_and_the_stream_repeats_with_its_seed(pressed):
    model, data = pressed
    sensor = motors.current_sensor(model)
    readings = np.array([sensor.read_torques(data) for _ in range(4000)])
    np.testing.assert_allclose(readings.std(axis=0), motors.TORQUE_NOISE, rtol=0.1)
    np.testing.assert_allclose(readings.mean(axis=0), data.actuator_force, atol=0.01)
    again = motors.current_sensor(model)
    np.testing.assert_array_equal(again.read_torques(data), readings[0])
    other = motors.current_sensor(model, motors.MotorModel(seed=1))
    assert not np.array_equal(other.read_torques(data), readings[0])


def test_motor_model_round_trips_through_a_dict():
    model = motors.MotorModel(torque_noise=0.1, seed=3)
    assert motors.MotorModel.from_dict(model.as_dict()) == model


def test_the_true_cop_is_the_normal_force_weighted_mean_of_the_contact_points():
    forces = np.array([[0, 0, -6.0], [0, 0, -2.0]])  # [N] on the table
    points = np.array([[0.53, 0.0, 0.40], [0.47, 0.02, 0.40]])  # [m]
    cop = contact_metrics.center_of_pressure_truth(forces, points, origin_world=[0.5, 0.0, 0.405])
    np.testing.assert_allclose(cop, [(6 * 0.03 - 2 * 0.03) / 8, 2 * 0.02 / 8])
    nothing = contact_metrics.center_of_pressure_truth(np.zeros((0, 3)), np.zeros((0, 3)), [0, 0, 0])
    np.testing.assert_array_equal(nothing, 0.0)


def test_foot_force_ratio_is_inf_with_a_foot_off_the_table():
    assert contact_metrics.foot_force_ratio([5.0, 6.0, 5.5, 4.0]) == pytest.approx(1.5)
    assert contact_metrics.foot_force_ratio([5.0, 6.0, 0.0, 4.0]) == float("inf")


def test_a_first_order_rise_gives_its_time_constant_despite_a_delay():
    time = np.arange(0.0, 0.3, 0.002)
    tau, delay = 0.02, 0.004  # [s]
    response = np.where(time >= 0.1 + delay, 1.0 - np.exp(-(time - 0.1 - delay) / tau), 0.0)
    assert contact_metrics.first_order_time_constant(time, response, 0.1) == pytest.approx(tau, rel=0.02)


def test_the_labs_per_contact_ground_truth_is_withheld_while_the_grader_asks_the_student_for_it():
    from forcelab.scene import tool_contacts as taken_at_import  # a student's module may hold it by name

    model, data = scene.make_scene({"asset": scene.FLAT_TOOL_ASSET})
    mujoco.mj_forward(model, data)
    with scene.ground_truth_withheld("contact_forces"):
        for function in (taken_at_import, scene.tool_contacts, scene.foot_forces, scene.tip_contact_force):
            with pytest.raises(scene.GroundTruthWithheld, match="contact_forces called .*mj_contactForce"):
                function(model, data)
    forces, points, geoms = taken_at_import(model, data)  # given back afterwards
    assert forces.shape == points.shape and len(geoms) == len(forces)


def test_a_test_wrench_built_from_its_cop_has_that_cop():
    """t = p x f for a force f at p = (x, y, surface_z): its x, y rows give the CoP back; the twist adds only t_z."""
    force, cop, surface_z = np.array([1.0, -2.0, -15.0]), np.array([-0.006, -0.009]), -0.005  # [N], [m], [m]
    wrench = estimation_contact.wrench_with_cop(force, cop, surface_z, torque_z=0.01)
    t = wrench[3:]
    p_x = (surface_z * force[0] - t[1]) / force[2]
    p_y = (t[0] + surface_z * force[1]) / force[2]
    np.testing.assert_allclose([p_x, p_y], cop, atol=1e-12)
    np.testing.assert_allclose(wrench[:3], force)
