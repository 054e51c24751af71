"""ForceLab: a MuJoCo teaching lab on robot force control and compliance.

The package holds what every notebook and the grader share: the scene
(:mod:`forcelab.scene`), the notebook-to-module export
(:mod:`forcelab.export`), plots (:mod:`forcelab.plots`), videos
(:mod:`forcelab.video`) and the students' public self-checks
(:mod:`forcelab.selfcheck`). The autograder lives in the separate
``grader`` package, which students do not need.
"""

import os
import sys

# Headless Linux (CI, a server, a laptop without a display): render with EGL on the CPU.
# It must be decided before the first `import mujoco`, so import forcelab first.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

from forcelab import messages  # noqa: E402
from forcelab.export import use_student_code  # noqa: E402

messages.install()  # in a notebook: an unimplemented stub shows as one line that says what to write

__all__ = ["use_student_code"]
__version__ = "0.1.0"
