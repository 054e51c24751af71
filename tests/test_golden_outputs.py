"""The golden outputs themselves: every part is there, the comparison sees a changed score, the release is pinned.

The golden tests compare what the suite's fixtures measure anyway with
``tests/golden/<part>.json`` (see ``tests/golden_outputs.py``); these tests
make sure that comparison can fail, and check the release's part, which
needs no fixture.
"""

from __future__ import annotations

import copy
import json

import pytest
from golden_outputs import GOLDEN_DIR, WRITE, assert_golden, release_digests

PARTS = ("bank", "example_class", "cli", "release")


@pytest.mark.skipif(WRITE, reason="writing the golden outputs")
@pytest.mark.parametrize("part", PARTS)
def test_every_golden_part_is_committed(part):
    path = GOLDEN_DIR / f"{part}.json"
    assert path.exists(), f"tests/golden/{part}.json is missing: run tests/golden/regenerate.py {part}"
    assert json.loads(path.read_text(encoding="utf-8")), f"tests/golden/{part}.json is empty"


@pytest.mark.skipif(WRITE, reason="writing the golden outputs")
def test_a_changed_score_a_changed_message_and_a_lost_variant_are_each_reported():
    golden = json.loads((GOLDEN_DIR / "bank.json").read_text(encoding="utf-8"))
    assert_golden("bank", golden)  # the golden file compares equal to itself
    name = sorted(golden)[0]
    criterion = next(iter(golden[name]["criteria"]))
    lowered = copy.deepcopy(golden)
    lowered[name]["criteria"][criterion]["checks"][0]["score"] -= 0.5
    with pytest.raises(AssertionError, match=f"/{name}/criteria/{criterion}/checks\\[0\\]/score"):
        assert_golden("bank", lowered)
    reworded = copy.deepcopy(golden)
    reworded[name]["criteria"][criterion]["checks"][0]["message"] += " (< 0.6 mm)"
    with pytest.raises(AssertionError, match="message"):
        assert_golden("bank", reworded)
    with pytest.raises(AssertionError, match=f"/{name}: missing"):
        assert_golden("bank", {key: value for key, value in golden.items() if key != name})


def test_the_committed_release_and_solutions_are_the_golden_ones():
    """Every release notebook and reference solution (``forcelab check-release`` proves them fresh) as before."""
    assert_golden("release", release_digests())
