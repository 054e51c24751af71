"""Stand-ins for a failed part, so that a later criterion is graded on its own code.

``compute_jacobian`` is sent to the student's process as code: it is the
lab text's own four lines (public material), and it is called several times
per control step, too often for a round trip to the grader. The reference
ForceController is never sent: it runs here, answering remote calls
(:class:`grader.sandbox.ReferenceService`).
"""

COMPUTE_JACOBIAN = """
import mujoco as _mujoco
import numpy as _np


def compute_jacobian(model, data, body_id):
    jac_pos = _np.zeros((3, model.nv))
    jac_rot = _np.zeros((3, model.nv))
    _mujoco.mj_jacBody(model, data, jac_pos, jac_rot, body_id)
    return _np.vstack([jac_pos, jac_rot])
"""


def for_parts(parts) -> dict:
    """The ``substitutes`` field of a load request for the named failed parts."""
    substitutes = {}
    if "compute_jacobian" in parts:
        substitutes["compute_jacobian"] = {"code": COMPUTE_JACOBIAN}
    if "ForceController" in parts:
        substitutes["ForceController"] = {"remote": True}
    return substitutes
