"""ForceLab's autograder (instructors only; students never need it).

It scores a submission against the lab's 100-point rubric by simulating the
student's controllers in closed loop. The student's code runs in a separate,
resource-limited process (:mod:`grader.sandbox`, :mod:`forcelab.runtime.harness`);
this process owns the physics and the score: it replays the torques the
student's controller applied, in its own MuJoCo simulation, and measures the
ground truth there.
"""
