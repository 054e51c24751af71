"""Hybrid position/force control of the tool tip (Lab 07-02, Step 5).

An independent solution. World axes and SI units throughout; wrenches are
[force (N); torque (N·m)]; ``F_des`` is the wrench the tip should apply ON the
environment (``[0, 0, -10, 0, 0, 0]``: push down on the table with 10 N).

The controller is a small state machine along the force direction
``n = S_f F_des / |S_f F_des|`` (world, unit):

APPROACH (guarded move, no force integration)
    A virtual target ``s_ref`` (a point on the line through the tip along
    ``n``) travels toward the expected surface ``x_des . n`` with a speed
    profile ``v = clip(approach_gain * distance, v_creep, v_max)`` (rate
    limited by ``approach_accel``), and keeps creeping at ``v_creep`` past
    it, so a surface that is lower than expected is still found gently. A
    spring-damper pulls the tip after the target; the target never leads the
    tip by more than ``approach_max_lead``, so an unexpected obstacle is
    pushed with at most ``approach_stiffness * approach_max_lead`` newtons.
    Because the tip tracks a moving target (a spring, not a pure damper), an
    unmodelled load does not stall the descent.

CONTACT (PI force control with active damping)
    Entered when the measured push along ``n`` exceeds ``contact_on``. The
    force reference is ramped smoothly from the measured force to ``F_des``
    over ``force_ramp_time``; the command along the force axes is
    ``F_ref + K_f (F_ref - F_m) + K_i * integral - D_f xdot``. The integral
    is started bumplessly from the force the approach loop was applying
    (its estimate of any unmodelled load), integrates only in contact and
    only while no actuator is saturated (conditional integration), and is
    clamped to ``integral_limit`` newtons (anti-windup). Losing contact for
    ``contact_off_time`` returns to APPROACH with the integral frozen.

The other axes (``S_p = I - S_f``: the tangential position and the whole
orientation) are held by a Cartesian PD. Gravity is compensated with
``qfrc_bias``, a posture spring acts in the dynamically consistent nullspace,
and each actuator is clipped to its own ``ctrlrange``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from impedance_controller import (
    ToolWrench,
    actuator_commands,
    compute_jacobian,
    home_posture,
    joint_posture_error,
    nullspace_projector_T,
    pose_error,
    torques_to_ctrl,
)

AXES = {"x": 0, "y": 1, "z": 2}


def _smoothstep(s):
    """C1 blend 0 -> 1 for s in [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class ForceController:
    """Hybrid controller: force along ``S_f`` (world axes), pose along ``S_p = I - S_f``."""

    def __init__(self, model, data, ee_body_id, sensor_id):
        self.model = model
        self.data = data
        self.ee_body_id = int(ee_body_id)
        self.sensor_id = int(sensor_id)
        self._tool = ToolWrench(model, self.sensor_id, self.ee_body_id)

        # Selection (world axes): force along z, pose along x, y and all rotations.
        self.S_f = np.diag([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        self.S_p = np.eye(6) - self.S_f

        # Pose hold along S_p.
        self.K_p = np.diag([1500.0] * 3 + [60.0] * 3)  # [N/m | N·m/rad]
        self.D_p = np.diag([120.0] * 3 + [6.0] * 3)  # [N·s/m | N·m·s/rad]

        # Force loop along S_f. A stiff contact closes the force loop in about
        # one step, so the proportional gain is kept well below 1.
        self.K_f = 0.3  # [-] proportional force-error gain
        self.K_i = 15.0  # [1/s] integral gain (the integral is in N·s)
        self.D_f = np.diag([150.0] * 3 + [2.0] * 3)  # [N·s/m | N·m·s/rad] active damping on the force axes
        self.force_integral = np.zeros(6)  # [N·s] integral of (F_ref - F_measured) over the contact phase
        self.integral_limit = 10.0  # [N] bound on |K_i * integral| per axis (at least |F_des|)
        self.force_ramp_time = 0.15  # [s] measured force -> F_des after first contact

        # Guarded approach along n.
        self.approach_speed_max = 0.25  # [m/s] far from the expected surface
        self.approach_speed_creep = 0.012  # [m/s] near it and past it
        self.approach_gain = 5.0  # [1/s] speed per metre of remaining distance
        self.approach_accel = 2.0  # [m/s^2] rate limit of the target's speed
        self.approach_stiffness = 1000.0  # [N/m] spring tip -> moving target
        self.approach_max_lead = 0.01  # [m] the target never leads the tip by more
        self.contact_on = 0.1  # [-] contact when the push exceeds this fraction of |F_des| ...
        self.contact_on_min = 0.3  # [N] ... and at least this
        self.contact_off_time = 0.02  # [s] below a quarter of that threshold this long: contact lost

        # Posture in the nullspace.
        self.K_null = 15.0 * np.eye(model.nv)  # [N·m/rad]
        self.D_null = 3.0 * np.eye(model.nv)  # [N·m·s/rad]
        self.q_null = home_posture(model)  # (nq,) [rad]

        self._reset_task_state()

    # -- sensing ---------------------------------------------------------------
    def get_measured_force(self):
        """(6,) [N, N·m] wrench the tip applies ON the environment, world axes, torque about the tip centre.

        From the wrist sensor, with the tool's weight and inertia (looked up
        from the model) removed; pressing down on the table gives f_z < 0.
        """
        return self._tool.wrench(self.data)

    # -- configuration -----------------------------------------------------------
    def set_force_axis(self, axis="z"):
        """Force control along world ``axis`` ('x', 'y' or 'z'), pose control along the rest.

        Resets ``force_integral`` to zeros and restarts with a guarded approach.
        """
        if axis not in AXES:
            raise ValueError(f"axis must be 'x', 'y' or 'z', not {axis!r}")
        self.S_f = np.zeros((6, 6))
        self.S_f[AXES[axis], AXES[axis]] = 1.0
        self.S_p = np.eye(6) - self.S_f
        self.force_integral = np.zeros(6)
        self._reset_task_state()

    def _reset_task_state(self):
        self.phase = "approach"  # "approach" | "contact"
        self._clock = 0.0  # [s] controller time
        self._s_ref = None  # [m] virtual target along n
        self._v_ref = 0.0  # [m/s] its speed along n
        self._approach_force_lp = 0.0  # [N] low-passed approach command along n
        self._contact_start = 0.0  # [s]
        self._F_ramp_start = np.zeros(6)  # [N] measured wrench when contact began
        self._low_force_time = 0.0  # [s]
        self._saturated = False
        self._n = None  # (3,) unit push direction of the current F_des, world
        self._integral_bound = self.integral_limit  # [N]

    # -- control -----------------------------------------------------------------
    def _force_direction(self, F_des):
        """Unit (3,) direction of the desired push (world) and its size [N]; (None, 0) if no push is asked."""
        f_sel = (self.S_f @ F_des)[:3]
        size = float(np.linalg.norm(f_sel))
        return (f_sel / size, size) if size > 1e-9 else (None, 0.0)

    def _approach_wrench(self, n, x_des, x_tip, v_tip, dt):
        """(6,) [N] approach command along n (guarded move toward x_des . n)."""
        s, s_dot = float(n @ x_tip), float(n @ v_tip)
        if self._s_ref is None:
            self._s_ref, self._v_ref = s, float(np.clip(s_dot, 0.0, self.approach_speed_max))
        distance = float(n @ x_des) - self._s_ref  # [m] still to go to the expected surface
        v_goal = float(np.clip(self.approach_gain * distance, self.approach_speed_creep, self.approach_speed_max))
        dv = float(np.clip(v_goal - self._v_ref, -self.approach_accel * dt, self.approach_accel * dt))
        self._v_ref += dv
        self._s_ref = min(self._s_ref + self._v_ref * dt, s + self.approach_max_lead)
        damping_n = float(n @ self.D_f[:3, :3] @ n)
        push = (
            self.approach_stiffness * (self._s_ref - s) + damping_n * self._v_ref
        )  # [N] along n (plus -D_f xdot below)
        lp = min(1.0, dt / 0.05)  # 50 ms low-pass: the load the approach loop is holding
        self._approach_force_lp += lp * (push - damping_n * s_dot - self._approach_force_lp)
        wrench = np.zeros(6)
        wrench[:3] = push * n
        return wrench

    def _enter_contact(self, F_measured):
        self.phase = "contact"
        self._contact_start = self._clock
        self._F_ramp_start = self.S_f @ F_measured
        self._low_force_time = 0.0
        # Bumpless start: the integral takes over the load the approach loop was holding.
        if self.K_i > 0 and self._n is not None:
            n_load = np.zeros(6)
            n_load[:3] = self._approach_force_lp * self._n
            self.force_integral = self.S_f @ n_load / self.K_i
            self._clamp_integral()

    def _clamp_integral(self):
        if self.K_i > 0:
            bound = self._integral_bound / self.K_i  # [N·s]
            self.force_integral = np.clip(self.force_integral, -bound, bound)

    def compute_torques(self, x_des, quat_des, F_des, dt=0.002):
        """(nu,) [N·m] actuator torques for the hybrid law (see the module docstring), clipped to ``ctrlrange``.

        ``x_des`` (3,) [m]: its component along the force axis is where the
        surface is expected (guarded approach); ``quat_des`` (4,) [w, x, y, z];
        ``F_des`` (6,) [N, N·m] on the environment; ``dt`` [s] the control period.
        """
        model, data = self.model, self.data
        x_des = np.asarray(x_des, dtype=float).reshape(3)
        F_des = np.asarray(F_des, dtype=float).reshape(6)
        self._clock += dt

        J = compute_jacobian(model, data, self.ee_body_id)
        xdot = J @ data.qvel  # [m/s; rad/s]
        x_tip = data.xpos[self.ee_body_id]
        F_m = self.get_measured_force()

        # Pose part (S_p): PD on the 6D pose error.
        F_pose = self.K_p @ pose_error(model, data, self.ee_body_id, x_des, quat_des) - self.D_p @ xdot

        # Force part (S_f).
        n, size = self._force_direction(F_des)
        self._n = n
        self._integral_bound = max(self.integral_limit, size)
        F_force = -self.D_f @ xdot
        if n is None:  # nothing to push against: regulate the selected wrench, no approach
            if self.phase != "contact":
                self._enter_contact(F_m)
            F_force += self._contact_wrench(F_des, F_m, dt)
        else:
            push = float(n @ F_m[:3])  # [N] measured push along n
            on = max(self.contact_on_min, self.contact_on * size)
            if self.phase == "approach" and push > on:
                self._enter_contact(F_m)
            elif self.phase == "contact":
                self._low_force_time = self._low_force_time + dt if push < 0.25 * on else 0.0
                if self._low_force_time >= self.contact_off_time:  # lost: guarded approach again
                    self.phase, self._s_ref = "approach", None
                    self._approach_force_lp = float(n @ (self.K_i * self.force_integral)[:3])
            if self.phase == "approach":
                F_force += self._approach_wrench(n, x_des, x_tip, xdot[:3], dt)
            else:
                F_force += self._contact_wrench(F_des, F_m, dt)

        wrench_cmd = self.S_p @ F_pose + self.S_f @ F_force
        tau_posture = self.K_null @ joint_posture_error(model, data, self.q_null) - self.D_null @ data.qvel
        tau = J.T @ wrench_cmd + nullspace_projector_T(model, data, J) @ tau_posture + data.qfrc_bias
        ctrl = torques_to_ctrl(model, tau)
        unclipped = actuator_commands(model, tau)
        self._saturated = bool(np.any(np.abs(unclipped - ctrl) > 1e-9))
        return ctrl

    def _contact_wrench(self, F_des, F_m, dt):
        """(6,) [N, N·m] PI force command (before S_f and the damping), with the ramped reference."""
        blend = _smoothstep((self._clock - self._contact_start) / max(self.force_ramp_time, 1e-9))
        F_ref = self._F_ramp_start + blend * (self.S_f @ F_des - self._F_ramp_start)
        error = self.S_f @ (F_ref - F_m)
        if not self._saturated:  # conditional integration: never while an actuator is at its limit
            self.force_integral = self.force_integral + error * dt
        self._clamp_integral()
        return F_ref + self.K_f * error + self.K_i * self.force_integral


def run_force_control(controller, x_des, quat_des, F_des, duration=3.0, dt=0.002):
    """Run the hybrid controller for ``duration`` [s]; one row per ``mj_step``.

    Returns ``time`` [s] (simulation time after the step), ``z`` [m] tip
    height, ``force_z`` [N] measured world-z force on the environment
    (negative while pushing down), ``force_des`` [N] the commanded one.
    """
    model, data = controller.model, controller.data
    F_des = np.asarray(F_des, dtype=float).reshape(6)
    history = {"time": [], "z": [], "force_z": [], "force_des": []}
    for _ in range(int(round(duration / dt))):
        data.ctrl[:] = controller.compute_torques(x_des, quat_des, F_des, dt)
        mujoco.mj_step(model, data)
        history["time"].append(data.time)
        history["z"].append(float(data.xpos[controller.ee_body_id][2]))
        history["force_z"].append(float(controller.get_measured_force()[2]))
        history["force_des"].append(float(F_des[2]))
    return {key: np.array(value) for key, value in history.items()}
