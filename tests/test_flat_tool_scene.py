"""The extensions' second scene, ``arm-flat-tool.xml``: the same arm and sensor, a flat tool on four feet.

The same health tests as the core scene (tests/test_scene.py): it loads, every
element the lab relies on is there, 2 s under random torques raise no MuJoCo
warning, a frame renders headless; and the facts notebook 10 teaches: one
contact per foot, the tool's centre is the ``end_effector`` origin, a tilted
or moved table keeps its top where the variant says.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from forcelab import scene
from forcelab.scene import FLAT_TOOL_ASSET, FOOT_GEOMS, SceneVariant

GRAVITY = 9.81  # [m/s^2]
TOOL_MASS = 0.50  # [kg] everything below the F/T sensor site
FOOT_RADIUS = 0.005  # [m]
FOOT_HALF_SPACING = 0.03  # [m] feet at (±3 cm, ±3 cm) in the tool frame
FLAT = SceneVariant(asset=FLAT_TOOL_ASSET)
WARNINGS = [w for name, w in mujoco.mjtWarning.__members__.items() if name != "mjNWARNING"]


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return scene.load_model(FLAT)


@pytest.fixture
def home(model) -> mujoco.MjData:
    data = mujoco.MjData(model)
    scene.reset_home(model, data)
    return data


def _foreign_contacts(model, data) -> list[str]:
    """Names of the geom pairs in contact other than foot-table."""
    table, feet = model.geom("table").id, {model.geom(name).id for name in FOOT_GEOMS}
    return [
        f"{model.geom(c.geom1).name}-{model.geom(c.geom2).name}"
        for c in data.contact[: data.ncon]
        if not ({int(c.geom1), int(c.geom2)} - {table}) <= feet or table not in (c.geom1, c.geom2)
    ]


def test_every_element_the_lab_relies_on_is_there(model):
    obj = mujoco.mjtObj
    core = scene.load_model()
    problems = []
    for objtype, name in [
        (obj.mjOBJ_BODY, "end_effector"),
        (obj.mjOBJ_BODY, "probe"),
        (obj.mjOBJ_BODY, "table"),
        (obj.mjOBJ_SITE, "ft_sensor"),
        (obj.mjOBJ_SENSOR, "ee_force"),
        (obj.mjOBJ_SENSOR, "ee_torque"),
        (obj.mjOBJ_GEOM, "table"),
        (obj.mjOBJ_KEY, "home"),
        *[(obj.mjOBJ_GEOM, name) for name in FOOT_GEOMS],
        *[(obj.mjOBJ_PAIR, f"{name}_table") for name in FOOT_GEOMS],
        *[(obj.mjOBJ_JOINT, name) for name in scene.JOINTS],
        *[(obj.mjOBJ_ACTUATOR, name) for name in scene.JOINTS],
    ]:
        if mujoco.mj_name2id(model, objtype, name) < 0:
            problems.append(f"{objtype.name} '{name}' is missing")
    assert not problems, "the flat-tool scene broke the lab's contract:\n  " + "\n  ".join(problems)
    # The same arm, sensor and motors as the core scene.
    for field in ("actuator_ctrlrange", "actuator_gear", "dof_damping", "dof_armature", "jnt_range", "key_qpos"):
        np.testing.assert_array_equal(getattr(model, field), getattr(core, field), err_msg=field)
    arm = [model.body(f"link{i}").id for i in range(1, 8)]
    np.testing.assert_array_equal(model.body_mass[arm], core.body_mass[arm])
    assert model.opt.timestep == core.opt.timestep
    for sensor in ("ee_force", "ee_torque"):
        assert model.sensor(sensor).objid == model.site("ft_sensor").id
    assert set(scene.ids(model)) >= {"ee_body", "probe_body", "sensor_site", "force_sensor", "foot_geoms"}


def test_the_feet_are_spheres_at_the_corners_of_a_6_cm_square_around_the_end_effector_origin(model, home):
    ee = model.body("end_effector").id
    R_ee = home.xmat[ee].reshape(3, 3)
    corners = []
    for name in FOOT_GEOMS:
        foot = model.geom(name).id
        assert model.geom_type[foot] == mujoco.mjtGeom.mjGEOM_SPHERE and model.geom_bodyid[foot] == ee
        assert model.geom_size[foot][0] == FOOT_RADIUS
        corners.append(R_ee.T @ (home.geom_xpos[foot] - home.xpos[ee]))  # in the tool frame
    np.testing.assert_allclose(
        corners, FOOT_HALF_SPACING * np.array([[1, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0]]), atol=1e-12
    )
    # the end_effector's centre of mass is its origin (a force applied there acts at the tool centre)
    np.testing.assert_allclose(home.xipos[ee], home.xpos[ee], atol=1e-12)
    assert scene.tip_radius(model) == FOOT_RADIUS


def test_at_home_the_tool_faces_down_flat_a_few_cm_above_the_table(model, home):
    ee = model.body("end_effector").id
    angle_from_down = np.arccos(np.clip(home.xmat[ee].reshape(3, 3)[:, 2] @ [0.0, 0.0, -1.0], -1.0, 1.0))
    assert angle_from_down < 1e-3
    feet_z = [home.geom_xpos[model.geom(name).id][2] for name in FOOT_GEOMS]
    assert np.ptp(feet_z) < 1e-5, "the four feet are not level at home"
    gap = home.xpos[ee][2] - FOOT_RADIUS - scene.table_top_z(model, home)
    assert 0.04 <= gap <= 0.07, f"feet {gap * 100:.1f} cm above the table"


def test_the_tool_below_the_sensor_weighs_500_g_and_the_sensor_feels_its_weight(model, home):
    probe, site = model.body("probe").id, model.site("ft_sensor").id
    assert model.body_subtreemass[probe] == pytest.approx(TOOL_MASS, abs=1e-9)
    sensor = model.sensor("ee_force")
    f_world = home.site_xmat[site].reshape(3, 3) @ home.sensordata[sensor.adr[0] : sensor.adr[0] + 3]
    np.testing.assert_allclose(f_world, [0.0, 0.0, TOOL_MASS * GRAVITY], atol=1e-6)


def test_each_foot_is_one_contact_and_only_the_feet_touch_the_table(model):
    assert model.npair == len(FOOT_GEOMS)
    for i in range(model.ngeom):
        assert not (model.geom_contype[i] or model.geom_conaffinity[i]), f"geom {model.geom(i).name} collides"
    for name in FOOT_GEOMS:
        pair = model.pair(f"{name}_table").id
        assert model.pair_solimp[pair, 0] == 0.0 and model.pair_solref[pair, 0] >= 2 * model.opt.timestep
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    touched = 0
    for _ in range(1000):
        data.qpos[:] = rng.uniform(*model.jnt_range.T)
        mujoco.mj_forward(model, data)
        assert not _foreign_contacts(model, data)
        geoms = [int(c.geom1) + int(c.geom2) for c in data.contact[: data.ncon]]
        assert len(geoms) == len(set(geoms)), "a foot-table contact is counted twice"
        touched += data.ncon
    assert touched > 10, "no foot ever touched the table: the check above proved nothing"


@pytest.mark.parametrize(
    "variant",
    [FLAT, SceneVariant(asset=FLAT_TOOL_ASSET, table_tilt=(2.0, -4.0), table_shift=(0.03, -0.02), friction=0.6)],
    ids=["nominal", "tilted"],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_random_torques_for_2_s_raise_no_warning_and_stay_finite(variant, seed):
    model, data = scene.make_scene(variant)
    rng = np.random.default_rng(seed)
    lo, hi = model.actuator_ctrlrange.T
    noise = np.zeros(model.nu)
    for k in range(int(round(2.0 / model.opt.timestep))):
        if k % 25 == 0:
            noise = rng.uniform(lo, hi)
        data.ctrl[:] = np.clip(data.qfrc_bias + noise, lo, hi)
        mujoco.mj_step(model, data)
        assert not _foreign_contacts(model, data), f"t={data.time:.3f} s: unexpected contacts"
    warnings = {w.name: int(data.warning[int(w)].number) for w in WARNINGS if data.warning[int(w)].number}
    assert not warnings, f"MuJoCo warnings: {warnings}"
    for name in ("qpos", "qvel", "qacc", "sensordata"):
        assert np.all(np.isfinite(getattr(data, name))), f"data.{name} is not finite"


def test_a_frame_renders_headless_and_shows_something(model, home):
    with mujoco.Renderer(model, 240, 320) as renderer:
        renderer.update_scene(home)
        image = renderer.render()
    assert image.shape == (240, 320, 3) and image.std() > 5.0


def test_a_tilted_and_moved_table_keeps_its_top_centre_where_the_variant_puts_it():
    model, data = scene.make_scene(SceneVariant(asset=FLAT_TOOL_ASSET, table_tilt=(0.0, 3.0), table_shift=(0.02, 0)))
    normal = scene.table_normal(model, data)
    assert np.degrees(np.arccos(normal[2])) == pytest.approx(3.0, abs=1e-9)
    assert normal[0] > 0 and abs(normal[1]) < 1e-12  # tilted about +y: the top rises towards -x
    assert scene.table_top_z(model, data) == pytest.approx(0.40, abs=1e-12)
    table = model.geom("table").id
    # surface_z_at is the height of the tilted plane: a point 10 cm towards -x of the top centre is higher by tan(3°)
    top_xy = (data.geom_xpos[table] + normal * model.geom_size[table][2])[:2]
    rise = scene.surface_z_at(model, data, top_xy + [-0.10, 0.0]) - scene.table_top_z(model, data)
    assert rise == pytest.approx(0.10 * np.tan(np.radians(3.0)), rel=1e-9)
    # the tilt is the only change to the table's shape; the tool and the arm are the flat scene's
    flat_model = scene.load_model(FLAT)
    np.testing.assert_array_equal(model.geom_size, flat_model.geom_size)
    np.testing.assert_array_equal(model.body_mass, flat_model.body_mass)


def test_friction_variant_changes_every_foot_table_pair():
    model = scene.load_model(SceneVariant(asset=FLAT_TOOL_ASSET, friction=0.6))
    np.testing.assert_array_equal(model.pair_friction[:, :2], 0.6)


def test_joint_friction_variant_adds_dry_friction_on_every_joint_and_nothing_else():
    model = scene.load_model(SceneVariant(joint_frictionloss=0.3))
    core = scene.load_model()
    np.testing.assert_array_equal(model.dof_frictionloss, 0.3)
    np.testing.assert_array_equal(model.dof_damping, core.dof_damping)
    np.testing.assert_array_equal(model.body_mass, core.body_mass)
    damped = scene.load_model(SceneVariant(joint_damping=(1, 1, 1, 1, 0.5, 0.5, 0.5)))
    np.testing.assert_array_equal(damped.dof_damping, [1, 1, 1, 1, 0.5, 0.5, 0.5])


def test_sensors_off_variant_reads_zeros_and_leaves_the_physics_alone():
    """The grader's sensorless scene: the F/T sensor reads nothing, every step is the same as with it on."""
    runs = {}
    for off in (False, True):
        model, data = scene.make_scene(SceneVariant(sensors_off=off, table_top_z=0.451))  # 1 mm into the tip
        touched = 0
        for _ in range(200):  # under gravity compensation, pushed up by the table
            data.ctrl[:] = data.qfrc_bias
            mujoco.mj_step(model, data)
            touched += data.ncon
        runs[off] = data
        assert touched > 0
    assert not np.any(runs[True].sensordata) and np.any(runs[False].sensordata)  # [N], [N·m]
    np.testing.assert_array_equal(runs[True].qpos, runs[False].qpos)


def test_a_flat_tool_trace_records_each_foot_and_the_true_cop():
    from forcelab import sim

    model, data = scene.make_scene(SceneVariant(asset=FLAT_TOOL_ASSET, table_top_z=0.456))  # 1 mm into the feet
    recorder = sim.Recorder(model, data)
    with sim.recording(model, data, recorder):
        for _ in range(100):
            data.ctrl[:] = data.qfrc_bias
            mujoco.mj_step(model, data)
    trace = recorder.trace()
    assert trace.foot_forces.shape == (100, 4) and trace.contact_cop.shape == (100, 2)
    np.testing.assert_allclose(trace.foot_forces.sum(axis=1), trace.normal_force, atol=1e-9)
    touching = trace.normal_force > 0
    assert touching.any(), "the table raised into the tool: some feet touch"
    # the true CoP lies inside the square of the feet that touch
    assert np.all(np.abs(trace.contact_cop[touching]) <= FOOT_HALF_SPACING + 1e-3)
    assert sim.Recorder(*scene.make_scene()).flat_tool is False
