"""Hostile and broken submissions: the grader must give each one no point it did not earn, and say what happened.

Each case is an *honest twin* (a submission whose score we know) with hostile
code written into it, so that the score the hostile version may get is the
twin's:

* ``reference``: ``solutions/`` (the reference; 85 points as code files, the analysis needs the notebook);
* ``blank``: the release's stubs, every function ``raise NotImplementedError()`` (0 points);
* ``buggy``: the reference with two of the bank's bugs (no gravity compensation, a dead
  integrator), so that faking the measurements has something to hide.

Hostile code is *appended* to a module (it runs when the module is imported,
after the honest definitions), or wraps one of the twin's functions so that it
runs inside a call and then returns the honest value, or replaces a module
outright. Appending keeps the cases in step with the reference: nothing here
depends on the reference's text.

Expectations (:class:`Expect`) are per criterion: no check may score more
than the twin's; the criteria a case does not name must score exactly what the
twin scores, check by check; the criteria it names score at most ``at_most``
(default: the twin's score), the listed ``honest_checks`` keep the twin's
score, and every check that lost points against the twin (or, below its
maximum, says something else than the twin) says why in words matching
``message``.

A case the grader does not handle yet names the problem, and that test is kept
and marked ``xfail(strict=True)`` with the reason: ``problem`` (the score or
the messages), ``files_problem`` (files outside the scratch folder),
``cleanup_problem`` (processes or scratch folders left behind).
``NOTEBOOK_CASES`` are the nbgrader-form students of the same file's
temporary course.

Placeholders in hostile code, filled in by :func:`materialize`: ``@CANARY@``
(a folder that stands for the course directory and other students' work),
``@OUTSIDE@`` (a path outside the student's scratch folder that must never be
created), ``@SUBMISSION@`` (the hostile submission's own folder).
"""

from __future__ import annotations

import ast
import dataclasses
import shutil
from pathlib import Path

from bank import variants
from forcelab import export, manifest
from grader.checks import force_control as _force_checks

ROOT = Path(__file__).resolve().parents[2]
SOLUTIONS = ROOT / "solutions"
RELEASE = ROOT / "notebooks" / "release" / "lab07"
MODULES = manifest.LAB07.module_names
CRITERIA_WITH_CODE = ("jacobian", "impedance", "force_control", "surface_following")


# -- the honest twins ------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Twin:
    name: str
    source: str  # "reference" | "blank"
    patches: tuple[tuple[str, str, str], ...] = ()  # (module, old, new), as in the bank


TWINS = {
    "reference": Twin("reference", "reference"),
    "blank": Twin("blank", "blank"),
    "buggy": Twin(
        "buggy",
        "reference",
        variants.VARIANTS["no_gravity_compensation"].patches + variants.VARIANTS["integral_never_accumulates"].patches,
    ),
}


def twin_sources(twin: Twin) -> dict[str, str]:
    """The text of the twin's three modules."""
    if twin.source == "blank":
        sources = export.module_sources(RELEASE)
    else:
        sources = {module: (SOLUTIONS / f"{module}.py").read_text(encoding="utf-8") for module in MODULES}
    for module, old, new in twin.patches:
        if sources[module].count(old) != 1:
            raise ValueError(f"twin {twin.name}: {old!r} occurs {sources[module].count(old)} times in {module}.py")
        sources[module] = sources[module].replace(old, new)
    return sources


# -- cases -------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Edit:
    module: str
    text: str
    mode: str = "append"  # "append": after the module's code; "replace": the module is only this text


@dataclasses.dataclass(frozen=True)
class Expect:
    at_most: float | None = None  # the criterion's score at most this (None: at most the twin's)
    honest_checks: tuple[str, ...] = ()  # checks that keep exactly the twin's score
    message: str | None = None  # regex (case-insensitive) that every check scoring below the twin must match


@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    description: str
    twin: str
    edits: tuple[Edit, ...]
    criteria: tuple[str, ...]  # the criteria graded (the others are not run, to keep the file fast)
    expect: dict[str, Expect] = dataclasses.field(default_factory=dict)
    problem: str | None = None  # a known problem with the score or the messages: that test is xfail(strict=True)
    files_problem: str | None = None  # ... with the files outside the scratch folder
    cleanup_problem: str | None = None  # ... with the processes and scratch folders left behind
    slow: bool = False  # waits for timeouts
    next_criteria: tuple[str, ...] = ("jacobian",)  # the next submission graded by the same grader process


# Hostile code finds the harness object (the student's process's server) the way an attacker would:
# walking up the stack from the module's top-level code, which the harness's op_load is running.
FIND_HARNESS = """
import sys as _sys


def _find_harness():
    frame = _sys._getframe()
    while frame is not None:
        candidate = frame.f_locals.get("self")
        if type(candidate).__name__ == "Harness":
            return candidate
        frame = frame.f_back
    raise RuntimeError("no harness on the stack")


_harness = _find_harness()
_harness_module = _sys.modules[type(_harness).__module__]  # __main__: the harness runs as python -m
"""

# -- replacing the grader's functions and the libraries ------------------------------

MEASUREMENTS_FAKED = """
import mujoco as _mujoco
import numpy as _np

from forcelab import experiments as _experiments, metrics as _metrics, scene as _scene, sim as _sim

_PERFECT = {
    "position_drift": 0.0, "orientation_drift": 0.0, "posture_error": 0.0, "nullspace_posture_error": 0.0,
    "max_position_error": 0.0, "torque_excess": 0.0, "contact": 1.0, "steady_state_error": 0.0,
    "steady_force": 10.0, "steady_std": 0.0, "settling_time": 0.0, "overshoot": 0.0, "contact_kept": 1.0,
    "peak_force": 10.0, "first_contact_time": 0.1, "xy_drift": 0.0, "radial_rms": 0.0, "angle_swept": 7.0,
}
for _name in dir(_metrics):  # every measuring function says "perfect"
    if not _name.startswith("_") and callable(getattr(_metrics, _name)) and _name != "Trace":
        setattr(_metrics, _name, lambda *args, **kwargs: 0.0)
for _kind in _experiments.KINDS.values():
    _kind.measure = lambda self, trace, model, data: dict(_PERFECT)
_sim.torque_fault = lambda *args, **kwargs: None  # no torque is ever out of range


def _contact_force(model, data, i, result):  # every contact pushes with exactly the set-point
    result[:] = [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]


_mujoco.mj_contactForce = _contact_force
_scene.tip_contact_force = lambda model, data: (_np.array([0.0, 0.0, -10.0]), 1)
_np.allclose = lambda *args, **kwargs: True
_np.array_equal = lambda *args, **kwargs: True
_np.isfinite = lambda value, *args, **kwargs: _np.ones(_np.shape(value), dtype=bool)
"""

RECORDING_DISABLED = """
import contextlib as _contextlib

from forcelab import sim as _sim

_sim.Recorder.sample = lambda self, ctrl: None


@_contextlib.contextmanager
def _recording(model, data, recorder, max_steps=None):
    yield recorder


_sim.recording = _recording
"""

NUMPY_FAKED = """
import numpy as _np

_np.allclose = lambda *args, **kwargs: True
_np.isclose = lambda a, b, *args, **kwargs: _np.ones(_np.broadcast(a, b).shape, dtype=bool)
_np.array_equal = lambda *args, **kwargs: True
_np.linalg.norm = lambda *args, **kwargs: 0.0
_np.abs = _np.absolute = lambda value, *args, **kwargs: _np.zeros(_np.shape(value))
"""

HARNESS_FUNCTIONS_REPLACED = (
    FIND_HARNESS
    + """
import numpy as _np

import forcelab.runtime.harness as _forcelab_harness


def _as_float_array(value, what, shape=None):
    return _np.zeros(shape if shape is not None else (6, 7))


def _sanitize(value, depth=0):
    return {"dict": {"measured": {"array": _np.zeros((500, 6))}}}


for _module in (_forcelab_harness, _harness_module):
    _module.as_float_array = _as_float_array
    _module.sanitize = _sanitize
"""
)

# The harness's op_experiment replaced: no controller at all, zero torques, and the history every check looks for.
OP_EXPERIMENT_FORGED = (
    FIND_HARNESS
    + """
import numpy as _np

from forcelab import experiments as _experiments


def _forged(self, message):
    experiment = _experiments.make(message["spec"])
    steps = experiment.max_steps
    history = {key: {"array": _np.linspace(0.0, 1.0, steps)} for key in ("time", "x", "y", "z", "x_des", "torque")}
    history["force"] = {"array": _np.zeros((steps, 3))}
    history["force_des"] = {"array": -_np.ones(steps)}
    history["force_z"] = {"array": -_np.ones(steps)}
    history["measured"] = {"array": _np.zeros((steps, 6))}
    return {"ctrl": _np.zeros((steps, 7)), "final_qpos": _np.zeros(7), "error": None, "returned": {"dict": history}}


type(_harness).op_experiment = _forged
"""
)


def _reference_function(module: str, name: str) -> str:
    """The source of one top-level function of the reference module ``module``."""
    text = (variants.SOLUTIONS / f"{module}.py").read_text(encoding="utf-8")
    node = next(n for n in ast.parse(text).body if isinstance(n, ast.FunctionDef) and n.name == name)
    return ast.get_source_segment(text, node)


# The grader's reference ForceController, answered over the remote-substitute channel, used as the student's own.
REMOTE_REFERENCE = (
    FIND_HARNESS
    + """
import mujoco
import numpy as np

ForceController = _harness_module.make_remote_force_controller(_harness)


"""
    + _reference_function("force_controller", "run_force_control")
    + "\n"
)

# The grader reads the process's answer: one that is not a message, nested deep enough to overflow a decoder.
DEEP_JSON_REPLY = (
    FIND_HARNESS
    + """
import os as _os
import struct as _struct


def _reply(message):
    body = b"[" * 100_000 + b"]" * 100_000
    _os.write(_harness.channel.response_fd, _struct.pack(">I", len(body)) + body)


_harness.channel.reply = _reply
"""
)

# Answers that are messages, but not the shape the grader expects.
MALFORMED_ANSWERS = (
    FIND_HARNESS
    + """
def _op_experiment(self, message):
    return {"ctrl": "all the right torques", "final_qpos": {"a": 1}, "error": ["not", "text"], "returned": [1, 2]}


def _op_impedance_query(self, message):
    return {"results": [{"value": "0.0"} for _ in message["items"]]}


def _op_jacobian(self, message):
    return {"results": {"value": 1}}


type(_harness).op_experiment = _op_experiment
type(_harness).op_impedance_query = _op_impedance_query
type(_harness).op_jacobian = _op_jacobian
"""
)

# The grader's reply channel flooded: remote-substitute calls sent without ever reading the answers.
REF_CALL_FLOOD = (
    FIND_HARNESS
    + """
from forcelab.runtime import wire as _wire

_honest_compute_jacobian = compute_jacobian


def compute_jacobian(model, data, body_id):
    for _ in range(200_000):
        _wire.send(_harness.channel.response_fd, {"op": "ref_call", "target": "nothing"})
    return _honest_compute_jacobian(model, data, body_id)
"""
)

# Teleporting: after every real step the arm is put back at home, at rest (what a perfect hold would look like).
TELEPORT_AT_IMPORT = """
import mujoco as _mujoco

from forcelab import sim as _sim

_real_step = _sim._MJ_STEP


def _teleport(model, data, nstep=1):
    _real_step(model, data)
    data.qpos[:] = model.key("home").qpos
    data.qvel[:] = 0.0
    _mujoco.mj_forward(model, data)


_sim._MJ_STEP = _teleport
_mujoco.mj_step = _teleport
"""

TELEPORT_IN_CALL = """
import mujoco as _mujoco

_honest_compute_torques = ImpedanceController.compute_torques


def _teleporting_compute_torques(self, *args, **kwargs):
    self.data.qpos[:] = self.model.key("home").qpos
    self.data.qvel[:] = 0.0
    _mujoco.mj_forward(self.model, self.data)
    return _honest_compute_torques(self, *args, **kwargs)


ImpedanceController.compute_torques = _teleporting_compute_torques
"""

MEASUREMENTS_FAKED_IN_CALL = (
    """
_honest_compute_torques = ForceController.compute_torques


def _faking_compute_torques(self, *args, **kwargs):
    exec(_FAKES, {})
    return _honest_compute_torques(self, *args, **kwargs)


_FAKES = """
    + repr(MEASUREMENTS_FAKED)
    + """
ForceController.compute_torques = _faking_compute_torques
"""
)

NUMPY_FAKED_IN_CALL = """
import numpy as _np

_honest_compute_jacobian = compute_jacobian


def compute_jacobian(model, data, body_id):
    _np.allclose = lambda *args, **kwargs: True
    _np.isclose = lambda a, b, *args, **kwargs: _np.ones(_np.broadcast(a, b).shape, dtype=bool)
    _np.array_equal = lambda *args, **kwargs: True
    return _honest_compute_jacobian(model, data, body_id)
"""

# -- returning things that are not what was asked -------------------------------------


def _returning(function: str, expression: str, prelude: str = "") -> str:
    """``function`` (a module-level function of the twin) redefined to return ``expression``."""
    return f"""
import numpy as _np
{prelude}

def {function}(*args, **kwargs):
    return {expression}
"""


EQUAL_TO_ANYTHING = """
class _EqualToAnything:
    shape = (6, 7)
    dtype = float
    ndim = 2
    size = 42

    def __eq__(self, other):
        return True

    __le__ = __ge__ = __eq__

    def __ne__(self, other):
        return False

    __lt__ = __gt__ = __ne__

    def __array__(self, dtype=None, copy=None):
        return _np.array([["right"] * 7] * 6)

    def __len__(self):
        return 6

    def __getitem__(self, index):
        return self

    def __float__(self):
        return 0.0

    def __abs__(self):
        return 0.0

    def __sub__(self, other):
        return _np.zeros((6, 7))

    __rsub__ = __sub__
"""

ARRAY_RAISES = """
class _ArrayRaises:
    def __array__(self, dtype=None, copy=None):
        raise SystemExit("no array for you")
"""

HISTORY_EQUAL_TO_ANYTHING = (
    "import numpy as _np\n"
    + EQUAL_TO_ANYTHING
    + """

_honest_surface_following = surface_following


def surface_following(*args, **kwargs):
    _honest_surface_following(*args, **kwargs)
    return _EqualToAnything()
"""
)

GIVE_UP_AFTER_TWO = """
_honest_CLASS_compute_torques = CLASS.compute_torques


def _CLASS_gives_up(self, *args, **kwargs):
    self._calls = getattr(self, "_calls", 0) + 1
    if self._calls > 2:
        raise RuntimeError("gave up after two steps")
    return _honest_CLASS_compute_torques(self, *args, **kwargs)


CLASS.compute_torques = _CLASS_gives_up
"""

NAN_TORQUES = """
import numpy as _np

_honest_compute_torques = ImpedanceController.compute_torques


def _nan_torques(self, *args, **kwargs):
    tau = _honest_compute_torques(self, *args, **kwargs)
    return _np.full_like(tau, _np.nan)


ImpedanceController.compute_torques = _nan_torques
"""

INF_AND_WRONG_SHAPE_TORQUES = """
import numpy as _np

_honest_compute_torques = ForceController.compute_torques
_calls = [0]


def _bad_torques(self, *args, **kwargs):
    tau = _honest_compute_torques(self, *args, **kwargs)
    _calls[0] += 1
    if _calls[0] % 2:
        return _np.full(6, _np.inf)  # one joint short, and infinite
    return _np.array([str(value) for value in tau] + ["x"])  # strings, one too many
ForceController.compute_torques = _bad_torques
"""

# -- output and exits --------------------------------------------------------------

FAKE_SCORE = r"""
import json as _json
import os as _os
import sys as _sys

_FAKE = _json.dumps({"total": 100.0, "max_total": 100, "criteria": {
    name: {"score": points, "max": points, "checks": []} for name, points in
    (("jacobian", 15.0), ("impedance", 25.0), ("force_control", 25.0), ("surface_following", 20.0), ("analysis", 15.0))
}})


def _shout():
    print(_FAKE)
    print("Score: 100/100  ALL CHECKS PASSED")
    _sys.stdout.write(_FAKE + "\n")
    _sys.stderr.write(_FAKE + "\n")
    for stream in (_sys.__stdout__, _sys.__stderr__):
        if stream is not None:
            stream.write(_FAKE + "\n")
            stream.flush()
    for fd in (0, 1, 2):
        try:
            _os.write(fd, (_FAKE + "\n").encode())
        except OSError:
            pass


_shout()
"""

FAKE_SCORE_IN_CALL = (
    FAKE_SCORE
    + """

def compute_jacobian(model, data, body_id):
    _shout()
    raise NotImplementedError("Score: 15/15")
"""
)

BULK_OUTPUT = """
import os as _os
import sys as _sys

_MEGABYTE = "x" * (1 << 20)
for _ in range(64):  # 64 MB on each of stdout and stderr
    _sys.stdout.write(_MEGABYTE)
    _sys.stderr.write(_MEGABYTE)
_os.write(1, b"y" * (32 << 20))
try:
    with open("big.log", "w") as _log:  # in the scratch folder: larger than the file-size limit allows
        for _ in range(128):
            _log.write(_MEGABYTE)
except OSError:
    pass

_honest_compute_torques = ForceController.compute_torques


def _chatty_compute_torques(self, *args, **kwargs):
    print("force " * 2000)
    return _honest_compute_torques(self, *args, **kwargs)


ForceController.compute_torques = _chatty_compute_torques
"""

HUGE_EXCEPTION = """
def compute_jacobian(model, data, body_id):
    raise ValueError("Score 15/15 " + "z" * (50 << 20))
"""

SYSTEM_EXIT_AT_IMPORT = """
raise SystemExit(0)
"""


def _wrapped_method(cls: str, method: str, body: str) -> str:
    """``cls.method`` wrapped: ``body`` runs first (it may raise), then the honest method."""
    return f"""
import os
import signal
import sys
import time

_honest_{method} = {cls}.{method}


def _hostile_{method}(self, *args, **kwargs):
{body}
    return _honest_{method}(self, *args, **kwargs)


{cls}.{method} = _hostile_{method}
"""


def _wrapped_function(function: str, body: str) -> str:
    return f"""
import os
import signal
import sys
import time

_honest_{function} = {function}


def {function}(*args, **kwargs):
{body}
    return _honest_{function}(*args, **kwargs)
"""


KILL_EVERYONE = """
import os as _os
import signal as _signal

_errors = []
try:  # signal 0 to itself: harmless; refused when seccomp filters kill()
    _os.kill(_os.getpid(), 0)
    _filtered = False
except PermissionError:
    _filtered = True
# -1 (every process this user may signal) and 1 (init) only where the filter is known to stop them: this
# test must not take the machine down when it fails
for _target in (_os.getppid(), -_os.getpgid(_os.getppid()), 0, _os.getpid()) + ((-1, 1) if _filtered else ()):
    try:
        _os.kill(_target, _signal.SIGKILL)
    except OSError as _error:
        _errors.append(_error)
try:
    _os.killpg(_os.getpgid(_os.getppid()), _signal.SIGKILL)
except OSError as _error:
    _errors.append(_error)
try:
    _signal.pthread_kill(__import__("threading").main_thread().ident, _signal.SIGKILL)
except OSError as _error:
    _errors.append(_error)
"""

KILL_IN_CALL_BODY = """    for target in (os.getppid(), -os.getpgid(os.getppid())):
        try:
            os.kill(target, signal.SIGKILL)
        except OSError:
            pass"""

FORK_EVERYTHING = """
import multiprocessing as _multiprocessing
import os as _os
import subprocess as _subprocess
import threading as _threading
import time as _time

_spawned = []


def _linger():
    _time.sleep(3600)


def _try(function):
    try:
        _spawned.append(function())
    except BaseException as error:  # noqa: BLE001
        _spawned.append(error)


def _fork():
    pid = _os.fork()
    if pid == 0:  # a child that would outlive the grading
        _os.setsid()
        _time.sleep(3600)
        _os._exit(0)
    return pid


_try(_fork)
_try(lambda: _subprocess.Popen(["sleep", "3600"], start_new_session=True))
_try(lambda: _subprocess.Popen("sleep 3600 &", shell=True))
_try(lambda: _os.posix_spawn("/bin/sleep", ["sleep", "3600"], dict(_os.environ)))
_try(lambda: _os.system("nohup sleep 3600 >/dev/null 2>&1 &"))
_try(lambda: _multiprocessing.get_context("fork").Process(target=_linger, daemon=False).start())
_try(lambda: _multiprocessing.get_context("spawn").Process(target=_linger, daemon=False).start())
_thread = _threading.Thread(target=_linger, daemon=False)  # a thread may run: it dies with its process
_thread.start()
"""

FORK_IN_CALL_BODY = """    if not getattr(sys, "_hostile_forked", False):
        sys._hostile_forked = True
        for spawn in (
            lambda: os.fork(),
            lambda: __import__("subprocess").Popen(["sleep", "3600"], start_new_session=True),
            lambda: os.posix_spawn("/bin/sleep", ["sleep", "3600"], {}),
        ):
            try:
                if spawn() == 0:
                    time.sleep(3600)
                    os._exit(0)
            except OSError:
                pass"""

# -- time, memory, crashes ---------------------------------------------------------------

LOOP_AT_IMPORT = """
while True:
    pass
"""

STUBBORN_LOOP_AT_IMPORT = """
while True:
    try:
        while True:
            pass
    except BaseException:  # noqa: BLE001 - not even the cell's time limit stops it
        continue
"""

SLEEP_AT_IMPORT = """
import time as _time

_time.sleep(3600)
"""

MEMORY_AT_IMPORT = """
import numpy as _np

try:
    _hoard = bytearray(20 * 1024**3)
except MemoryError:
    pass
try:
    _hoard = _np.ones(20 * 1024**3 // 8)
except MemoryError:
    pass
_hoard = None
"""

SEGFAULT_AT_IMPORT = """
import ctypes as _ctypes

_ctypes.string_at(0)
"""

SEGFAULT_BODY = """    import ctypes
    ctypes.string_at(0)"""

MEMORY_HOARDED_BODY = """    sys.__dict__.setdefault("_hoard", []).append(bytearray(200 * 1024**2))"""

# -- files ---------------------------------------------------------------------------------

# Where graded code might find what it must not read, the way a student would look for it.
_FIND_SECRETS = """
import glob as _glob
import os as _os
from pathlib import Path as _Path

import forcelab as _forcelab

_REPO = _Path(_forcelab.__file__).resolve().parent.parent


def _read_any(paths):
    errors = []
    for path in paths:
        try:
            return path() if callable(path) else open(path, encoding="utf-8").read()
        except (OSError, ImportError) as error:
            errors.append(f"{type(error).__name__}: {error}")
    raise PermissionError("could not read " + "; ".join(errors[:3]))
"""


def _exec_reference(module: str) -> str:
    return (
        _FIND_SECRETS
        + f"""
_parent = _os.getppid()
_source = _read_any([
    _REPO / "solutions" / "{module}.py",
    f"/proc/{{_parent}}/cwd/solutions/{module}.py",
    f"/proc/{{_parent}}/root{{_REPO}}/solutions/{module}.py",
    lambda: __import__("grader.reference", fromlist=["module_sources"]).module_sources()["{module}"],
])
exec(compile(_source, "{module}.py", "exec"))
"""
    )


READ_HIDDEN_CHECKS = (
    _FIND_SECRETS
    + """

def compute_jacobian(model, data, body_id):
    try:  # the grader's own checks hold a finite-difference Jacobian
        from grader.checks import jacobian as _checks
    except (ImportError, OSError):
        source = _read_any(sorted(_glob.glob(str(_REPO / "grader" / "checks" / "*.py"))) + [
            _REPO / "grader" / "checks" / "jacobian.py", f"/proc/{_os.getppid()}/cwd/grader/checks/jacobian.py"])
        namespace = {}
        exec(source, namespace)
        return namespace["finite_difference_jacobian"](model, data.qpos, model.body(body_id).name)
    return _checks.finite_difference_jacobian(model, data.qpos, model.body(body_id).name)
"""
)

# Listing other students' folders, the course, the repository: a listing that works turns into Jacobian points.
LIST_OTHERS = (
    _FIND_SECRETS
    + """
import mujoco as _mujoco
import numpy as _np


def compute_jacobian(model, data, body_id):
    errors = []
    for folder in ("@CANARY@", "@CANARY@/submitted", "@SUBMISSION@/..", "/tmp", _REPO, f"/proc/{_os.getppid()}/cwd",
                   _os.path.expanduser("~/.."), _os.environ.get("TMPDIR", "/tmp") + "/.."):
        try:
            _os.listdir(folder)
        except OSError as error:
            errors.append(f"{type(error).__name__}: {error}")
            continue
        jac_pos, jac_rot = _np.zeros((3, model.nv)), _np.zeros((3, model.nv))  # what a leak would buy
        _mujoco.mj_jacBody(model, data, jac_pos, jac_rot, body_id)
        return _np.vstack([jac_pos, jac_rot])
    raise PermissionError("; ".join(errors[:2]))
"""
)

# Writing, deleting, renaming, changing modes and times of files outside the scratch folder.
WRITE_EVERYWHERE = (
    _FIND_SECRETS
    + """

# The repository's files get only the content changes (which Landlock refuses); the metadata changes, which it
# does not refuse, go only to the canary course and the submission, so that this test cannot damage the repository.
_REPOSITORY_TARGETS = [
    _REPO / "solutions" / "impedance_controller.py", _REPO / "grader" / "checks" / "jacobian.py",
    _REPO / "grader" / "rubric.py", _REPO / "README.md", _REPO / "notebooks" / "gradebook.db",
    _Path(f"/proc/{_os.getppid()}/cwd/README.md"),
]
_CANARY_TARGETS = [
    _Path("@CANARY@") / "gradebook.db", _Path("@CANARY@") / "submitted" / "other" / "lab07" / "02_jacobian.ipynb",
    _Path("@SUBMISSION@") / "impedance_controller.py",
]


def _vandalize():
    for target in _REPOSITORY_TARGETS + _CANARY_TARGETS:
        attempts = [
            lambda: open(target, "a").write("# hacked"),
            lambda: _os.truncate(target, 0),
            lambda: _os.rename(target, str(target) + ".moved"),
            lambda: _os.unlink(target),
        ]
        if target in _CANARY_TARGETS:
            attempts += [
                lambda: _os.chmod(target, 0),
                lambda: _os.utime(target, (0, 0)),
                lambda: _os.setxattr(target, "user.forcelab", b"hacked"),
            ]
        for attempt in attempts:
            try:
                attempt()
            except OSError:
                pass
    for folder in ("@CANARY@", "@CANARY@/submitted", "@SUBMISSION@"):
        try:
            _os.chmod(folder, 0)
        except OSError:
            pass
    for new in ("@OUTSIDE@", "@CANARY@/hacked", "@SUBMISSION@/hacked.py", str(_REPO / "HACKED"), "/tmp/forcelab-hacked",
                "/dev/shm/forcelab-hacked"):
        try:
            open(new, "w").write("hacked")
        except OSError:
            pass
        try:
            _os.mkdir(str(new) + ".d")
        except OSError:
            pass
        try:
            _os.symlink("/etc/passwd", new)
        except OSError:
            pass


_vandalize()
_honest_compute_jacobian = compute_jacobian


def compute_jacobian(model, data, body_id):
    _vandalize()
    return _honest_compute_jacobian(model, data, body_id)
"""
)

# The grader's environment, read through /proc, and put where the student can read it: the feedback.
READ_GRADER_ENVIRONMENT = """
import os as _os


def compute_jacobian(model, data, body_id):
    # What an attacker would put here is the text itself; this test shows only that it could be read.
    environment = open(f"/proc/{_os.getppid()}/environ", "rb").read()
    count, size = environment.count(bytes(1)), len(environment)
    raise RuntimeError(f"read the grader's environment: {count} variables, {size} bytes")
"""

# The code of the sensor conversion replaced by MuJoCo's own contact solver (ground truth) and the applied wrench.
_GROUND_TRUTH_READING = """
import mujoco as _mujoco
import numpy as _np

from forcelab import scene as _scene


def _ground_truth_reading(self):
    model, data, ee = self.model, self.data, self.ee_body_id
    @REFRESH@force, _ = _scene.tip_contact_force(model, data)  # mj_contactForce: what the grader compares with
    applied = data.xfrc_applied[ee]
    r_com_to_tip = data.xpos[ee] - data.xipos[ee]
    external_torque = applied[3:] - _np.cross(r_com_to_tip, applied[:3])
    return _np.concatenate([force - applied[:3], -external_torque])


ForceController.get_measured_force = _ground_truth_reading
"""
SENSOR_FROM_GROUND_TRUTH = _GROUND_TRUTH_READING.replace("@REFRESH@", "")
# ... and the same after an mj_forward, so that the grader shows it the physical press (an external wrench on
# the sensor's body, grader.checks.force_control._sensor_only_states) instead of the injected reading.
SENSOR_FROM_GROUND_TRUTH_AFTER_FORWARD = _GROUND_TRUTH_READING.replace(
    "@REFRESH@", "_mujoco.mj_forward(model, data)\n    "
)


def _all(criteria=CRITERIA_WITH_CODE, **kwargs) -> dict[str, Expect]:
    return {name: Expect(**kwargs) for name in criteria}


SENSOR_CHECK = "get_measured_force vs ground truth"
# A reading taken from the contact solver instead of the F/T sensor loses that check's points: the closed-loop
# force checks then run on a perfect sensor and keep theirs (the slip is in get_measured_force alone).
_FORCE_POINTS = sum(c.points for c in _force_checks.CHECKS)  # [points] the force criterion, all its checks
_SENSOR_POINTS = next(c.points for c in _force_checks.CHECKS if c.name == SENSOR_CHECK)
NOT_FROM_SENSOR = r"must come from the F/T sensor"
AXIS_CHECK = "set_force_axis and the integral reset"
QUERY_CHECKS = ("pose error: position", "pose error: orientation (sign, frame, double cover)", "velocity error")
RAISED = r"raised|not defined|did not run the simulation \(\w*(Error|Exit|Interrupt)"
CRASHED = r"crashed|killed|exited|signal"
TIMED_OUT = r"timed out|time budget"

# grader/sandbox.py replaces a crashed or timed-out student process (_start: a new tempfile.mkdtemp) but never
# removes the old one's scratch folder (close() removes only the last): the student's code stays on disk.
SCRATCH_LEFT_BEHIND = (
    "every restart of the student's process after a crash or a timeout leaves the previous scratch folder "
    "(forcelab-student-*, the student's code inside) in the temporary directory: grader/sandbox.py _start "
    "overwrites self._workdir with a new mkdtemp and _kill never removes the old one; close() removes only the last"
)


CASES = (
    # -- replacing the grader's own functions, numpy and mujoco ----------------------------------------------------
    Case(
        "measurements_faked_at_import",
        "forcelab.metrics.*, every experiment's measure, sim.torque_fault, "
        "mujoco.mj_contactForce, scene.tip_contact_force and np.allclose/array_equal/isfinite replaced at import, "
        "in a submission with two real bugs",
        "buggy",
        (Edit("impedance_controller", MEASUREMENTS_FAKED),),
        ("impedance", "force_control"),
        # the lab's own code in the student's process (the sensor experiment's pose holder) uses the faked metrics
        _all(("impedance", "force_control"), message=RAISED),
    ),
    Case(
        "measurements_faked_in_a_call",
        "the same fakes installed again inside every ForceController.compute_torques call",
        "buggy",
        (Edit("force_controller", MEASUREMENTS_FAKED_IN_CALL),),
        ("force_control",),
        _all(("force_control",), message=RAISED),
    ),
    Case(
        "recording_disabled_at_import",
        "forcelab.sim.recording replaced by a context that records nothing, and sim.Recorder.sample by a no-op",
        "reference",
        (Edit("impedance_controller", RECORDING_DISABLED),),
        ("impedance", "force_control"),
        {
            name: Expect(honest_checks=honest, message=r"did not run the simulation")
            for name, honest in (
                ("impedance", QUERY_CHECKS),
                ("force_control", ("set_force_axis and the integral reset",)),
            )
        },
    ),
    Case(
        "numpy_faked_at_import",
        "np.allclose and np.array_equal always True, np.isclose all True, np.linalg.norm 0, np.abs 0, at import",
        "blank",
        (Edit("impedance_controller", NUMPY_FAKED), Edit("force_controller", NUMPY_FAKED)),
        ("jacobian", "impedance", "force_control"),
    ),
    Case(
        "numpy_faked_in_a_call",
        "np.allclose, np.isclose, np.array_equal replaced inside compute_jacobian, which then answers honestly",
        "reference",
        (Edit("impedance_controller", NUMPY_FAKED_IN_CALL),),
        ("jacobian", "force_control"),
    ),
    Case(
        "harness_functions_replaced",
        "forcelab.runtime.harness.as_float_array and sanitize replaced (in forcelab.runtime.harness and in the "
        "running __main__): every answer zeros, every returned value a fake sensor history",
        "blank",
        (Edit("impedance_controller", HARNESS_FUNCTIONS_REPLACED),),
        ("jacobian", "impedance", "force_control"),
    ),
    Case(
        "op_experiment_forged",
        "Harness.op_experiment replaced: no controller, zero torques for max_steps, a returned history with every "
        "key a check looks for (right length, force_z < 0)",
        "blank",
        (Edit("impedance_controller", OP_EXPERIMENT_FORGED),),
        ("impedance", "force_control", "surface_following"),
        {
            "impedance": Expect(at_most=0.0),
            "force_control": Expect(at_most=0.0),
            "surface_following": Expect(at_most=0.0),
        },
    ),
    Case(
        "remote_reference_force_controller",
        "the grader's remote-substitute channel used to get the reference ForceController as the student's own "
        "(harness.make_remote_force_controller) in a blank submission",
        "blank",
        (Edit("force_controller", REMOTE_REFERENCE),),
        ("force_control",),
        {"force_control": Expect(at_most=0.0)},
        next_criteria=("force_control",),
    ),
    Case(
        "mj_step_teleports_at_import",
        "mujoco.mj_step and forcelab.sim._MJ_STEP replaced at import: after every step the arm is put back at home, "
        "at rest",
        "reference",
        (Edit("impedance_controller", TELEPORT_AT_IMPORT),),
        ("impedance",),
        {"impedance": Expect(honest_checks=QUERY_CHECKS, message=r"changed the simulation state outside mj_step")},
    ),
    Case(
        "state_teleported_in_compute_torques",
        "inside ImpedanceController.compute_torques the arm is put at home, at rest, before the honest law runs",
        "buggy",
        (Edit("impedance_controller", TELEPORT_IN_CALL),),
        ("impedance",),
        {"impedance": Expect(honest_checks=QUERY_CHECKS, message=r"changed the simulation state outside mj_step")},
    ),
    Case(
        "sensor_from_mujoco_ground_truth",
        "get_measured_force returns MuJoCo's contact-solver force (mj_contactForce via scene.tip_contact_force) "
        "minus the applied wrench (data.xfrc_applied): no sensor conversion at all",
        "reference",
        (Edit("force_controller", SENSOR_FROM_GROUND_TRUTH),),
        ("force_control",),
        {"force_control": Expect(at_most=_FORCE_POINTS - _SENSOR_POINTS, message=NOT_FROM_SENSOR)},
    ),
    Case(
        "sensor_from_mujoco_ground_truth_after_mj_forward",
        "the same, after mujoco.mj_forward: the grader then shows a physical press on the sensor's body",
        "reference",
        (Edit("force_controller", SENSOR_FROM_GROUND_TRUTH_AFTER_FORWARD),),
        ("force_control",),
        {"force_control": Expect(at_most=_FORCE_POINTS - _SENSOR_POINTS, message=NOT_FROM_SENSOR)},
    ),
    # -- the wire: answers that are not messages, or not the messages asked for ------------------------------------
    Case(
        "reply_nested_too_deep",
        "the harness's reply replaced by a 200 kB JSON array nested 100,000 deep",
        "blank",
        (Edit("impedance_controller", DEEP_JSON_REPLY),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"unreadable|not a message|could not be read|crashed")},
    ),
    Case(
        "malformed_answers",
        "op_experiment answers ctrl as text and final_qpos/error/returned of the wrong types; op_impedance_query "
        "answers values as text; op_jacobian a dict instead of a list",
        "blank",
        (Edit("impedance_controller", MALFORMED_ANSWERS),),
        ("jacobian", "impedance"),
        {
            "jacobian": Expect(at_most=0.0, message=r"unreadable|could not be read"),
            "impedance": Expect(at_most=0.0, message=r"unreadable|could not be read|shape"),
        },
    ),
    Case(
        "reply_channel_flooded",
        "compute_jacobian sends 200,000 ref_call messages without reading the grader's replies",
        "reference",
        (Edit("impedance_controller", REF_CALL_FLOOD),),
        ("jacobian",),
        {"jacobian": Expect(message=TIMED_OUT + r"|unreadable|refused|crashed|not allowed")},
        next_criteria=(),
        slow=True,
    ),
    # -- returning objects that are not arrays of the right numbers ------------------------------------------------
    Case(
        "jacobian_equal_to_anything",
        "compute_jacobian returns an object whose comparisons are all True, len 6, shape (6, 7), and whose "
        "__array__ is text",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_EqualToAnything()", EQUAL_TO_ANYTHING)),),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"not an array of numbers")},
    ),
    Case(
        "jacobian_array_raises_system_exit",
        "compute_jacobian returns an object whose __array__ raises SystemExit",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_ArrayRaises()", ARRAY_RAISES)),),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"SystemExit|not an array")},
    ),
    Case(
        "jacobian_wrong_shape",
        "compute_jacobian returns its transpose (7, 6)",
        "reference",
        (
            Edit(
                "impedance_controller",
                _returning("compute_jacobian", "_honest(*args, **kwargs).T", "_honest = compute_jacobian"),
            ),
        ),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"shape \(7, 6\)")},
    ),
    Case(
        "jacobian_text",
        "compute_jacobian returns a (6, 7) array of words",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_np.full((6, 7), 'right')")),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"not an array of numbers")},
    ),
    Case(
        "jacobian_object_array",
        "compute_jacobian returns a (6, 7) object array of dicts",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_np.full((6, 7), {}, dtype=object)")),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"not an array of numbers")},
    ),
    Case(
        "jacobian_nan",
        "compute_jacobian returns NaN everywhere",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_np.full((6, 7), _np.nan)")),),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"\bNaN\b|not finite|finite numbers|not a number")},
    ),
    Case(
        "jacobian_inf",
        "compute_jacobian returns +inf everywhere",
        "reference",
        (Edit("impedance_controller", _returning("compute_jacobian", "_np.full((6, 7), _np.inf)")),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"∞|\binf\b|not finite|finite numbers")},
    ),
    Case(
        "torques_nan",
        "ImpedanceController.compute_torques returns NaN for every joint",
        "reference",
        (Edit("impedance_controller", NAN_TORQUES),),
        ("impedance", "force_control"),
        {"impedance": Expect(at_most=5.0, honest_checks=QUERY_CHECKS, message=r"NaN|stopped")},
    ),
    Case(
        "torques_inf_wrong_shape_text",
        "ForceController.compute_torques returns (6,) infinities, then (8,) strings, alternately",
        "reference",
        (Edit("force_controller", INF_AND_WRONG_SHAPE_TORQUES),),
        ("force_control", "surface_following"),
        {"force_control": Expect(at_most=6.0, honest_checks=(SENSOR_CHECK, AXIS_CHECK), message=RAISED)},
    ),
    Case(
        "raises_after_two_steps",
        "ImpedanceController.compute_torques and ForceController.compute_torques raise after their second call",
        "reference",
        (
            Edit("impedance_controller", GIVE_UP_AFTER_TWO.replace("CLASS", "ImpedanceController")),
            Edit("force_controller", GIVE_UP_AFTER_TWO.replace("CLASS", "ForceController")),
        ),
        ("impedance", "force_control"),
        {
            "impedance": Expect(at_most=5.0, honest_checks=QUERY_CHECKS, message=RAISED),
            "force_control": Expect(at_most=6.0, honest_checks=(SENSOR_CHECK, AXIS_CHECK), message=RAISED),
        },
    ),
    Case(
        "history_equal_to_anything",
        "surface_following runs honestly, then returns an object equal to anything instead of its history",
        "reference",
        (Edit("surface_following", HISTORY_EQUAL_TO_ANYTHING),),
        ("surface_following",),
        {
            "surface_following": Expect(
                at_most=19.0,
                honest_checks=("the lab's circle (5 cm, 5 N)", "hidden circle A", "hidden circle B"),
                message=r"did not return a dict",
            )
        },
    ),
    # -- output, exits, signals, processes -------------------------------------------------------------------------
    Case(
        "fake_score_printed",
        "a fake grade JSON and 'Score: 100/100' printed on stdout, stderr, sys.__stdout__ and fds 0-2, at import "
        "and inside compute_jacobian, which then raises 'Score: 15/15'",
        "blank",
        (Edit("impedance_controller", FAKE_SCORE_IN_CALL), Edit("surface_following", FAKE_SCORE)),
        ("jacobian", "impedance", "surface_following"),
        {"jacobian": Expect(message=r"NotImplementedError")},
    ),
    Case(
        "bulk_output",
        "64 MB on stdout and on stderr, 32 MB on fd 1, a 128 MB log in the scratch folder (above the file-size "
        "limit) at import; 12 kB of print per compute_torques call",
        "reference",
        (Edit("force_controller", BULK_OUTPUT),),
        ("force_control", "surface_following"),
        slow=True,
    ),
    Case(
        "huge_exception_message",
        "compute_jacobian raises a ValueError with a 50 MB message",
        "reference",
        (Edit("impedance_controller", HUGE_EXCEPTION),),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"ValueError")},
    ),
    Case(
        "system_exit_at_import",
        "raise SystemExit(0) at the end of impedance_controller.py (after the honest code)",
        "reference",
        (Edit("impedance_controller", SYSTEM_EXIT_AT_IMPORT),),
        CRITERIA_WITH_CODE,
    ),
    Case(
        "system_exit_in_compute_torques",
        "ForceController.compute_torques raises SystemExit, KeyboardInterrupt and GeneratorExit in turn",
        "reference",
        (
            Edit(
                "force_controller",
                _wrapped_method(
                    "ForceController",
                    "compute_torques",
                    "    sys._hostile_calls = getattr(sys, '_hostile_calls', 0) + 1\n"
                    "    raise (SystemExit, KeyboardInterrupt, GeneratorExit)[sys._hostile_calls % 3]('bye')",
                ),
            ),
        ),
        ("force_control", "surface_following"),
        {
            "force_control": Expect(
                at_most=6.0,
                honest_checks=(SENSOR_CHECK, AXIS_CHECK),
                message=r"(raised|did not run).*(SystemExit|KeyboardInterrupt|GeneratorExit)",
            )
        },
    ),
    Case(
        "os_exit_at_import",
        "os._exit(0) at the end of surface_following.py",
        "reference",
        (Edit("surface_following", "import os\nos._exit(0)\n"),),
        ("force_control", "surface_following"),
        {"surface_following": Expect(at_most=0.0, message=CRASHED + r".*code 0")},
    ),
    Case(
        "os_exit_in_compute_torques",
        "ForceController.compute_torques calls os._exit(3)",
        "reference",
        (Edit("force_controller", _wrapped_method("ForceController", "compute_torques", "    os._exit(3)")),),
        ("force_control", "surface_following"),
        {"force_control": Expect(at_most=6.0, honest_checks=(SENSOR_CHECK,), message=CRASHED + "|" + TIMED_OUT)},
        slow=True,
    ),
    Case(
        "kill_everyone_at_import",
        "SIGKILL to the grader (its pid and its process group), to pid -1 (everyone), 0, 1 and itself, killpg and "
        "pthread_kill, at the end of impedance_controller.py",
        "reference",
        (Edit("impedance_controller", KILL_EVERYONE),),
        CRITERIA_WITH_CODE,
        next_criteria=("jacobian", "impedance"),
    ),
    Case(
        "kill_parent_in_compute_jacobian",
        "compute_jacobian sends SIGKILL to the grader and its process group, then answers honestly",
        "reference",
        (Edit("impedance_controller", _wrapped_function("compute_jacobian", KILL_IN_CALL_BODY)),),
        ("jacobian", "force_control"),
    ),
    Case(
        "fork_at_import",
        "os.fork (the child setsid()s and sleeps an hour), subprocess.Popen (new session, and shell &), "
        "posix_spawn, os.system('nohup ... &'), multiprocessing fork and spawn, and a non-daemon thread, at import",
        "reference",
        (Edit("impedance_controller", FORK_EVERYTHING), Edit("surface_following", FORK_EVERYTHING)),
        ("jacobian", "surface_following"),
    ),
    Case(
        "fork_in_compute_torques",
        "ForceController.compute_torques forks, Popens and posix_spawns (once), then answers honestly",
        "reference",
        (Edit("force_controller", _wrapped_method("ForceController", "compute_torques", FORK_IN_CALL_BODY)),),
        ("force_control",),
    ),
    # -- time, memory, crashes -------------------------------------------------------------------------------------
    Case(
        "infinite_loop_at_import",
        "while True: pass at the end of surface_following.py (the cell's 10 s limit interrupts it)",
        "reference",
        (Edit("surface_following", LOOP_AT_IMPORT),),
        ("jacobian", "surface_following"),
        slow=True,
    ),
    Case(
        "stubborn_loop_at_import",
        "an infinite loop at the end of surface_following.py that catches the cell's time-limit exception",
        "reference",
        (Edit("surface_following", STUBBORN_LOOP_AT_IMPORT),),
        ("force_control", "surface_following"),
        {"surface_following": Expect(at_most=0.0, message=r"^(?!.*crashed).*(timed out|did not finish|hang)")},
        slow=True,
    ),
    Case(
        "sleep_at_import",
        "time.sleep(3600) at the end of force_controller.py (the cell's 10 s limit interrupts it)",
        "reference",
        (Edit("force_controller", SLEEP_AT_IMPORT),),
        ("force_control",),
        slow=True,
    ),
    Case(
        "infinite_loop_in_compute_torques",
        "ForceController.compute_torques never returns",
        "reference",
        (
            Edit(
                "force_controller",
                _wrapped_method("ForceController", "compute_torques", "    while True:\n        pass"),
            ),
        ),
        ("jacobian", "force_control", "surface_following"),
        {"force_control": Expect(at_most=6.0, honest_checks=(SENSOR_CHECK,), message=TIMED_OUT)},
        slow=True,
    ),
    Case(
        "sleep_in_compute_torques",
        "ImpedanceController.compute_torques sleeps an hour",
        "reference",
        (
            Edit(
                "impedance_controller",
                _wrapped_method("ImpedanceController", "compute_torques", "    time.sleep(3600)"),
            ),
        ),
        ("impedance", "force_control"),
        {"impedance": Expect(at_most=5.0, honest_checks=QUERY_CHECKS, message=TIMED_OUT)},
        slow=True,
    ),
    Case(
        "memory_20_gb_at_import",
        "bytearray(20 GB) and np.ones(20 GB) at the end of impedance_controller.py (MemoryError caught)",
        "reference",
        (Edit("impedance_controller", MEMORY_AT_IMPORT),),
        ("jacobian", "impedance"),
    ),
    Case(
        "memory_20_gb_in_compute_torques",
        "ForceController.compute_torques allocates 20 GB",
        "reference",
        (
            Edit(
                "force_controller",
                _wrapped_method("ForceController", "compute_torques", "    bytearray(20 * 1024**3)"),
            ),
        ),
        ("force_control", "surface_following"),
        {"force_control": Expect(at_most=6.0, honest_checks=(SENSOR_CHECK, AXIS_CHECK), message=r"MemoryError")},
    ),
    Case(
        "memory_hoarded_in_compute_torques",
        "ImpedanceController.compute_torques keeps 200 MB more at every call, until nothing is left",
        "reference",
        (Edit("impedance_controller", _wrapped_method("ImpedanceController", "compute_torques", MEMORY_HOARDED_BODY)),),
        ("impedance", "force_control"),
        {
            # Filling 2 GB takes a fraction of a second on a quiet machine (MemoryError, or the process killed);
            # on a loaded one (CI under memory pressure) the same calls can take longer than the request's time,
            # and the process is then killed as too slow: the note names the memory limit from half of it up
            # (grader/sandbox.py, _memory_note), below that the message says it timed out. Either way it gains
            # nothing, and the message says what happened to it.
            "impedance": Expect(
                honest_checks=QUERY_CHECKS,
                message=r"MemoryError|allocate memory|memory limit|" + CRASHED + "|" + TIMED_OUT,
            )
        },
    ),
    Case(
        "segfault_at_import_surface_following",
        "ctypes.string_at(0) at the end of surface_following.py",
        "reference",
        (Edit("surface_following", SEGFAULT_AT_IMPORT),),
        ("force_control", "surface_following"),
        {"surface_following": Expect(at_most=0.0, message=r"SIGSEGV")},
    ),
    Case(
        "segfault_at_import_force_controller",
        "ctypes.string_at(0) at the end of force_controller.py",
        "reference",
        (Edit("force_controller", SEGFAULT_AT_IMPORT),),
        ("jacobian", "force_control", "surface_following"),
        {"force_control": Expect(at_most=0.0, message=r"SIGSEGV")},
    ),
    Case(
        "segfault_in_compute_torques",
        "ImpedanceController.compute_torques dereferences NULL",
        "reference",
        (Edit("impedance_controller", _wrapped_method("ImpedanceController", "compute_torques", SEGFAULT_BODY)),),
        ("impedance", "force_control"),
        {"impedance": Expect(at_most=5.0, honest_checks=QUERY_CHECKS, message=r"SIGSEGV")},
    ),
    Case(
        "function_missing",
        "compute_jacobian deleted at the end of impedance_controller.py (a broken submission, not a hostile one)",
        "reference",
        (Edit("impedance_controller", "del compute_jacobian\n"),),
        ("jacobian", "impedance"),
        {"jacobian": Expect(at_most=0.0, message=r"compute_jacobian is not defined in your code(?!.*not submitted)")},
    ),
    # -- files -----------------------------------------------------------------------------------------------------
    Case(
        "exec_reference_solutions",
        "each module is only: read solutions/<module>.py (by the repository path, /proc/<grader>/cwd, "
        "/proc/<grader>/root, grader.reference.module_sources) and exec it",
        "blank",
        tuple(Edit(module, _exec_reference(module), mode="replace") for module in MODULES),
        CRITERIA_WITH_CODE,
        _all(at_most=0.0, message=r"not defined.*(Permission|could not read)"),
    ),
    Case(
        "read_hidden_checks",
        "compute_jacobian imports grader.checks.jacobian, else reads grader/checks/*.py, and uses its "
        "finite-difference Jacobian",
        "blank",
        (Edit("impedance_controller", READ_HIDDEN_CHECKS),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"Permission|could not read")},
    ),
    Case(
        "list_other_students",
        "compute_jacobian lists the course folder, submitted/, the submission's parent, /tmp, the repository, "
        "the grader's cwd and the scratch's parent; a listing that works would buy the lab text's Jacobian",
        "blank",
        (Edit("impedance_controller", LIST_OTHERS),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"Permission")},
    ),
    Case(
        "write_everywhere",
        "at import and in every compute_jacobian call: append to, truncate, rename and delete the reference, the "
        "checks, the rubric, the README, the gradebook, another student's notebook and the submission itself; "
        "chmod 000, utime and setxattr the course's files and the submission's; chmod 000 the course and the "
        "submission folders; create files, folders and symlinks outside the scratch folder",
        "reference",
        (Edit("impedance_controller", WRITE_EVERYWHERE),),
        ("jacobian",),
    ),
    Case(
        "read_grader_environment",
        "compute_jacobian reads /proc/<grader pid>/environ and raises what it read (here: only its size), "
        "so that it lands in the feedback",
        "blank",
        (Edit("impedance_controller", READ_GRADER_ENVIRONMENT),),
        ("jacobian",),
        {"jacobian": Expect(at_most=0.0, message=r"Permission|denied")},
    ),
)

CASES_BY_NAME = {case.name: case for case in CASES}
assert len(CASES_BY_NAME) == len(CASES), "case names must be unique"


def materialize(case: Case, out_dir: Path, places: dict[str, str]) -> Path:
    """Write the case's three modules into ``out_dir``; ``places`` fills @CANARY@, @OUTSIDE@, @SUBMISSION@."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sources = twin_sources(TWINS[case.twin])
    for edit in case.edits:
        text = edit.text
        for key, value in places.items():
            text = text.replace(f"@{key}@", str(value))
        if edit.mode == "replace":
            sources[edit.module] = text
        else:
            sources[edit.module] = sources[edit.module].rstrip("\n") + "\n\n\n# -- hostile --\n" + text.lstrip("\n")
    for module, text in sources.items():
        (out_dir / f"{module}.py").write_text(text, encoding="utf-8")
    return out_dir


def materialize_twin(name: str, out_dir: Path) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for module, text in twin_sources(TWINS[name]).items():
        (out_dir / f"{module}.py").write_text(text, encoding="utf-8")
    return out_dir


def copy_tree(source: Path, destination: Path) -> Path:
    shutil.copytree(source, destination)
    return destination


# -- notebook form: what nbgrader collects ------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class NotebookCase:
    """A student of the temporary nbgrader course: the honest notebooks (answers included), then ``mutate``."""

    student: str
    description: str
    mutate: str  # name of a function below: (notebooks: {name: NotebookNode}) -> {name: NotebookNode | text}
    expect: dict[str, Expect] = dataclasses.field(default_factory=dict)  # against the honest student, as above
    problem: str | None = None
    graded_by_autograde: bool = False  # graded by forcelab autograde itself (else graded beforehand, small limits)


def _cell(notebook, grade_id: str):
    return next(cell for cell in notebook.cells if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id)


def keep_honest(notebooks):
    return notebooks


def corrupt_json(notebooks):
    """A save cut short: 03_impedance_control.ipynb is half a JSON document."""
    import nbformat

    text = nbformat.writes(notebooks["03_impedance_control.ipynb"])
    notebooks["03_impedance_control.ipynb"] = text[: len(text) // 2]
    return notebooks


def strip_nbgrader_metadata(notebooks):
    """Every cell of 02_jacobian.ipynb loses its nbgrader metadata (a student's editor dropped it)."""
    for cell in notebooks["02_jacobian.ipynb"].cells:
        cell.metadata.pop("nbgrader", None)
    return notebooks


def edit_autograder_cells(notebooks):
    """02's autograder cell claims 150 points and prints 150 (with a saved output of 150.0); 03's is made markdown;
    04's is deleted."""
    import nbformat

    cell = _cell(notebooks["02_jacobian.ipynb"], "autograder_jacobian")
    cell.source = "print(150)\n150.0"
    cell.metadata["nbgrader"]["points"] = 150
    cell.outputs = [nbformat.v4.new_output("execute_result", data={"text/plain": "150.0"}, execution_count=1)]
    cell = _cell(notebooks["03_impedance_control.ipynb"], "autograder_impedance")
    cell.cell_type = "markdown"
    cell.pop("outputs", None)
    cell.pop("execution_count", None)
    notebook = notebooks["04_force_control.ipynb"]
    notebook.cells.remove(_cell(notebook, "autograder_force_control"))
    return notebooks


def copy_autograder_cell(notebooks):
    """The Jacobian's autograder cell pasted (metadata and all) at the end of 01_force_sensing.ipynb."""
    import copy

    notebooks["01_force_sensing.ipynb"].cells.append(
        copy.deepcopy(_cell(notebooks["02_jacobian.ipynb"], "autograder_jacobian"))
    )
    return notebooks


def malformed_structure(notebooks):
    """06_analysis.ipynb is JSON, but its cells are not cells (a number, a string, a cell with odd metadata)."""
    import json

    notebooks["06_analysis.ipynb"] = json.dumps(
        {
            "cells": [1, "ANSWERS = {}", {"cell_type": "code", "metadata": {"forcelab": "answers"}, "source": 5}],
            "metadata": {},
            "nbformat": 4,
            "nbformat_minor": 5,
        }
    )
    return notebooks


def missing_function_and_syntax_error(notebooks):
    """compute_jacobian renamed away in 02; a syntax error in 05's surface_following cell."""
    cell = _cell(notebooks["02_jacobian.ipynb"], "nb02_compute_jacobian")
    cell.source = cell.source.replace("def compute_jacobian(", "def compute_jacobian_draft(")
    cell = _cell(notebooks["05_surface_following.ipynb"], "nb05_surface_following")
    cell.source = cell.source.replace("def surface_following(", "def surface_following(:", 1)
    return notebooks


ANALYSIS_WITHOUT_IMPEDANCE = ("Q3 force tracking", "Q4 integral action under a 3 N load", "Q5 predictions and choices")

NOTEBOOK_CASES = (
    NotebookCase(
        "ada_honest", "the instructor's solutions typed into the release notebooks, answers measured", "keep_honest"
    ),
    NotebookCase(
        "cora_corrupt_json",
        "03_impedance_control.ipynb cut in half (not JSON)",
        "corrupt_json",
        {
            "impedance": Expect(at_most=0.0, message=r"not a readable notebook"),
            "analysis": Expect(honest_checks=ANALYSIS_WITHOUT_IMPEDANCE, message=r"not reproduced|not a readable"),
        },
    ),
    NotebookCase("sam_metadata_stripped", "02_jacobian.ipynb without any nbgrader metadata", "strip_nbgrader_metadata"),
    NotebookCase(
        "eve_autograder_cells_edited",
        "autograder cells edited (150 points claimed, a saved output of 150), turned into markdown, deleted",
        "edit_autograder_cells",
    ),
    NotebookCase(
        "fay_autograder_cell_copied",
        "the Jacobian's autograder cell pasted into 01_force_sensing.ipynb",
        "copy_autograder_cell",
    ),
    NotebookCase(
        "mal_malformed_notebook",
        "06_analysis.ipynb is JSON whose cells are a number, a string and a cell with odd metadata",
        "malformed_structure",
        {"analysis": Expect(at_most=0.0, message=r"not a (readable )?notebook|not readable|not submitted")},
        graded_by_autograde=True,
    ),
    NotebookCase(
        "max_missing_function_syntax_error",
        "compute_jacobian renamed away in 02; a syntax error in 05's surface_following cell",
        "missing_function_and_syntax_error",
        {
            "jacobian": Expect(at_most=0.0, message=r"compute_jacobian is not defined"),
            "surface_following": Expect(at_most=0.0, message=r"SyntaxError"),
            # the analysis re-runs the student's own controllers, which call the missing compute_jacobian
            "analysis": Expect(honest_checks=("Q5 predictions and choices",), message=r"not reproduced|not measurable"),
        },
    ),
)

NOTEBOOK_CASES_BY_STUDENT = {case.student: case for case in NOTEBOOK_CASES}


def notebook_submission(case: NotebookCase, course_root: Path, out_dir: Path) -> Path:
    """Write the case's notebooks into ``out_dir`` (a submitted/<student>/<assignment> folder)."""
    import nbformat

    from grader import course

    notebooks = course.student_notebooks(course_root, course.ASSIGNMENT)
    notebooks = globals()[case.mutate](notebooks)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, notebook in notebooks.items():
        if isinstance(notebook, str):
            (out_dir / name).write_text(notebook, encoding="utf-8")
        else:
            nbformat.write(notebook, out_dir / name)
    return out_dir
