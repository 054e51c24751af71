"""ForceLab: a MuJoCo teaching lab on robot force control and compliance.

The package holds what every notebook and the grader share: the scene
(:mod:`forcelab.scene`), the notebook-to-module export
(:mod:`forcelab.export`), plots (:mod:`forcelab.plots`), videos
(:mod:`forcelab.video`) and the students' public self-checks
(:mod:`forcelab.selfcheck`). The autograder lives in the separate
``grader`` package, which students do not need.
"""

from forcelab.export import use_student_code

__all__ = ["use_student_code"]
__version__ = "0.1.0"
