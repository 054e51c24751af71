"""Print the bank's score table: each variant graded once by the real isolated grader, two at a time.

    .venv/bin/python tests/bank/table.py        # about 4 minutes on 2 cores

One row per variant: the criterion it aims at (- for the alternatives), the
total and the five criteria. The tests (tests/test_bank.py) assert on the same
grades; this script only shows them.
"""

from __future__ import annotations

import concurrent.futures
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from bank import variants  # noqa: E402
from grader import grade, submission  # noqa: E402
from grader.rubric import CRITERIA  # noqa: E402


def grade_variant(args) -> dict:
    name, folder = args
    return grade.grade(submission.load(variants.prepare(name, Path(folder)))).as_dict()


def main() -> None:
    names = list(variants.VARIANTS)
    with tempfile.TemporaryDirectory() as root:
        with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
            results = list(pool.map(grade_variant, [(name, Path(root) / name) for name in names]))
    header = f"{'variant':34} {'aims at':18} {'total':>6}" + "".join(f" {c[:8]:>8}" for c in CRITERIA)
    print(header)
    print("-" * len(header))
    for name, result in zip(names, results):
        aim = variants.VARIANTS[name].criterion or "-"
        cells = "".join(f" {result['criteria'][c]['score']:8.2f}" for c in CRITERIA)
        print(f"{name:34} {aim:18} {result['total']:6.2f}{cells}")
    print(f"{'max':34} {'':18} {100:6.2f}" + "".join(f" {points:8.2f}" for points in CRITERIA.values()))


if __name__ == "__main__":
    main()
