"""Regenerate the golden outputs (``tests/golden/<part>.json``) from the code as it is now.

    .venv/bin/python tests/golden/regenerate.py            # every part: about an hour on 2 busy cores
    .venv/bin/python tests/golden/regenerate.py bank cli   # some parts only

It runs the golden tests (see ``tests/golden_outputs.py``) with ``FORCELAB_GOLDEN=write``:
each builds its module's fixture as the test suite does and writes what it
measured instead of comparing it. The golden files committed with the manifest
refactor (issue 7) were made this way from main *before* the refactor
(4a0b1c4), in a scratch checkout of that commit with this script and the
golden tests copied in. Regenerate a part only for a change that is meant to
change its scores or messages, and say why in the commit message.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PARTS = {  # part: the test that writes it
    "bank": "tests/test_bank.py::test_the_bank_gets_the_golden_grades",
    "example_class": "tests/test_grading_at_scale.py::test_the_example_class_gets_the_golden_gradebook_csv_and_records",
    "cli": "tests/test_cli.py::test_grade_and_validate_give_the_golden_outputs",
    "release": "tests/test_golden_outputs.py::test_the_committed_release_and_solutions_are_the_golden_ones",
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "parts", nargs="*", metavar="PART", help=f"the parts to write: {', '.join(PARTS)} (default: all)"
    )
    chosen = parser.parse_args().parts or list(PARTS)
    unknown = sorted(set(chosen) - set(PARTS))
    if unknown:
        parser.error(f"unknown part {', '.join(unknown)} (known: {', '.join(PARTS)})")
    environment = os.environ | {"FORCELAB_GOLDEN": "write"}
    status = 0
    for part in chosen:  # one at a time: each test module's fixture uses both cores
        print(f"writing {part} ...", file=sys.stderr, flush=True)
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", PARTS[part]]
        status |= subprocess.run(command, cwd=ROOT, env=environment).returncode
    return status


if __name__ == "__main__":
    sys.exit(main())
