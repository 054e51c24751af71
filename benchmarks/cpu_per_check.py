"""CPU per criterion and per check of one isolated grading, for ``benchmarks/grading.py``.

Imported by ``grading.py`` (section 1), and run as a script to measure another
checkout of ForceLab, e.g. the commit before a change (``grading.py --baseline``)::

    .venv/bin/python benchmarks/cpu_per_check.py CHECKOUT SUBMISSION_FOLDER   # prints JSON

The script grades with ``CHECKOUT``'s grader, and its student processes import
``CHECKOUT``'s forcelab too (``PYTHONPATH`` in their environment), so both
sides of the process boundary are that commit's code; only the installed
packages (the venv) are shared.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from pathlib import Path


def process_cpu_seconds(pid: int | None) -> float:
    """[s] user + system CPU of a live process (0 when there is none)."""
    if pid is None:
        return 0.0
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_per_check(loaded) -> dict:
    """{criterion: {check: (grader CPU [s], student process CPU [s])}} of one isolated grading of ``loaded``.

    Each criterion runs as :func:`grader.grade.grade` runs it (a fresh
    sandbox, the same checks in order); the student's process is read from
    /proc before and after each check, the grader's with ``time.process_time``.
    """
    from grader import grade, substitutes
    from grader.rubric import CRITERIA
    from grader.runner import run_criterion
    from grader.sandbox import Sandbox

    out: dict[str, dict[str, tuple[float, float]]] = {}
    for name in CRITERIA:
        spent: dict[str, tuple[float, float]] = {}

        def measured(check, spent=spent):
            def function(ctx):
                ctx.sandbox.ensure_started()
                process = getattr(ctx.sandbox, "_process", None)
                pid = process.pid if process is not None else None
                own, student = time.process_time(), process_cpu_seconds(pid)
                try:
                    return check.function(ctx)
                finally:
                    spent[check.name] = (time.process_time() - own, process_cpu_seconds(pid) - student)

            return dataclasses.replace(check, function=function)

        parts = substitutes.for_parts(set())
        with Sandbox(loaded.modules_for(grade.CRITERION_MODULES[name]), parts, None, True) as sandbox:
            sandbox.submission = loaded
            start_own = time.process_time()
            sandbox.ensure_started()
            start_student = process_cpu_seconds(sandbox._process.pid if sandbox._process else None)
            spent["(start and load the student's code)"] = (time.process_time() - start_own, start_student)
            run_criterion(name, CRITERIA[name], [measured(c) for c in grade.checks_of(name)], sandbox)
        out[name] = spent
    return out


def main(argv: list[str]) -> int:
    checkout, folder = Path(argv[1]).resolve(), Path(argv[2]).resolve()
    sys.path.insert(0, str(checkout))
    import forcelab
    from grader import sandbox, submission

    if not Path(forcelab.__file__).resolve().is_relative_to(checkout):
        raise SystemExit(f"forcelab was imported from {forcelab.__file__}, not from {checkout}")
    own_environment = sandbox._worker_environment
    sandbox._worker_environment = lambda workdir: own_environment(workdir) | {"PYTHONPATH": str(checkout)}
    print(json.dumps(cpu_per_check(submission.load(folder))))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
