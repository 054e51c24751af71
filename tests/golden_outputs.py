"""The grader's observable outputs pinned before a refactor, so that a change meant to change nothing is seen to.

The golden files (``tests/golden/<part>.json``) hold what the code gave on
main before the refactor: per bank variant its total and, per criterion, the
score, the maximum, every check's score, maximum and message and the notes;
the example class's gradebook (per student, each autograder cell and the
total), its exported CSV rows and its grade records; ``forcelab validate``'s
output; a digest of every committed release notebook and reference solution.

Each golden test reuses the fixture its test module builds anyway (the bank of
``test_bank.py``, the class of ``test_grading_at_scale.py``, the commands of
``test_cli.py``), so comparing costs no extra grading. ``tests/golden/regenerate.py``
runs the same golden tests with ``FORCELAB_GOLDEN=write``: they then write
what they measured instead of comparing it. A change *meant* to change a
score or a message regenerates the part it changes and says why in its commit.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
ROOT = GOLDEN_DIR.parents[1]
WRITE = os.environ.get("FORCELAB_GOLDEN") == "write"  # set by tests/golden/regenerate.py
REGENERATE = "if the change is meant, run `.venv/bin/python tests/golden/regenerate.py` and say why in the commit"
MACHINE_ONLY = ("isolation", "seconds", "timings", "timestamp")  # keys that say how or how fast, not what was measured
TEMPORARY_PATH = re.compile(r"/\S*?/pytest-\d+/[^/\s]+/")  # a fixture's scratch folder, in a message or a note


def comparable(value):
    """A JSON value without what depends on the machine or the run: confinement, timings, checkout, scratch folders."""
    if isinstance(value, dict):
        return {key: comparable(item) for key, item in value.items() if key not in MACHINE_ONLY}
    if isinstance(value, list | tuple):
        return [comparable(item) for item in value]
    if isinstance(value, str):  # the checkout's own path (a scratch copy, a CI clone) is no output either
        return TEMPORARY_PATH.sub("SCRATCH/", value.replace(str(ROOT), "ROOT"))
    return value


def digest(path: Path) -> str:
    """sha256 of a file; a notebook's JSON is parsed first, so that its formatting alone does not count."""
    data = path.read_bytes()
    if path.suffix == ".ipynb":
        data = json.dumps(json.loads(data), sort_keys=True).encode()
    return hashlib.sha256(data).hexdigest()


def release_digests() -> dict[str, str]:
    """{path: digest} of every committed release notebook and reference solution (``forcelab release`` made them)."""
    paths = sorted((ROOT / "notebooks" / "release").rglob("*.ipynb")) + sorted((ROOT / "solutions").glob("*.py"))
    return {str(path.relative_to(ROOT)): digest(path) for path in paths}


def differences(expected, actual, where: str = "") -> list[str]:
    """Where two JSON values differ, as paths (``/ada_correct/criteria/impedance/score: 25.0 != 24.0``)."""
    if isinstance(expected, dict) and isinstance(actual, dict):
        found = []
        for key in sorted(set(expected) | set(actual), key=str):
            if key not in actual:
                found.append(f"{where}/{key}: missing")
            elif key not in expected:
                found.append(f"{where}/{key}: new")
            else:
                found.extend(differences(expected[key], actual[key], f"{where}/{key}"))
        return found
    if isinstance(expected, list) and isinstance(actual, list) and len(expected) == len(actual):
        return [d for i, (a, b) in enumerate(zip(expected, actual)) for d in differences(a, b, f"{where}[{i}]")]
    return [] if expected == actual else [f"{where}: {str(expected)[:300]!r} != {str(actual)[:300]!r}"]


def assert_golden(part: str, actual) -> None:
    """``actual`` (made comparable) is ``tests/golden/<part>.json``; with ``FORCELAB_GOLDEN=write`` it becomes it."""
    path = GOLDEN_DIR / f"{part}.json"
    actual = json.loads(json.dumps(comparable(actual)))  # tuples to lists, keys to strings: as the file has them
    if WRITE:
        GOLDEN_DIR.mkdir(exist_ok=True)
        path.write_text(json.dumps(actual, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        return
    assert path.exists(), f"tests/golden/{part}.json is missing: {REGENERATE.format(part=part)}"
    found = differences(comparable(json.loads(path.read_text(encoding="utf-8"))), actual)
    assert not found, f"{part} differs from the golden outputs ({REGENERATE.format(part=part)}):\n" + "\n".join(
        found[:40]
    )
