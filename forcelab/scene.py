"""The lab's scenes: loading them (and their hidden variants), their named elements,
the home pose, and the ground-truth contact forces.

Two scenes share the arm, the wrist sensor and every convention: the core
lab's ``arm-contact-table.xml`` (a probe with a spherical tip) and the
extensions' ``arm-flat-tool.xml`` (a flat square tool on four spherical feet);
``SceneVariant(asset=FLAT_TOOL_ASSET)`` selects the second.

Every quantity is in SI units and world axes unless its name says otherwise.
The element names below are the contract between the scene, the students'
code and the grader; ``tests/test_scene.py`` fails when one goes missing.
"""

from __future__ import annotations

import collections
import contextlib
import copy
import dataclasses
import os
from pathlib import Path

import mujoco
import numpy as np

# The scenes: in the repository's assets/, or, in the student's install (the forcelab-student wheel), in the package.
_PACKAGED_ASSETS = Path(__file__).resolve().parent / "assets"
ASSET_DIR = Path(
    os.environ.get("FORCELAB_ASSETS")
    or (_PACKAGED_ASSETS if _PACKAGED_ASSETS.is_dir() else Path(__file__).resolve().parent.parent / "assets")
)
SCENE_ASSET = "arm-contact-table.xml"  # the core lab's scene: a probe with a spherical tip
FLAT_TOOL_ASSET = "arm-flat-tool.xml"  # the extensions' scene: a flat tool on four spherical feet
SCENE_XML = ASSET_DIR / SCENE_ASSET

EE_BODY = "end_effector"  # origin = centre of the spherical tip
PROBE_BODY = "probe"  # the tool below the F/T sensor (its subtree includes end_effector)
SENSOR_SITE = "ft_sensor"
FORCE_SENSOR = "ee_force"
TORQUE_SENSOR = "ee_torque"
TIP_GEOM = "tip"  # the probe's spherical tip (arm-contact-table.xml)
FOOT_GEOMS = ("foot1", "foot2", "foot3", "foot4")  # the flat tool's feet (arm-flat-tool.xml), see assets/README.md
TABLE_GEOM = "table"
TABLE_BODY = "table"
CONTACT_PAIR = "tip_table"
HOME_KEY = "home"
JOINTS = tuple(f"joint{i}" for i in range(1, 8))


@dataclasses.dataclass(frozen=True)
class SceneVariant:
    """A version of the scene that keeps its conventions but changes its numbers.

    The grader scores controllers on variants the students never see, so that
    a controller tuned to one number (the table height, the probe mass) does
    not pass by accident. ``None`` keeps the value of the shipped XML.
    """

    name: str = "nominal"
    table_top_z: float | None = None  # [m] world z of the table's top surface
    friction: float | None = None  # [-] sliding friction coefficient of tip-table
    probe_mass: float | None = None  # [kg] total mass below the sensor site
    home_offset: tuple[float, ...] | None = None  # [rad] (7,) added to the home posture at reset
    asset: str | None = None  # file name in ASSET_DIR (None: the core scene); FLAT_TOOL_ASSET for the flat tool
    table_tilt: tuple[float, float] | None = None  # [deg] table rotated about world x, then y, about its top centre
    table_shift: tuple[float, float] | None = None  # [m] table moved along world x, y
    joint_frictionloss: float | tuple[float, ...] | None = None  # [N·m] dry friction on every joint (or (7,))
    joint_damping: float | tuple[float, ...] | None = None  # [N·m·s/rad] viscous damping on every joint (or (7,))
    sensors_off: bool = False  # the F/T sensor reads zeros (sensors disabled; the physics is unchanged)
    table_solref: tuple[float, float] | None = None  # (timeconst [s], dampratio [-]) of every contact with the table

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict | None) -> SceneVariant:
        if not values:
            return cls()
        values = dict(values)
        for key in ("home_offset", "table_tilt", "table_shift", "joint_frictionloss", "joint_damping", "table_solref"):
            if isinstance(values.get(key), (list, tuple)):
                values[key] = tuple(float(v) for v in values[key])
        return cls(**values)


NOMINAL = SceneVariant()


MODELS_KEPT = 32  # compiled scenes kept by :func:`load_model` (the variants of one criterion's checks)
_compiled: collections.OrderedDict[tuple, mujoco.MjModel] = collections.OrderedDict()


def load_model(variant: SceneVariant | dict | None = None) -> mujoco.MjModel:
    """Compile the scene, optionally changed as ``variant`` says.

    Every call returns a model of its own: a copy (``mj_copyModel``, bit-identical in
    simulation) of the one compiled the first time for that variant and asset file.
    """
    variant = variant if isinstance(variant, SceneVariant) else SceneVariant.from_dict(variant)
    path = ASSET_DIR / (variant.asset or SCENE_ASSET)
    try:  # the start posture is not compiled in: variants that differ only there share a model
        key = (dataclasses.replace(variant, name="", home_offset=None), str(path), path.stat().st_mtime_ns)
        hash(key)
    except (OSError, TypeError):  # no such file (compiling says so), or a variant built with lists
        return _compile(variant)
    if key not in _compiled:
        _compiled[key] = _compile(variant)
        while len(_compiled) > MODELS_KEPT:
            _compiled.popitem(last=False)
    _compiled.move_to_end(key)
    return copy.copy(_compiled[key])


def _compile(variant: SceneVariant) -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_file(str(ASSET_DIR / (variant.asset or SCENE_ASSET)))
    table_geom = spec.geom(TABLE_GEOM)
    table_body = spec.body(TABLE_BODY)
    half_height = table_geom.size[2]
    top_center = np.array(table_body.pos, dtype=float) + [0.0, 0.0, half_height]  # [m] world, untilted
    if variant.table_top_z is not None:
        top_center[2] = variant.table_top_z
    if variant.table_shift is not None:
        top_center[:2] += np.asarray(variant.table_shift, dtype=float)
    quat_table = np.array([1.0, 0.0, 0.0, 0.0])
    if variant.table_tilt is not None:
        about_x, about_y = np.radians(np.asarray(variant.table_tilt, dtype=float))
        quat_x, quat_y = np.zeros(4), np.zeros(4)
        mujoco.mju_axisAngle2Quat(quat_x, [1.0, 0.0, 0.0], about_x)
        mujoco.mju_axisAngle2Quat(quat_y, [0.0, 1.0, 0.0], about_y)
        mujoco.mju_mulQuat(quat_table, quat_y, quat_x)  # first about x, then about world y
    R_table = np.zeros(9)
    mujoco.mju_quat2Mat(R_table, quat_table)
    table_body.pos = top_center - R_table.reshape(3, 3) @ [0.0, 0.0, half_height]  # the top centre stays put
    table_body.quat = quat_table
    if variant.friction is not None:
        for pair in spec.pairs:
            if TABLE_GEOM in (pair.geomname1, pair.geomname2):
                f = pair.friction
                pair.friction = [variant.friction, variant.friction, f[2], f[3], f[4]]
    if variant.table_solref is not None:  # how stiff the table is (timeconst >= 2 timesteps)
        for pair in spec.pairs:
            if TABLE_GEOM in (pair.geomname1, pair.geomname2):
                pair.solref = [float(v) for v in variant.table_solref]
    for name, value in (("frictionloss", variant.joint_frictionloss), ("damping", variant.joint_damping)):
        if value is not None:
            per_joint = np.broadcast_to(np.asarray(value, dtype=float), (len(JOINTS),))
            for joint, v in zip(JOINTS, per_joint):
                if name == "damping":  # MuJoCo 4 keeps a joint's damping as (3,): linear term first
                    spec.joint(joint).damping = [float(v), *spec.joint(joint).damping[1:]]
                else:
                    setattr(spec.joint(joint), name, float(v))
    if variant.sensors_off:
        spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_SENSOR
    model = spec.compile()
    if variant.probe_mass is not None:
        _scale_probe_mass(spec, model, variant.probe_mass)
        model = spec.compile()
    return model


def _scale_probe_mass(spec: mujoco.MjSpec, model: mujoco.MjModel, probe_mass: float) -> None:
    """Scale the probe body's own inertia so that the subtree below the sensor weighs ``probe_mass``."""
    probe_id = model.body(PROBE_BODY).id
    tip_mass = model.body_subtreemass[probe_id] - model.body_mass[probe_id]
    own_mass = probe_mass - tip_mass
    if own_mass <= 0:
        raise ValueError(f"probe_mass {probe_mass} kg is lighter than the tip alone ({tip_mass:.3f} kg)")
    body = spec.body(PROBE_BODY)
    scale = own_mass / body.mass
    body.mass = own_mass
    body.inertia = [v * scale for v in body.inertia]


def ids(model: mujoco.MjModel) -> dict[str, int]:
    """The ids of the elements the lab relies on, looked up by name."""
    found = {
        "ee_body": model.body(EE_BODY).id,
        "probe_body": model.body(PROBE_BODY).id,
        "sensor_site": model.site(SENSOR_SITE).id,
        "force_sensor": model.sensor(FORCE_SENSOR).id,
        "torque_sensor": model.sensor(TORQUE_SENSOR).id,
        "table_geom": model.geom(TABLE_GEOM).id,
        "home_key": model.key(HOME_KEY).id,
    }
    if is_flat_tool(model):
        found["foot_geoms"] = tuple(model.geom(name).id for name in FOOT_GEOMS)
    else:
        found["tip_geom"] = model.geom(TIP_GEOM).id
    return found


def is_flat_tool(model: mujoco.MjModel) -> bool:
    """True for ``arm-flat-tool.xml`` (four feet), False for the core scene (one spherical tip)."""
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, FOOT_GEOMS[0]) >= 0


def reset_home(model: mujoco.MjModel, data: mujoco.MjData, qpos_offset=None) -> None:
    """Put the arm at the ``home`` keyframe (plus ``qpos_offset`` [rad]), at rest.

    ``data.ctrl`` is set to the torques that hold the arm still (gravity
    compensation), so the wrist sensor starts with a static reading instead of
    the reading of an arm in free fall.
    """
    mujoco.mj_resetDataKeyframe(model, data, model.key(HOME_KEY).id)
    if qpos_offset is not None:
        data.qpos[:] += np.asarray(qpos_offset, dtype=float)
    mujoco.mj_forward(model, data)
    lo, hi = model.actuator_ctrlrange.T
    data.ctrl[:] = np.clip(data.qfrc_bias, lo, hi)
    mujoco.mj_forward(model, data)


def make_scene(variant: SceneVariant | dict | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Load the scene and reset it to its start state (home, plus the variant's offset)."""
    variant = variant if isinstance(variant, SceneVariant) else SceneVariant.from_dict(variant)
    model = load_model(variant)
    data = mujoco.MjData(model)
    reset_home(model, data, variant.home_offset)
    return model, data


def table_top_z(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """World z [m] of the centre of the table's top surface (needs ``mj_forward`` or ``mj_step`` first)."""
    table = model.geom(TABLE_GEOM).id
    return float(data.geom_xpos[table][2] + data.geom_xmat[table].reshape(3, 3)[2, 2] * model.geom_size[table][2])


def table_normal(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(3,) unit normal of the table's top surface, world axes, pointing up (``[0, 0, 1]`` unless tilted)."""
    return data.geom_xmat[model.geom(TABLE_GEOM).id].reshape(3, 3)[:, 2].copy()


def surface_z_at(model: mujoco.MjModel, data: mujoco.MjData, xy_world) -> float:
    """World z [m] of the table's top surface above the world point ``xy_world`` (2,) [m] (tilted tables too)."""
    table = model.geom(TABLE_GEOM).id
    normal = table_normal(model, data)
    top_center = data.geom_xpos[table] + normal * model.geom_size[table][2]
    dx, dy = np.asarray(xy_world, dtype=float)[:2] - top_center[:2]
    return float(top_center[2] - (normal[0] * dx + normal[1] * dy) / normal[2])


def tip_radius(model: mujoco.MjModel) -> float:
    """Radius [m] of the probe's spherical tip (of each foot, for the flat tool)."""
    name = FOOT_GEOMS[0] if is_flat_tool(model) else TIP_GEOM
    return float(model.geom_size[model.geom(name).id][0])


def contact_height(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """World z [m] of the ``end_effector`` origin when the tip just touches the table."""
    return table_top_z(model, data) + tip_radius(model)


def tip_contact_force(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, int]:
    """Ground truth: the force (3,) [N] the tip applies on the table, world axes, and the number of contacts.

    Pushing down on the table gives a negative z component. This is MuJoCo's
    constraint force (``mj_contactForce``), not a sensor reading.
    """
    forces, _, _ = tool_contacts(model, data)
    return forces.sum(axis=0), len(forces)


class GroundTruthWithheld(RuntimeError):
    """A student's function called the lab's ground truth where it is to compute that quantity itself."""


_withheld_for: str | None = None  # the student's function being graded without the ground truth, or None


@contextlib.contextmanager
def ground_truth_withheld(function: str):
    """While the grader calls the student's ``function``, the lab's per-contact ground truth raises.

    :func:`tool_contacts` (and :func:`tip_contact_force`, :func:`foot_forces`, built on it)
    is what notebook 10's ``contact_forces`` and ``contact_points`` are to compute from
    ``mj_contactForce``: the grader asks for them with it withheld.
    """
    global _withheld_for
    before, _withheld_for = _withheld_for, function
    try:
        yield
    finally:
        _withheld_for = before


def tool_contacts(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ground truth per contact between the tool (geoms of ``end_effector``) and the table, in ``data.contact`` order.

    Returns ``forces`` (n, 3) [N], the force each contact's tool geom applies
    on the table, world axes; ``points`` (n, 3) [m], where it acts (MuJoCo's
    contact position, world); ``geoms`` (n,), the tool geom of each contact.
    Raises :class:`GroundTruthWithheld` inside :func:`ground_truth_withheld`.
    """
    return contacts_between(model, data, model.geom(TABLE_GEOM).id, model.body(EE_BODY).id)


def refuse_if_withheld() -> None:
    """Raise :class:`GroundTruthWithheld` inside :func:`ground_truth_withheld` (what :func:`tool_contacts` does)."""
    if _withheld_for is not None:
        raise GroundTruthWithheld(
            f"{_withheld_for} called forcelab.scene's ground truth (tool_contacts), which is what it is to compute: "
            "read each contact with mujoco.mj_contactForce and rotate it to world axes (contact.frame)"
        )


def contacts_between(
    model: mujoco.MjModel, data: mujoco.MjData, table: int, ee: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`tool_contacts` with the table geom's and the tool body's ids given (a recorder's, at every step)."""
    refuse_if_withheld()
    forces, points, geoms = [], [], []
    wrench_contact = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        geom1, geom2 = int(contact.geom1), int(contact.geom2)
        if table not in (geom1, geom2):
            continue
        tool_geom = geom2 if geom1 == table else geom1
        if model.geom_bodyid[tool_geom] != ee:
            continue
        mujoco.mj_contactForce(model, data, i, wrench_contact)
        # mj_contactForce is in the contact frame (rows of contact.frame, normal first);
        # it is the force geom1 exerts on geom2. The collider orders the pair by geom type.
        f_on_geom2_world = contact.frame.reshape(3, 3).T @ wrench_contact[:3]
        forces.append(f_on_geom2_world if geom2 == table else -f_on_geom2_world)
        points.append(contact.pos.copy())
        geoms.append(tool_geom)
    if not forces:
        return np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, dtype=int)
    return np.array(forces), np.array(points), np.array(geoms, dtype=int)


def foot_forces(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Ground truth (4, 3) [N]: the force each foot of the flat tool applies on the table, world axes, in
    ``FOOT_GEOMS`` order; a row of zeros for a foot off the table."""
    forces, _, geoms = tool_contacts(model, data)
    per_foot = np.zeros((len(FOOT_GEOMS), 3))
    for k, name in enumerate(FOOT_GEOMS):
        per_foot[k] = forces[geoms == model.geom(name).id].sum(axis=0)
    return per_foot


def apply_wrench(
    model: mujoco.MjModel, data: mujoco.MjData, body_id: int, force_world, point_world, torque_world=None
) -> None:
    """Apply an external force [N] acting at ``point_world`` [m] (and a torque [N·m]) to one body, world axes.

    ``data.xfrc_applied`` acts at the body's centre of mass, so the torque of
    the force about that point is added. Needs the body's pose (``mj_forward``).
    """
    force_world = np.asarray(force_world, dtype=float)
    torque_world = np.zeros(3) if torque_world is None else np.asarray(torque_world, dtype=float)
    r_com_to_point = np.asarray(point_world, dtype=float) - data.xipos[body_id]
    data.xfrc_applied[body_id, :3] = force_world
    data.xfrc_applied[body_id, 3:] = torque_world + np.cross(r_com_to_point, force_world)


def apply_tip_wrench(model: mujoco.MjModel, data: mujoco.MjData, force_world, torque_world=None) -> None:
    """Apply an external force [N] (and torque [N·m], about the tip centre) to the ``end_effector`` body."""
    ee = model.body(EE_BODY).id
    apply_wrench(model, data, ee, force_world, data.xpos[ee], torque_world)


def hold_still(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Set the motors' torques so that they cancel every other force on the joints (qacc = 0), then mj_forward.

    With ``ctrl`` = 0, ``qfrc_smooth`` is gravity, the applied loads and the
    passive forces; the scene's motors (gear 1, one per joint in joint order)
    cancel it exactly. Without contacts the arm is then static; ``ctrlrange``
    is not applied, so the caller checks what it needs.
    """
    data.ctrl[:] = 0.0
    mujoco.mj_forward(model, data)
    data.ctrl[:] = -data.qfrc_smooth  # [N·m]
    mujoco.mj_forward(model, data)
