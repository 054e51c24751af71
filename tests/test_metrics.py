"""The lab's figures on small synthetic runs whose answers are known by hand."""

from __future__ import annotations

import numpy as np
import pytest

from forcelab import metrics
from forcelab.sim import Trace

DT = 0.002  # [s]
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])  # [w, x, y, z]


def make_trace(normal_force=None, tip_pos=None, tip_quat=None, ctrl_requested=None, n_contacts=None) -> Trace:
    """A Trace with only the columns a test cares about; the rest are zeros. Time starts at DT."""
    columns = [c for c in (normal_force, tip_pos, tip_quat, ctrl_requested) if c is not None]
    n = len(columns[0])
    normal_force = np.zeros(n) if normal_force is None else np.asarray(normal_force, dtype=float)
    contact_force = np.zeros((n, 3))
    contact_force[:, 2] = -normal_force  # pushing down on the table: z < 0
    if n_contacts is None:
        n_contacts = (normal_force > 0).astype(int)
    return Trace(
        time=DT * np.arange(1, n + 1),
        qpos=np.zeros((n, 7)),
        tip_pos=np.zeros((n, 3)) if tip_pos is None else np.asarray(tip_pos, dtype=float),
        tip_quat=np.tile(IDENTITY, (n, 1)) if tip_quat is None else np.asarray(tip_quat, dtype=float),
        contact_force=contact_force,
        n_contacts=np.asarray(n_contacts),
        ctrl=np.zeros((n, 7)),
        ctrl_requested=np.zeros((n, 7)) if ctrl_requested is None else np.asarray(ctrl_requested, dtype=float),
    )


def quat_about_z(angle: float) -> np.ndarray:
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


# --- contact -------------------------------------------------------------------------------------


def test_normal_force_is_minus_the_z_force_on_the_table():
    trace = make_trace(normal_force=[0.0, 3.0, 10.0])
    np.testing.assert_array_equal(trace.contact_force[:, 2], [0.0, -3.0, -10.0])
    np.testing.assert_array_equal(trace.normal_force, [0.0, 3.0, 10.0])


def test_first_contact_is_the_first_sample_touching_with_a_positive_force():
    trace = make_trace(normal_force=[0, 0, 0, 2, 5, 0, 4])
    assert metrics.first_contact_index(trace) == 3
    assert metrics.first_contact_index(trace, start=5) == 6
    assert metrics.first_contact_index(make_trace(normal_force=np.zeros(10))) is None


def test_a_contact_that_pushes_with_no_force_does_not_count():
    # a contact point exists but carries no load; and a force with no contact is a contradiction: neither counts
    trace = make_trace(normal_force=[0.0, 1e-9, 2.0, 2.0], n_contacts=[1, 1, 0, 1])
    np.testing.assert_array_equal(metrics.in_contact(trace), [False, False, False, True])
    assert metrics.first_contact_index(trace) == 3


def test_contact_kept_fraction_counts_samples_from_start_to_the_end():
    force = np.r_[np.zeros(10), np.full(10, 5.0)]  # 10 steps in the air, then 10 in contact
    force[15] = 0.0  # one bounce
    trace = make_trace(normal_force=force)
    assert metrics.contact_kept_fraction(trace, start=10) == pytest.approx(9 / 10)
    assert metrics.contact_kept_fraction(trace, start=16) == 1.0
    assert metrics.contact_kept_fraction(trace, start=0) == pytest.approx(9 / 20)
    assert metrics.contact_kept_fraction(trace, start=20) == 0.0  # an empty window keeps nothing


# --- force figures -------------------------------------------------------------------------------


def test_settling_time_is_when_the_force_enters_the_band_for_good():
    # 0 N for 10 steps, then 20 N (overshoot) for 5, 12 N for 5, then 10 N to the end; band 10 ± 0.5 N
    force = np.r_[np.zeros(10), np.full(5, 20.0), np.full(5, 12.0), np.full(30, 10.0)]
    trace = make_trace(normal_force=force)
    assert metrics.settling_time(trace, target=10.0, tolerance=0.5, start=10) == pytest.approx(10 * DT)
    assert metrics.settling_time(trace, target=10.0, tolerance=0.5, start=20) == 0.0  # already settled
    assert metrics.settling_time(trace, target=10.0, tolerance=2.5, start=10) == pytest.approx(5 * DT)  # 12 N is in


def test_a_force_that_leaves_the_band_at_the_end_never_settled():
    force = np.r_[np.full(20, 10.0), [13.0]]
    trace = make_trace(normal_force=force)
    assert metrics.settling_time(trace, target=10.0, tolerance=0.5, start=0) == float("inf")
    assert metrics.settling_time(trace, target=10.0, tolerance=0.5, start=len(force)) == float("inf")  # no samples


def test_steady_and_peak_force():
    force = np.r_[np.full(100, 30.0), np.tile([9.0, 11.0], 125)]  # last 0.5 s (250 samples): 10 ± 1 N
    trace = make_trace(normal_force=force)
    mean, std = metrics.steady_normal_force(trace, seconds=0.5)
    assert mean == pytest.approx(10.0)
    assert std == pytest.approx(1.0)
    assert metrics.peak_normal_force(trace) == 30.0
    assert metrics.peak_normal_force(trace, start=100) == 11.0
    assert metrics.peak_normal_force(trace, start=len(force)) == 0.0


# --- geometry ------------------------------------------------------------------------------------


def _circle(center, radius, angles, z=0.41):
    return np.column_stack(
        [center[0] + radius * np.cos(angles), center[1] + radius * np.sin(angles), np.full_like(angles, z)]
    )


def test_radial_error_is_the_signed_distance_from_the_circle():
    center = np.array([0.45, 0.1])
    angles = np.linspace(0.0, 2 * np.pi, 40)
    on_circle = make_trace(tip_pos=_circle(center, 0.05, angles))
    np.testing.assert_allclose(metrics.radial_error(on_circle, center, 0.05), 0.0, atol=1e-12)
    outside = make_trace(tip_pos=_circle(center, 0.052, angles))
    np.testing.assert_allclose(metrics.radial_error(outside, center, 0.05), 0.002, atol=1e-12)  # [m] outside > 0
    inside = make_trace(tip_pos=_circle(center, 0.047, angles))
    np.testing.assert_allclose(metrics.radial_error(inside, center, 0.05, rows=slice(5, 10)), -0.003, atol=1e-12)
    assert len(metrics.radial_error(inside, center, 0.05, rows=slice(5, 10))) == 5


def test_angle_swept_unwraps_through_plus_minus_pi():
    center = np.array([0.45, 0.0])
    once_round = make_trace(tip_pos=_circle(center, 0.05, np.linspace(0.0, 2 * np.pi, 50)))
    assert metrics.angle_swept(once_round, center) == pytest.approx(2 * np.pi)
    # from 170° to 190° (crossing the ±180° cut) is 20°, not 340°
    across_cut = make_trace(tip_pos=_circle(center, 0.05, np.radians(np.linspace(170.0, 190.0, 11))))
    assert metrics.angle_swept(across_cut, center) == pytest.approx(np.radians(20.0))
    clockwise = make_trace(tip_pos=_circle(center, 0.05, np.linspace(0.0, -1.5 * np.pi, 30)))
    assert metrics.angle_swept(clockwise, center) == pytest.approx(1.5 * np.pi)
    assert metrics.angle_swept(clockwise, center, rows=slice(0, 1)) == 0.0


def test_angle_swept_is_the_net_angle_so_going_back_and_forth_sweeps_nothing():
    center = np.array([0.45, 0.0])
    there_and_back = np.r_[np.linspace(0.0, np.pi / 2, 20), np.linspace(np.pi / 2, 0.0, 20)]
    trace = make_trace(tip_pos=_circle(center, 0.05, there_and_back))
    assert metrics.angle_swept(trace, center) == pytest.approx(0.0, abs=1e-12)


def test_position_error_over_chosen_axes():
    trace = make_trace(tip_pos=[[0.45, 0.0, 0.41], [0.453, 0.004, 0.40]])
    x_ref = np.array([0.45, 0.0, 0.41])
    np.testing.assert_allclose(metrics.position_error(trace, x_ref), [0.0, np.sqrt(0.003**2 + 0.004**2 + 0.01**2)])
    np.testing.assert_allclose(metrics.position_error(trace, x_ref, axes=(0, 1)), [0.0, 0.005])


# --- orientation ---------------------------------------------------------------------------------


def test_rotation_angle_between_quaternions():
    assert metrics.rotation_angle(IDENTITY, quat_about_z(0.3)) == pytest.approx(0.3)
    assert metrics.rotation_angle(quat_about_z(0.1), quat_about_z(-0.2)) == pytest.approx(0.3)
    assert metrics.rotation_angle(IDENTITY, quat_about_z(np.pi)) == pytest.approx(np.pi)
    assert metrics.rotation_angle(quat_about_z(0.2), quat_about_z(0.2)) == pytest.approx(0.0, abs=1e-7)


def test_q_and_minus_q_are_the_same_orientation():
    q = quat_about_z(0.3)
    assert metrics.rotation_angle(q, -q) == pytest.approx(0.0, abs=1e-7)
    assert metrics.rotation_angle(IDENTITY, -q) == pytest.approx(0.3)  # not 2π - 0.3
    # a rotation past π is the shorter one the other way
    assert metrics.rotation_angle(IDENTITY, quat_about_z(1.5 * np.pi)) == pytest.approx(0.5 * np.pi)


def test_rotation_angle_works_row_by_row_and_orientation_drift_uses_it():
    quats = np.array([quat_about_z(a) for a in (0.0, 0.01, -0.02)])
    quats[1] *= -1  # the sign MuJoCo happens to pick must not matter
    np.testing.assert_allclose(metrics.rotation_angle(quats, IDENTITY), [0.0, 0.01, 0.02], atol=1e-7)
    trace = make_trace(tip_quat=quats)
    np.testing.assert_allclose(metrics.orientation_drift(trace, IDENTITY), [0.0, 0.01, 0.02], atol=1e-7)


# --- torque limits -------------------------------------------------------------------------------

CTRLRANGE = np.array([[-87.0, 87.0]] * 4 + [[-12.0, 12.0]] * 3)  # [N·m]


def test_torque_limit_excess_is_the_worst_overshoot_of_any_actuator_limit():
    within = np.tile([87.0, -87.0, 50.0, 0.0, 12.0, -12.0, 1.0], (3, 1))
    assert metrics.torque_limit_excess(make_trace(ctrl_requested=within), CTRLRANGE) == 0.0
    over = within.copy()
    over[1, 4] = 13.5  # a wrist joint 1.5 N·m over its 12 N·m limit
    over[2, 0] = -88.0  # a shoulder joint 1 N·m under its -87 N·m limit
    assert metrics.torque_limit_excess(make_trace(ctrl_requested=over), CTRLRANGE) == pytest.approx(1.5)
    # 50 N·m is fine on a shoulder, not on a wrist: each actuator has its own limit
    wrist = np.zeros((1, 7))
    wrist[0, 6] = 50.0
    assert metrics.torque_limit_excess(make_trace(ctrl_requested=wrist), CTRLRANGE) == pytest.approx(38.0)


def test_a_nan_or_infinite_torque_is_an_infinite_excess():
    for bad in (np.nan, np.inf, -np.inf):
        ctrl = np.zeros((4, 7))
        ctrl[2, 3] = bad
        assert metrics.torque_limit_excess(make_trace(ctrl_requested=ctrl), CTRLRANGE) == float("inf"), bad


def test_an_empty_trace_exceeds_nothing():
    assert metrics.torque_limit_excess(make_trace(ctrl_requested=np.zeros((0, 7))), CTRLRANGE) == 0.0


def test_window_from_end_counts_seconds_in_samples():
    trace = make_trace(normal_force=np.zeros(1000))
    window = metrics.window_from_end(trace, 0.5)
    assert (window.start, window.stop) == (750, 1000)
    assert metrics.window_from_end(trace, 10.0) == slice(0, 1000)
