"""One module per rubric criterion; each defines ``CHECKS``, a list of :class:`grader.runner.Check`.

Thresholds are looser than what the reference reaches (see
``benchmarks/reference.py``) and tight enough that every realistic bug in
the bank (``tests/bank``) fails; each module says why each one is where it is.
"""
