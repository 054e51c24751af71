"""The lab's scene: loading it (and its hidden variants), its named elements, the
home pose, and the ground-truth contact force.

Every quantity is in SI units and world axes unless its name says otherwise.
The element names below are the contract between the scene, the students'
code and the grader; ``tests/test_scene.py`` fails when one goes missing.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import mujoco
import numpy as np

ASSET_DIR = Path(os.environ.get("FORCELAB_ASSETS", Path(__file__).resolve().parent.parent / "assets"))
SCENE_XML = ASSET_DIR / "arm-contact-table.xml"

EE_BODY = "end_effector"  # origin = centre of the spherical tip
PROBE_BODY = "probe"  # the tool below the F/T sensor (its subtree includes end_effector)
SENSOR_SITE = "ft_sensor"
FORCE_SENSOR = "ee_force"
TORQUE_SENSOR = "ee_torque"
TIP_GEOM = "tip"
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

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, values: dict | None) -> SceneVariant:
        if not values:
            return cls()
        values = dict(values)
        if values.get("home_offset") is not None:
            values["home_offset"] = tuple(float(v) for v in values["home_offset"])
        return cls(**values)


NOMINAL = SceneVariant()


def load_model(variant: SceneVariant | dict | None = None) -> mujoco.MjModel:
    """Compile the scene, optionally changed as ``variant`` says."""
    variant = variant if isinstance(variant, SceneVariant) else SceneVariant.from_dict(variant)
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    if variant.table_top_z is not None:
        table_geom = spec.geom(TABLE_GEOM)
        table_body = spec.body(TABLE_BODY)
        half_height = table_geom.size[2]
        table_body.pos = [table_body.pos[0], table_body.pos[1], variant.table_top_z - half_height]
    if variant.friction is not None:
        pair = spec.pair(CONTACT_PAIR)
        pair.friction = [variant.friction, variant.friction, pair.friction[2], pair.friction[3], pair.friction[4]]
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
    return {
        "ee_body": model.body(EE_BODY).id,
        "probe_body": model.body(PROBE_BODY).id,
        "sensor_site": model.site(SENSOR_SITE).id,
        "force_sensor": model.sensor(FORCE_SENSOR).id,
        "torque_sensor": model.sensor(TORQUE_SENSOR).id,
        "tip_geom": model.geom(TIP_GEOM).id,
        "table_geom": model.geom(TABLE_GEOM).id,
        "home_key": model.key(HOME_KEY).id,
    }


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
    """World z [m] of the table's top surface (needs ``mj_forward`` or ``mj_step`` first)."""
    table = model.geom(TABLE_GEOM).id
    return float(data.geom_xpos[table][2] + model.geom_size[table][2])


def tip_radius(model: mujoco.MjModel) -> float:
    """Radius [m] of the probe's spherical tip."""
    return float(model.geom_size[model.geom(TIP_GEOM).id][0])


def contact_height(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """World z [m] of the ``end_effector`` origin when the tip just touches the table."""
    return table_top_z(model, data) + tip_radius(model)


def tip_contact_force(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, int]:
    """Ground truth: the force (3,) [N] the tip applies on the table, world axes, and the number of contacts.

    Pushing down on the table gives a negative z component. This is MuJoCo's
    constraint force (``mj_contactForce``), not a sensor reading.
    """
    tip, table = model.geom(TIP_GEOM).id, model.geom(TABLE_GEOM).id
    f_on_table_world = np.zeros(3)
    count = 0
    wrench_contact = np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        if {contact.geom1, contact.geom2} != {tip, table}:
            continue
        mujoco.mj_contactForce(model, data, i, wrench_contact)
        # mj_contactForce is in the contact frame (rows of contact.frame, normal first);
        # it is the force geom1 exerts on geom2.
        f_on_geom2_world = contact.frame.reshape(3, 3).T @ wrench_contact[:3]
        f_on_table_world += f_on_geom2_world if contact.geom2 == table else -f_on_geom2_world
        count += 1
    return f_on_table_world, count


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
