"""The scene the lab is built on: the names it relies on, the physics it teaches, and its health.

Every number here is one the lab's text, the notebooks or the grader take for
granted. If one of these tests fails, the scene changed under the lab.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from forcelab import scene, video
from forcelab.scene import SceneVariant

GRAVITY = 9.81  # [m/s^2]
TABLE_TOP_Z = 0.40  # [m]
PROBE_MASS = 0.45  # [kg] everything below the F/T sensor site
TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # [N·m] the Panda's
WARNINGS = [w for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return scene.load_model()


@pytest.fixture
def home(model) -> mujoco.MjData:
    """The arm at the home keyframe, at rest, ``ctrl`` = gravity compensation."""
    data = mujoco.MjData(model)
    scene.reset_home(model, data)
    return data


def _id(model, objtype, name) -> int:
    return mujoco.mj_name2id(model, objtype, name)


def _warnings(data) -> dict[str, int]:
    return {w.name: int(data.warning[int(w)].number) for w in WARNINGS if data.warning[int(w)].number}


def _tip_table_only(model, data) -> list[str]:
    """Names of the geom pairs in contact other than tip-table (an empty list when only the tip touches the table)."""
    allowed = {model.geom("tip").id, model.geom("table").id}
    return [
        f"{model.geom(c.geom1).name or c.geom1}-{model.geom(c.geom2).name or c.geom2}"
        for c in data.contact[: data.ncon]
        if {int(c.geom1), int(c.geom2)} != allowed
    ]


# --- (a) the names the lab relies on -------------------------------------------------------------


def test_every_element_the_lab_relies_on_is_there(model):
    obj = mujoco.mjtObj
    problems = []

    def need(objtype, name, what):
        found = _id(model, objtype, name)
        if found < 0:
            problems.append(f"{what} '{name}' is missing")
        return found

    for body in ("end_effector", "probe", "table"):
        need(obj.mjOBJ_BODY, body, "body")
    site = need(obj.mjOBJ_SITE, "ft_sensor", "site")
    for sensor, kind in (("ee_force", mujoco.mjtSensor.mjSENS_FORCE), ("ee_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        i = need(obj.mjOBJ_SENSOR, sensor, "sensor")
        if i >= 0:
            if model.sensor_type[i] != kind:
                problems.append(
                    f"sensor '{sensor}' is a {mujoco.mjtSensor(model.sensor_type[i]).name}, not {kind.name}"
                )
            if model.sensor_objtype[i] != obj.mjOBJ_SITE or model.sensor_objid[i] != site:
                problems.append(f"sensor '{sensor}' is not on the site 'ft_sensor'")
    for geom, kind in (("tip", mujoco.mjtGeom.mjGEOM_SPHERE), ("table", None)):
        i = need(obj.mjOBJ_GEOM, geom, "geom")
        if i >= 0 and kind is not None and model.geom_type[i] != kind:
            problems.append(f"geom '{geom}' is a {mujoco.mjtGeom(model.geom_type[i]).name}, not a sphere")
    pair = need(obj.mjOBJ_PAIR, "tip_table", "contact pair")
    if pair >= 0:
        geoms = {int(model.pair_geom1[pair]), int(model.pair_geom2[pair])}
        if geoms != {_id(model, obj.mjOBJ_GEOM, "tip"), _id(model, obj.mjOBJ_GEOM, "table")}:
            problems.append("contact pair 'tip_table' does not join the geoms 'tip' and 'table'")
    need(obj.mjOBJ_KEY, "home", "keyframe")

    joint_names = [f"joint{i}" for i in range(1, 8)]
    if model.njnt != 7 or model.nq != 7 or model.nv != 7:
        problems.append(f"expected 7 joints (nq = nv = 7), found njnt={model.njnt}, nq={model.nq}, nv={model.nv}")
    for name in joint_names:
        j = need(obj.mjOBJ_JOINT, name, "joint")
        if j >= 0 and model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            problems.append(f"joint '{name}' is not a hinge")
    if model.nu != 7:
        problems.append(f"expected 7 actuators, found {model.nu}")
    for i in range(min(model.nu, 7)):
        motor = model.actuator(i)
        joint = _id(model, obj.mjOBJ_JOINT, joint_names[i])
        is_motor = (
            model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
            and model.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_NONE
            and model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
            and model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
            and motor.gainprm[0] == 1.0
        )
        if not is_motor:
            problems.append(f"actuator {i} ('{motor.name}') is not a plain torque motor")
        if model.actuator_trnid[i, 0] != joint:
            problems.append(f"actuator {i} ('{motor.name}') does not drive {joint_names[i]} (actuators in joint order)")
        if motor.gear[0] != 1.0:
            problems.append(f"actuator {i} ('{motor.name}') has gear {motor.gear[0]}, expected 1")
        limit = TORQUE_LIMITS[i]
        if not model.actuator_ctrllimited[i] or not np.allclose(motor.ctrlrange, (-limit, limit)):
            problems.append(f"actuator {i} ('{motor.name}') has ctrlrange {motor.ctrlrange}, expected ±{limit:g} N·m")
    if model.opt.timestep != 0.002:
        problems.append(f"timestep is {model.opt.timestep} s, expected 0.002 s")

    assert not problems, "the scene broke the lab's contract:\n  " + "\n  ".join(problems)
    assert set(scene.ids(model)) >= {"ee_body", "probe_body", "sensor_site", "force_sensor", "tip_geom", "table_geom"}


# --- (b) the facts the lab teaches ---------------------------------------------------------------


def test_end_effector_origin_is_the_centre_of_the_tip_sphere(model):
    data = mujoco.MjData(model)
    ee, tip = model.body("end_effector").id, model.geom("tip").id
    assert model.geom_bodyid[tip] == ee
    rng = np.random.default_rng(0)
    for _ in range(20):  # in any posture, not only at home
        data.qpos[:] = rng.uniform(*model.jnt_range.T)
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.geom_xpos[tip], data.xpos[ee], atol=1e-12)


def test_table_top_is_at_40_cm(model, home):
    assert scene.table_top_z(model, home) == pytest.approx(TABLE_TOP_Z, abs=1e-9)
    # A point just below the tip touches the table at z = 0.40: the surface distance is tip height - radius - 0.40.
    fromto = np.zeros(6)
    gap = mujoco.mj_geomDistance(model, home, model.geom("tip").id, model.geom("table").id, 1.0, fromto)
    tip_z = home.xpos[model.body("end_effector").id][2]
    assert gap == pytest.approx(tip_z - scene.tip_radius(model) - TABLE_TOP_Z, abs=1e-6)
    assert fromto[5] == pytest.approx(TABLE_TOP_Z, abs=1e-9)  # the nearest table point is on its top


def test_at_home_the_tip_points_down_a_few_cm_above_the_table_in_front_of_the_base(model, home):
    ee = model.body("end_effector").id
    R_ee = home.xmat[ee].reshape(3, 3)
    z_axis_world = R_ee[:, 2]
    angle_from_down = np.arccos(np.clip(z_axis_world @ [0.0, 0.0, -1.0], -1.0, 1.0))
    assert angle_from_down < 1e-3, f"end_effector z axis is {np.degrees(angle_from_down):.2f}° from world -z"
    height = home.xpos[ee][2] - TABLE_TOP_Z
    assert 0.05 <= height <= 0.07, f"tip centre {height * 100:.1f} cm above the table"
    base_xy = home.xpos[model.jnt_bodyid[model.joint("joint1").id]][:2]
    ahead = home.xpos[ee][:2] - base_xy
    assert ahead[0] == pytest.approx(0.45, abs=0.01), f"tip {ahead[0]:.3f} m in front of the base"
    assert abs(ahead[1]) < 0.01, f"tip {ahead[1]:.3f} m to the side of the base"


def test_the_probe_below_the_sensor_weighs_450_g_and_the_sensor_feels_its_weight(model, home):
    probe, ee, site = model.body("probe").id, model.body("end_effector").id, model.site("ft_sensor").id
    assert model.site_bodyid[site] == probe, "the sensor site must be on the probe body"
    assert model.body_parentid[ee] == probe, "the tip must hang below the sensor"
    assert model.body_subtreemass[probe] == pytest.approx(PROBE_MASS, abs=0.01)
    # At rest in free air the sensor reads the probe's weight, pointing up, in world axes.
    sensor = model.sensor("ee_force")
    s_site = home.sensordata[sensor.adr[0] : sensor.adr[0] + 3]
    f_world = home.site_xmat[site].reshape(3, 3) @ s_site
    np.testing.assert_allclose(f_world, [0.0, 0.0, model.body_subtreemass[probe] * GRAVITY], atol=1e-6)


def test_only_the_tip_and_the_table_can_collide(model):
    tip, table = model.geom("tip").id, model.geom("table").id
    others = [i for i in range(model.ngeom) if i not in (tip, table)]
    colliding = [
        model.geom(i).name or f"geom {i}" for i in others if model.geom_contype[i] or model.geom_conaffinity[i]
    ]
    assert not colliding, f"these geoms have contype/conaffinity != 0: {colliding}"
    assert model.npair == 1

    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    touched = 0
    for _ in range(2000):  # the whole workspace, links through the table included
        data.qpos[:] = rng.uniform(*model.jnt_range.T)
        mujoco.mj_forward(model, data)
        assert not _tip_table_only(model, data), f"unexpected contacts {_tip_table_only(model, data)}"
        assert data.ncon <= 1, f"{data.ncon} contacts at once: the tip-table contact is counted twice"
        touched += data.ncon
    assert touched > 10, "the tip never touched the table: the check above proved nothing"


def test_joints_have_damping_and_armature_of_0_1(model, home):
    np.testing.assert_allclose(model.dof_damping, 0.1)
    np.testing.assert_allclose(model.dof_armature, 0.1)
    home.qvel[:] = np.arange(1.0, 8.0)  # [rad/s]
    mujoco.mj_forward(model, home)
    np.testing.assert_allclose(home.qfrc_passive, -0.1 * home.qvel, atol=1e-12)  # [N·m] viscous, opposing


def test_the_tip_table_contact_is_tuned_not_to_chatter_when_sliding(model):
    # With MuJoCo's default solimp a sliding tip chatters at ~50 Hz whatever the controller; d0 = 0 removes it,
    # and a solref time constant below two timesteps would make the contact itself unstable.
    pair = model.pair("tip_table").id
    assert model.pair_solimp[pair, 0] == 0.0, f"solimp d0 = {model.pair_solimp[pair, 0]}, expected 0"
    assert model.pair_solref[pair, 0] >= 2 * model.opt.timestep
    assert model.pair_dim[pair] == 3, "the tip-table contact must have friction (condim 3)"


# --- (c) health under random torques -------------------------------------------------------------


@pytest.mark.parametrize(
    "variant",
    [SceneVariant(), SceneVariant(table_top_z=0.35, friction=0.6, probe_mass=0.9)],
    ids=["nominal", "variant"],
)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_torques_for_2_s_raise_no_warning_and_stay_finite(variant, seed):
    model, data = scene.make_scene(variant)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange.T
    noise = np.zeros(model.nu)
    for k in range(int(round(2.0 / model.opt.timestep))):
        if k % 25 == 0:  # a new random torque every 50 ms, anywhere in the actuators' range
            noise = rng.uniform(lo, hi)
        data.ctrl[:] = np.clip(data.qfrc_bias + noise, lo, hi)
        mujoco.mj_step(model, data)
        assert not _tip_table_only(model, data), f"t={data.time:.3f} s: unexpected contacts"
    assert not _warnings(data), f"MuJoCo warnings: {_warnings(data)}"
    for name in ("qpos", "qvel", "qacc", "sensordata"):
        assert np.all(np.isfinite(getattr(data, name))), f"data.{name} is not finite"


# --- (d) headless rendering ----------------------------------------------------------------------


def test_a_frame_renders_headless_and_shows_something(model, home):
    with mujoco.Renderer(model, 240, 320) as renderer:
        renderer.update_scene(home)
        image = renderer.render()
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert image.std() > 5.0, "the rendered frame is blank"


def test_render_qpos_gives_frames_of_the_requested_shape(model, home):
    qpos = np.tile(home.qpos, (50, 1))
    qpos[:, 0] += np.linspace(0.0, 0.5, 50)
    times = np.arange(50) * 0.02  # [s] 1 s of postures
    frames = video.render_qpos(model, qpos, times, fps=10, width=160, height=120)
    assert len(frames) == 10
    assert all(frame.shape == (120, 160, 3) and frame.dtype == np.uint8 for frame in frames)
    assert frames[0].std() > 5.0
    assert np.any(frames[0] != frames[-1]), "the arm moved but the frames did not change"


# --- (e) scene variants --------------------------------------------------------------------------


def _facts(variant: SceneVariant) -> dict[str, np.ndarray]:
    """The numbers the lab relies on, for one variant."""
    model, data = scene.make_scene(variant)
    ee = model.body("end_effector").id
    pair = model.pair("tip_table").id
    return {
        "table_top_z": np.array(scene.table_top_z(model, data)),
        "friction": model.pair_friction[pair].copy(),
        "probe_mass": np.array(model.body_subtreemass[model.body("probe").id]),
        "body_mass": model.body_mass.copy(),
        "body_inertia": model.body_inertia.copy(),
        "body_ipos": model.body_ipos.copy(),
        "geom_size": model.geom_size.copy(),
        "solref": model.pair_solref[pair].copy(),
        "solimp": model.pair_solimp[pair].copy(),
        "damping": model.dof_damping.copy(),
        "armature": model.dof_armature.copy(),
        "ctrlrange": model.actuator_ctrlrange.copy(),
        "timestep": np.array(model.opt.timestep),
        "home_qpos": model.key("home").qpos.copy(),
        "home_tip_pos": data.xpos[ee].copy(),
        "home_tip_quat": data.xquat[ee].copy(),
    }


def _changed(variant: SceneVariant) -> set[str]:
    """The names of the facts that ``variant`` changes."""
    nominal, facts = _facts(SceneVariant()), _facts(variant)
    return {name for name, value in facts.items() if not np.array_equal(value, nominal[name])}


def test_table_top_variant_moves_only_the_table_top():
    model, data = scene.make_scene(SceneVariant(table_top_z=0.37))
    assert scene.table_top_z(model, data) == pytest.approx(0.37, abs=1e-12)
    assert scene.contact_height(model, data) == pytest.approx(0.37 + scene.tip_radius(model), abs=1e-12)
    assert _changed(SceneVariant(table_top_z=0.37)) == {"table_top_z"}


def test_friction_variant_changes_only_the_sliding_friction_of_the_pair():
    model = scene.load_model(SceneVariant(friction=0.6))
    friction = model.pair_friction[model.pair("tip_table").id]
    nominal = scene.load_model().pair_friction[0]
    np.testing.assert_array_equal(friction[:2], [0.6, 0.6])  # both tangential directions
    np.testing.assert_array_equal(friction[2:], nominal[2:])  # torsional and rolling as shipped
    assert _changed(SceneVariant(friction=0.6)) == {"friction"}


def test_probe_mass_variant_changes_the_mass_below_the_sensor_and_nothing_else():
    model, data = scene.make_scene(SceneVariant(probe_mass=0.8))
    probe = model.body("probe").id
    assert model.body_subtreemass[probe] == pytest.approx(0.8, abs=1e-12)
    # the sensor feels the new weight
    sensor, site = model.sensor("ee_force"), model.site("ft_sensor").id
    f_world = data.site_xmat[site].reshape(3, 3) @ data.sensordata[sensor.adr[0] : sensor.adr[0] + 3]
    assert f_world[2] == pytest.approx(0.8 * GRAVITY, abs=1e-6)
    nominal = scene.load_model()
    changed_bodies = np.flatnonzero(model.body_mass != nominal.body_mass)
    assert list(changed_bodies) == [probe], "only the probe body's own mass may change"
    # its inertia scales with its mass, its centre of mass stays
    np.testing.assert_allclose(
        model.body_inertia[probe] / nominal.body_inertia[probe], model.body_mass[probe] / nominal.body_mass[probe]
    )
    assert _changed(SceneVariant(probe_mass=0.8)) == {"probe_mass", "body_mass", "body_inertia"}


def test_a_probe_lighter_than_its_tip_is_refused():
    with pytest.raises(ValueError, match="lighter than the tip"):
        scene.load_model(SceneVariant(probe_mass=0.01))


def test_variants_combine_and_keep_every_name():
    variant = SceneVariant(table_top_z=0.42, friction=0.3, probe_mass=0.6)
    model, data = scene.make_scene(variant)
    assert scene.ids(model)  # every named element is still there
    assert scene.table_top_z(model, data) == pytest.approx(0.42, abs=1e-12)
    assert model.pair_friction[0, 0] == 0.3
    assert model.body_subtreemass[model.body("probe").id] == pytest.approx(0.6, abs=1e-12)
    assert _changed(variant) == {"table_top_z", "friction", "probe_mass", "body_mass", "body_inertia"}


def test_home_offset_variant_starts_from_a_moved_posture_at_rest():
    offset = tuple(0.01 * np.arange(1, 8))
    model, data = scene.make_scene(SceneVariant(home_offset=offset))
    np.testing.assert_allclose(data.qpos, model.key("home").qpos + offset, atol=1e-15)
    assert not np.any(data.qvel)
    np.testing.assert_allclose(data.ctrl, data.qfrc_bias)  # held by gravity compensation


def test_a_force_applied_at_a_point_is_held_by_the_motors_with_gravity_plus_its_jacobian_transpose(model, home):
    """apply_wrench puts a 6 N push at a point below the probe's CoM; hold_still makes the arm static:
    the motor torques are gravity (qfrc_bias at rest) minus J(point)^T f."""
    probe = model.body("probe").id
    f_world = np.array([1.0, -2.0, 5.0])  # [N]
    point_world = home.xipos[probe] + np.array([0.0, 0.01, -0.05])  # [m]
    scene.apply_wrench(model, home, probe, f_world, point_world)
    scene.hold_still(model, home)
    assert np.max(np.abs(home.qacc)) < 1e-9  # [rad/s²]
    qfrc_push = np.zeros(model.nv)
    mujoco.mj_applyFT(model, home, f_world, np.zeros(3), point_world, probe, qfrc_push)
    np.testing.assert_allclose(home.ctrl, home.qfrc_bias - qfrc_push, atol=1e-9)
