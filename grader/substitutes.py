"""Stand-ins for a failed part, so that a later criterion is graded on its own code.

``compute_jacobian`` is sent to the student's process as code: it is the
lab text's own four lines (public material), and it is called several times
per control step, too often for a round trip to the grader. The reference
ForceController is never sent: it runs here, answering remote calls
(:class:`grader.sandbox.ReferenceService`); a student's subclass of it (extensions
09 and 10) runs in the student's process on top of the stand-in, which calls back
for the methods the subclass overrides. Which parts may stand in, for
which criteria, and where they are installed is the manifest's
(:mod:`forcelab.manifest`, ``Assignment.parts``).
"""

from forcelab import manifest

COMPUTE_JACOBIAN = """
import mujoco as _mujoco
import numpy as _np


def compute_jacobian(model, data, body_id):
    jac_pos = _np.zeros((3, model.nv))
    jac_rot = _np.zeros((3, model.nv))
    _mujoco.mj_jacBody(model, data, jac_pos, jac_rot, body_id)
    return _np.vstack([jac_pos, jac_rot])
"""


# The lab's sensor conversion (the measured facts of its conventions: the wrench the probe applies on the
# environment, world axes, the weight below the sensor removed, torque about the end_effector origin). It
# stands in for a student's core sensor_wrench_world that failed its checks when an extension is graded.
SENSOR_WRENCH_WORLD = """
import mujoco as _mujoco
import numpy as _np


def sensor_wrench_world(model, data, sensor_id, ee_body_id):
    site = model.sensor_objid[sensor_id]
    probe = model.site_bodyid[site]
    R = data.site_xmat[site].reshape(3, 3)
    p_site = data.site_xpos[site]
    weight = model.body_subtreemass[probe] * model.opt.gravity
    adr = model.sensor_adr[sensor_id]
    force = R @ data.sensordata[adr : adr + 3] + weight
    torque_site = _np.cross(data.subtree_com[probe] - p_site, weight)
    for i in range(model.nsensor):
        if model.sensor_type[i] == _mujoco.mjtSensor.mjSENS_TORQUE and model.sensor_objid[i] == site:
            adr = model.sensor_adr[i]
            torque_site = torque_site + R @ data.sensordata[adr : adr + 3]
    torque_tip = torque_site - _np.cross(data.xpos[ee_body_id] - p_site, force)
    return _np.concatenate([force, torque_tip])
"""


CODE = {
    "compute_jacobian": COMPUTE_JACOBIAN,
    "sensor_wrench_world": SENSOR_WRENCH_WORLD,
}  # the stand-ins sent as code (``stand_in="code"`` in the manifest)


def for_parts(parts, assignment: manifest.Assignment = manifest.LAB07) -> dict:
    """The ``substitutes`` field of a load request for the named failed parts (in the manifest's order)."""
    substitutes = {}
    for part in assignment.parts:
        if part.name not in parts:
            continue
        how = {"remote": True} if part.stand_in == "remote" else {"code": CODE[part.name]}
        substitutes[part.name] = {**how, "install_in": list(part.install_in)}
    return substitutes
