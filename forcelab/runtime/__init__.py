"""The sandbox runtime: what runs a student's code in its own confined process, on the grader's side.

``grader.sandbox`` starts ``python -m forcelab.runtime.harness`` with the
grader's own ``forcelab`` (never the student's install); :mod:`.harness` loads
the submission, answers the grader's requests and records the torques
(:mod:`.zygote` forks those processes, one zygote per graded submission),
:mod:`.confine` applies Landlock and seccomp after loading, :mod:`.wire`
carries the messages (JSON and raw float arrays, never pickles). Students
import none of it: the student bundle's wheel leaves it out (it follows the
release notebooks' imports), and the lab library (``forcelab.*`` outside this
package) does not import it.
"""
