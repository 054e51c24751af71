"""A student's process forked from the zygote is the process ``python -m forcelab.runtime.harness`` started.

Inside :func:`grader.sandbox.forked_student_processes` (all of ``grade.grade``),
each criterion's student process is forked from one process that imported the
harness once. A probe submission reports what its process sees from inside
(its loading cell raises with the report, which comes back in the load
report): the environment, working directory and ``sys.path``, the resource
limits, its own session, the parent-death signal, the open files, the
confinement, the harness as ``__main__``. A forked process must see exactly
what a freshly started one sees, and two forked ones must not share their
random seeds.
"""

from __future__ import annotations

import json
import os

import psutil
import pytest

from grader import sandbox

PROBE = r"""
import ctypes, json, os, random, resource, sys

_libc = ctypes.CDLL(None, use_errno=True)
_signal = ctypes.c_int(0)
_libc.prctl(2, ctypes.byref(_signal), 0, 0, 0)  # PR_GET_PDEATHSIG
_work = os.getcwd()
try:
    os.fork()
    _fork = "allowed"
except PermissionError:
    _fork = "refused"
try:
    open(os.path.join(os.path.dirname(_work), "outside.txt"), "w")
    _outside = "allowed"
except PermissionError:
    _outside = "refused"
_main = sys.modules["__main__"]
_report = {
    "env": sorted((k, v.replace(_work, "<work>")) for k, v in os.environ.items()),
    "path": [p.replace(_work, "<work>") for p in sys.path[:3]],
    "argv3": sys.argv[3] == _work and sys.argv[0].endswith("harness.py"),
    "limits": [resource.getrlimit(r) for r in (resource.RLIMIT_AS, resource.RLIMIT_CPU, resource.RLIMIT_FSIZE,
                                               resource.RLIMIT_CORE)],
    "own_session": os.getsid(0) == os.getpid() == os.getpgid(0),
    "pdeathsig": _signal.value,
    "open_files": len(os.listdir("/proc/self/fd")),
    "cpu_seconds_below_1": resource.getrusage(resource.RUSAGE_SELF).ru_utime < 1.0,
    "fork": _fork,
    "write_outside": _outside,
    "main": [_main.__name__, hasattr(_main, "Harness"), "forcelab.runtime.harness" in sys.modules],
    "random": random.random(),
}
raise RuntimeError("REPORT" + json.dumps(_report, separators=(",", ":")))
"""

LIMITS = sandbox.Limits(memory_bytes=2 * 1024**3, cpu_seconds=77, file_bytes=5 * 1024**2)


def _report(sandbox_: sandbox.Sandbox) -> dict:
    sandbox_.ensure_started()
    (error,) = sandbox_.load_report["impedance_controller"]["errors"]
    return json.loads(error[error.rindex("REPORT") + len("REPORT") :])


def _probe_twice(forked: bool) -> tuple[list[dict], list]:
    reports, kinds = [], []
    context = sandbox.forked_student_processes() if forked else _nothing()
    with context:
        for _ in range(2):
            with sandbox.Sandbox({"impedance_controller": [PROBE]}, limits=LIMITS) as probe:
                reports.append(_report(probe))
                kinds.append(type(probe._process).__name__)
    return reports, kinds


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return None


@pytest.fixture(scope="module")
def probes():
    fresh, fresh_kinds = _probe_twice(forked=False)
    forked, forked_kinds = _probe_twice(forked=True)
    assert fresh_kinds == ["Popen", "Popen"] and forked_kinds == ["_ForkedProcess", "_ForkedProcess"]
    return fresh, forked


def test_a_forked_student_process_sees_what_a_freshly_started_one_sees(probes):
    fresh, forked = probes
    for report in (*fresh, *forked):
        report.pop("random")
    assert forked[0] == fresh[0], {k: (fresh[0][k], forked[0][k]) for k in fresh[0] if fresh[0][k] != forked[0][k]}
    assert forked[1] == fresh[1]


def test_a_forked_student_process_is_limited_confined_and_dies_with_the_grader(probes):
    _, forked = probes
    report = forked[0]
    assert report["limits"] == [[2 * 1024**3] * 2, [77] * 2, [5 * 1024**2] * 2, [0, 0]]
    assert report["own_session"] and report["pdeathsig"] == 9  # SIGKILL
    assert report["fork"] == "refused" and report["write_outside"] == "refused"
    assert report["main"] == ["__main__", True, False]  # the harness runs as python -m runs it
    assert report["cpu_seconds_below_1"]  # its CPU time counts from its own start
    assert ["HOME", "<work>"] in report["env"] and ["TMPDIR", "<work>"] in report["env"]


def test_two_forked_student_processes_do_not_share_their_random_seeds():
    reports, _ = _probe_twice(forked=True)
    assert reports[0]["random"] != reports[1]["random"]


def _runtime_children() -> list[str]:
    """The command lines of this process's descendants that run the sandbox runtime (zygote, harness)."""
    found = []
    for process in psutil.Process().children(recursive=True):
        try:
            command = " ".join(process.cmdline())
        except psutil.Error:  # gone meanwhile
            continue
        if "forcelab.runtime" in command:
            found.append(command)
    return found


def test_nothing_of_the_forked_processes_is_left_and_their_folders_are_removed(tmp_path, monkeypatch):
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    with sandbox.forked_student_processes():
        zygote = sandbox._current_zygote()
        assert zygote is not None
        with sandbox.Sandbox({"impedance_controller": [PROBE]}, limits=LIMITS) as probe:
            probe.ensure_started()
            child = probe._process.pid
        assert not psutil.pid_exists(child) or psutil.Process(child).status() == psutil.STATUS_ZOMBIE
    assert sandbox._current_zygote() is None
    assert not psutil.pid_exists(zygote._process.pid)
    assert _runtime_children() == []  # (other tests of the session may keep processes of their own: a Dask cluster)
    assert os.listdir(tmp_path) == []


def test_a_killed_zygote_costs_nothing_the_sandbox_starts_its_process_itself():
    with sandbox.forked_student_processes():
        zygote = sandbox._current_zygote()
        os.kill(zygote._process.pid, 9)
        zygote._process.wait()
        with sandbox.Sandbox({"impedance_controller": [PROBE]}, limits=LIMITS) as probe:
            report = _report(probe)
            assert type(probe._process).__name__ == "Popen"
        assert report["fork"] == "refused"
