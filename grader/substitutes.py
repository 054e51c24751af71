"""Stand-ins for a failed part, so that a later criterion is graded on its own code.

``compute_jacobian`` is sent to the student's process as code: it is the
lab text's own four lines (public material), and it is called several times
per control step, too often for a round trip to the grader. The reference
ForceController is never sent: it runs here, answering remote calls
(:class:`grader.sandbox.ReferenceService`). Which parts may stand in, for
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


CODE = {"compute_jacobian": COMPUTE_JACOBIAN}  # the stand-ins sent as code (``stand_in="code"`` in the manifest)


def for_parts(parts, assignment: manifest.Assignment = manifest.LAB07) -> dict:
    """The ``substitutes`` field of a load request for the named failed parts (in the manifest's order)."""
    substitutes = {}
    for part in assignment.parts:
        if part.name not in parts:
            continue
        how = {"remote": True} if part.stand_in == "remote" else {"code": CODE[part.name]}
        substitutes[part.name] = {**how, "install_in": list(part.install_in)}
    return substitutes
