"""Quick public checks that students run while they work: shapes, signs, obvious errors.

They are fast (a fraction of a second each), never reveal the reference, and
say what is wrong in physical terms. The score comes from the grader, which
simulates the saved code in closed loop; passing these checks does not
guarantee full marks, failing one almost always costs some.

One module per notebook: ``sensing``, ``jacobian``, ``impedance``,
``force_control``, ``surface_following``, ``analysis``. Each exposes
``run_all(...)``, which the notebook's autograder cell calls.
"""
