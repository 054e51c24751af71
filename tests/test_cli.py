"""The ``forcelab`` command as an instructor types it: its stdout, stderr and exit status.

Each command runs as its own process (the installed ``forcelab`` script). The
grading runs are started together, two at a time, by one module fixture; the
tests then read what each printed.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from grader.rubric import CRITERIA, PARTS, TITLES

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "notebooks" / "source" / "lab07"
RELEASE = ROOT / "notebooks" / "release" / "lab07"
SOLUTIONS = ROOT / "solutions"
CHECK_KEYS = {"name", "score", "max", "message"}

# printed by the noisy submission: plausible JSON, on both streams, through Python and straight to the descriptors
NOISE = """
import os as _os
import sys as _sys

print('{"total": 100.0, "max_total": 100, "criteria": {}}')
print("import-time chatter " * 200)
_sys.stdout.write('{"total": 100.0}\\n')
print('{"total": 0.0, "error": "stderr"}', file=_sys.stderr)
_os.write(1, b'{"total": 99.0}\\n')
_os.write(2, b'Traceback (most recent call last): fake\\n')
_sys.stdout.flush()
"""
NOISY_TORQUES = """

_compute_torques_quietly = ForceController.compute_torques


def _compute_torques_noisily(self, *args, **kwargs):
    print('{"total": 100.0, "max_total": 100}')
    print("torque chatter " * 20, file=_sys.stderr)
    return _compute_torques_quietly(self, *args, **kwargs)


ForceController.compute_torques = _compute_torques_noisily
"""


def forcelab(*arguments: str, timeout: float = 600) -> subprocess.CompletedProcess:
    script = Path(sys.executable).parent / "forcelab"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "grader.cli"]
    return subprocess.run(
        [*command, *arguments], capture_output=True, text=True, timeout=timeout, cwd=ROOT, stdin=subprocess.DEVNULL
    )


def noisy_submission(folder: Path) -> Path:
    """The reference code files, chattering on stdout and stderr at import and inside compute_torques."""
    folder.mkdir(parents=True)
    for path in sorted(SOLUTIONS.glob("*.py")):
        text = path.read_text()
        if path.stem == "force_controller":
            text = text.replace("\nimport ", NOISE + "\nimport ", 1) + NOISY_TORQUES
        (folder / path.name).write_text(text)
    return folder


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, subprocess.CompletedProcess]:
    scratch = tmp_path_factory.mktemp("cli")
    notebook_folder = shutil.copytree(SOURCE, scratch / "notebooks")
    commands = {
        "solutions": ("grade", str(SOLUTIONS), "--json"),
        "notebook": ("grade", str(SOURCE / "05_surface_following.ipynb"), "--json"),
        "notebooks": ("grade", str(notebook_folder), "--json"),
        "noisy": ("grade", str(noisy_submission(scratch / "noisy")), "--json"),
        "table": ("grade", str(RELEASE)),
        "check-release": ("check-release",),
        "validate": ("validate",),
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(forcelab, *arguments) for name, arguments in commands.items()}
        return {name: future.result() for name, future in futures.items()}


def grade_json(run: subprocess.CompletedProcess) -> dict:
    """stdout, parsed as exactly one JSON value (nothing before or after it), checked against the rubric."""
    assert run.returncode == 0, run.stderr[-3000:]
    assert run.stdout.endswith("}\n") and run.stdout.count("\n") == 1, run.stdout[:500]
    result = json.loads(run.stdout)
    assert {"total", "max_total", "criteria"} <= set(result)
    assert result["max_total"] == 100
    assert list(result["criteria"]) == list(CRITERIA)
    for name, criterion in result["criteria"].items():
        assert criterion["max"] == CRITERIA[name]
        assert 0.0 <= criterion["score"] <= criterion["max"]
        assert criterion["checks"], name
        for check in criterion["checks"]:
            assert set(check) - {"part"} == CHECK_KEYS, (name, check)
            # "part": a share of this criterion graded in another notebook's cell (notebook 01's sensor checks)
            assert PARTS.get(check.get("part"), name) == name, (name, check)
            assert isinstance(check["name"], str) and isinstance(check["message"], str) and check["message"]
            assert 0.0 <= check["score"] <= check["max"]
        assert criterion["score"] == pytest.approx(min(criterion["max"], sum(c["score"] for c in criterion["checks"])))
    assert result["total"] == pytest.approx(sum(c["score"] for c in result["criteria"].values()), abs=1e-6)
    return result


def scores(result: dict) -> dict[str, float]:
    return {name: criterion["score"] for name, criterion in result["criteria"].items()}


# -- forcelab grade --json ---------------------------------------------------------------------------


@pytest.mark.slow
def test_grade_json_of_the_solution_code_files(runs):
    result = grade_json(runs["solutions"])
    assert scores(result) == {**CRITERIA, "analysis": 0.0}
    assert result["total"] == 85.0
    analysis = result["criteria"]["analysis"]["checks"]
    assert all(check["score"] == 0.0 and "not submitted" in check["message"] for check in analysis)


@pytest.mark.slow
def test_grade_json_of_a_single_notebook(runs):
    # 05 holds surface_following (with its own imports); its checks drive it with the reference ForceController
    # and Jacobian, since this submission has none of its own
    result = grade_json(runs["notebook"])
    assert scores(result) == {name: 20.0 if name == "surface_following" else 0.0 for name in CRITERIA}
    assert result["total"] == 20.0
    notes = " ".join(result["criteria"]["surface_following"]["notes"])
    assert "reference ForceController" in notes


@pytest.mark.slow
def test_grade_json_of_a_folder_of_notebooks(runs):
    result = grade_json(runs["notebooks"])
    assert result["total"] == 100.0, runs["notebooks"].stdout
    assert scores(result) == CRITERIA


@pytest.mark.slow
def test_grade_json_stdout_is_only_our_json_whatever_the_student_prints(runs):
    run = runs["noisy"]
    result = grade_json(run)
    assert scores(result) == scores(grade_json(runs["solutions"]))  # printing costs nothing, and fakes nothing
    assert "chatter" not in run.stdout + run.stderr
    assert '"total": 99.0' not in run.stdout + run.stderr


# -- forcelab grade, as a table ----------------------------------------------------------------------


@pytest.mark.slow
def test_grade_without_json_prints_the_rubric_table(runs):
    run = runs["table"]
    assert run.returncode == 0, run.stderr[-3000:]
    lines = run.stdout.splitlines()
    assert lines[0].split() == ["criterion", "score", "max"]
    for name, points in CRITERIA.items():
        (row,) = [line for line in lines if line.startswith(TITLES[name])]
        assert row.split()[-2:] == ["0.00", f"{points:.0f}"], row
    assert lines[-1].split() == ["total", "0.00", "100"]
    assert "NotImplementedError" in run.stdout  # the checks' messages say why the stubs score nothing
    assert "grading jacobian" in run.stderr  # progress goes to stderr
    with pytest.raises(json.JSONDecodeError):
        json.loads(run.stdout)


def test_grade_of_a_path_that_does_not_exist_fails_clearly(tmp_path):
    missing = tmp_path / "no-such-submission"
    run = forcelab("grade", str(missing), "--json")
    assert run.returncode != 0
    assert run.stdout == ""
    assert "forcelab grade:" in run.stderr and str(missing) in run.stderr
    assert "neither a notebook nor a folder" in run.stderr
    assert "Traceback" not in run.stderr


def test_grade_of_a_folder_that_is_not_a_submission_fails_clearly(tmp_path):
    (tmp_path / "notes.txt").write_text("nothing to grade here\n")
    (tmp_path / "helper.py").write_text("X = 1\n")
    run = forcelab("grade", str(tmp_path))
    assert run.returncode != 0
    assert run.stdout == ""
    assert "holds none of the lab's notebooks" in run.stderr and str(tmp_path) in run.stderr
    assert "Traceback" not in run.stderr


# -- check-release and validate on the repository ------------------------------------------------------------


@pytest.mark.slow
def test_check_release_passes_on_the_repository(runs):
    run = runs["check-release"]
    assert run.returncode == 0, run.stderr[-3000:]
    assert "match a fresh generation" in run.stdout
    assert "drift" not in run.stderr


@pytest.mark.slow
def test_validate_gives_100_for_the_instructor_notebooks_and_0_for_the_blank_release(runs):
    run = runs["validate"]
    assert run.returncode == 0, run.stdout + run.stderr[-3000:]
    lines = run.stdout.splitlines()
    assert "instructor source: 100/100 (expected 100) ok" in lines
    assert "blank release: 0/100 (expected 0) ok" in lines


# -- the same outputs as before the refactor (tests/golden_outputs.py) ----------------------------------------


@pytest.mark.slow
def test_grade_and_validate_give_the_golden_outputs(runs):
    """``forcelab grade --json`` of the reference (code files, notebooks, one notebook) and ``forcelab validate``'s
    report are what they were before the refactor (tests/golden/cli.json)."""
    from golden_outputs import assert_golden

    assert_golden(
        "cli",
        {
            "grade": {name: json.loads(runs[name].stdout) for name in ("solutions", "notebook", "notebooks")},
            "validate": {"returncode": runs["validate"].returncode, "stdout": runs["validate"].stdout},
        },
    )
