"""Running a student's code in its own process, and talking to it.

:class:`Sandbox` starts ``python -m forcelab.runtime.harness`` in a fresh process
group with resource limits and a scratch working directory, sends it the
student's code, and then one request per check, each with a time limit. A
check whose request times out, or whose process dies, raises
:class:`WorkerTimeout` / :class:`WorkerCrashed`; the sandbox then starts a
fresh process for the next request, so one bad check never takes the others
down.

The process may call back (``ref_call``) for a *remote substitute* - the
reference Jacobian or ForceController standing in for a part of the student's
code that failed its own checks. :class:`ReferenceService` answers those
calls here, with the reference running on a mirror of the student's episode
(kept in sync by replaying the torques the student applied).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import json
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import mujoco
import numpy as np

import forcelab
from forcelab import experiments, scene, sim
from forcelab.runtime import wire
from grader import reference


@dataclasses.dataclass(frozen=True)
class Limits:
    """Resource limits of a student's process. Why these numbers: see the README's grading section."""

    memory_bytes: int = 3 * 1024**3  # [B] address space; MuJoCo + numpy need ~0.5 GB
    cpu_seconds: int = 600  # [s] CPU time over the process's whole life (per criterion)
    file_bytes: int = 64 * 1024**2  # [B] largest file it may write (its output log included)
    load_timeout: float = 60.0  # [s] to import the student's modules
    seconds_per_step: float = 0.0015  # [s] wall time a closed-loop run may take per control step (~25x the reference)
    seconds_per_request: float = 5.0  # [s] plus this, per request
    criterion_budget: float = 180.0  # [s] a criterion's checks stop being started after this (the reference: < 10 s)


class WorkerTimeout(RuntimeError):
    """The student's process did not answer in time (it was killed)."""


class WorkerCrashed(RuntimeError):
    """The student's process died (exit, signal, out of memory)."""


def _resource_limits(limits: Limits) -> list[tuple[int, int]]:
    """(resource, value) of every limit a student's process runs under (soft = hard)."""
    return [
        (resource.RLIMIT_AS, limits.memory_bytes),
        (resource.RLIMIT_CPU, limits.cpu_seconds),
        (resource.RLIMIT_FSIZE, limits.file_bytes),
        (resource.RLIMIT_CORE, 0),
    ]


def _limit_resources(limits: Limits | None):
    """A ``preexec_fn``: own session, death with the grader, and ``limits`` (None: no core files only)."""
    rlimits = _resource_limits(limits) if limits is not None else [(resource.RLIMIT_CORE, 0)]

    def apply():
        os.setsid()  # own process group: killing the group kills whatever it started
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG: it dies with the grader, never outlives it
        for which, value in rlimits:
            resource.setrlimit(which, (value, value))

    return apply


FORCELAB_HOME = Path(forcelab.__file__).resolve().parent.parent  # the folder holding the grader's forcelab package


def _worker_environment(workdir: str) -> dict:
    keep = {k: os.environ[k] for k in ("PATH", "LANG", "LC_ALL", "MUJOCO_GL", "VIRTUAL_ENV") if k in os.environ}
    return keep | {
        "HOME": workdir,
        "TMPDIR": workdir,
        "PYTHONHASHSEED": "0",
        "PYTHONDONTWRITEBYTECODE": "1",
        "OMP_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        # the student's process runs this grader's own lab library (its manifest, its runtime) wherever the grader
        # imported it from: an install, or a checkout on PYTHONPATH (never another forcelab installed beside it)
        "PYTHONPATH": str(FORCELAB_HOME),
    }


def _start_runtime(module: str, fds: tuple[int, ...], more_args: tuple[str, ...], workdir: str, limits):
    """``python -m module FD... ARG...`` of the sandbox runtime: only ``fds`` passed, no stdio, ``workdir`` as its
    folder and home, the student processes' environment, and :func:`_limit_resources` (``limits``) applied."""
    return subprocess.Popen(
        [sys.executable, "-m", module, *map(str, fds), *more_args],
        pass_fds=fds,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=workdir,
        env=_worker_environment(workdir),
        preexec_fn=_limit_resources(limits),
    )


ZYGOTE_SLACK = 30.0  # [s] the forking process answers a wait this long after the wait's own time limit at most


class ZygoteUnavailable(RuntimeError):
    """The forking process could not start a student's process (the sandbox then starts one itself)."""


class _ForkedProcess:
    """A student's process forked by the zygote: the part of ``subprocess.Popen`` a sandbox uses (pid, wait)."""

    def __init__(self, zygote: Zygote, pid: int):
        self.zygote, self.pid, self.returncode = zygote, pid, None

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            code = self.zygote.wait(self.pid, timeout)
            if code is None:
                raise subprocess.TimeoutExpired(f"student process {self.pid}", timeout)
            self.returncode = code
        return self.returncode


class Zygote:
    """``python -m forcelab.runtime.zygote``: a process that has imported the harness once and forks each of a
    submission's student processes (each as isolated as one started with ``python -m forcelab.runtime.harness``:
    see that module). Started by :func:`forked_student_processes`; it dies with this process."""

    def __init__(self):
        self.workdir = tempfile.mkdtemp(prefix="forcelab-zygote-")
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._process = _start_runtime("forcelab.runtime.zygote", (theirs.fileno(),), (), self.workdir, None)
        except BaseException:
            ours.close()
            shutil.rmtree(self.workdir, ignore_errors=True)
            raise
        finally:
            theirs.close()
        self._socket = ours
        self.broken = False

    def _ask(self, message: dict, timeout: float | None, fds: tuple[int, ...] = ()) -> dict:
        if self.broken:
            raise ZygoteUnavailable("the forking process stopped")
        try:
            self._socket.settimeout(timeout)
            socket.send_fds(self._socket, [json.dumps(message).encode()], list(fds))
            data = self._socket.recv(1 << 16)
            if not data:
                raise EOFError("it exited")
            answer = json.loads(data)
        except (OSError, ValueError, EOFError) as error:
            self.close()  # it is not asked again: this submission's later sandboxes start their own processes
            raise ZygoteUnavailable(f"the forking process did not answer ({error})") from None
        if not isinstance(answer, dict) or "error" in answer:
            raise ZygoteUnavailable(f"the forking process refused: {answer}")
        return answer

    def start(self, request_r: int, response_w: int, workdir: str, limits: Limits) -> _ForkedProcess:
        message = {
            "op": "start",
            "workdir": workdir,
            "env": _worker_environment(workdir),
            "rlimits": _resource_limits(limits),
        }
        answer = self._ask(message, limits.load_timeout, (request_r, response_w))
        return _ForkedProcess(self, int(answer["pid"]))

    def wait(self, pid: int, timeout: float | None) -> int | None:
        """The child's exit code (negative: the signal that killed it), None if it runs on after ``timeout``."""
        try:
            answer_within = None if timeout is None else timeout + ZYGOTE_SLACK
            answer = self._ask({"op": "wait", "pid": pid, "timeout": timeout}, answer_within)
        except ZygoteUnavailable:
            return -signal.SIGKILL  # the forking process is gone: its children died with it (parent-death signal)
        return answer["code"]

    def close(self) -> None:
        """Stop the forking process (it kills any child left first) and remove its folder."""
        self.broken = True
        with contextlib.suppress(OSError):
            self._socket.close()
        try:
            self._process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(OSError):
                os.killpg(self._process.pid, signal.SIGKILL)
            self._process.wait()
        shutil.rmtree(self.workdir, ignore_errors=True)


_forking = threading.local()  # .zygote: the Zygote of this thread's current forked_student_processes, .pid


def _current_zygote() -> Zygote | None:
    zygote = getattr(_forking, "zygote", None)
    if zygote is None or zygote.broken or getattr(_forking, "pid", None) != os.getpid():
        return None
    return zygote


@contextlib.contextmanager
def forked_student_processes():
    """Inside, this thread's sandboxes fork their student processes from one :class:`Zygote` (started here,
    stopped on the way out: nothing is left running), instead of starting a new interpreter each.

    Saves the ~0.35 s of CPU each start spent importing numpy, mujoco and the lab library, once per
    criterion of a submission. Where the zygote cannot start or answer, the sandbox starts its process itself.
    """
    if _current_zygote() is not None:  # nested: the outer one serves
        yield
        return
    try:
        zygote = Zygote()
    except OSError:
        zygote = None
    _forking.zygote, _forking.pid = zygote, os.getpid()
    try:
        yield
    finally:
        _forking.zygote = None
        if zygote is not None:
            zygote.close()


# What of the reference ForceController's state the student's process is not sent (it has its own, or the ids).
NOT_SYNCED = frozenset({"model", "data", "ee_body_id", "sensor_id"})
MAX_REFERENCE_CALLS_PER_STEP = 8  # a request may make this many remote calls per simulated step (+ 100)
MAX_CALL_BACK_DEPTH = 4  # calls to the stand-in made from an override it called back, nested at most this deep
MAX_SYNCED_ARRAY = 64  # [values] the largest array a stand-in attribute may become that was None (an approach point)


class StudentCallbackFailed(RuntimeError):
    """The student's override, called back from the reference stand-in, raised or returned nonsense."""


class _StateSync:
    """The reference ForceController's attributes as the student's process last had them, and what changed.

    Which attributes: every plain value (arrays, numbers, flags, None, tuples) the reference sets in its
    ``__init__`` except :data:`NOT_SYNCED`. What comes from the student's process must keep its type
    (an array its shape), or the call is refused.
    """

    def __init__(self, controller):
        self.names = tuple(name for name in vars(controller) if name not in NOT_SYNCED)
        self.nullable = {name for name in self.names if getattr(controller, name) is None}  # e.g. an approach point
        self.seen = wire.SeenValues()

    def give(self, controller) -> dict:
        """The attributes the student's process does not have as they are now (all of them, the first time)."""
        return self.seen.changed({name: getattr(controller, name, None) for name in self.names})

    def take(self, controller, state) -> None:
        if not state:
            return
        if not isinstance(state, dict):
            raise TypeError("the stand-in ForceController's attributes came back unreadable")
        for name, value in state.items():
            if name not in self.names:
                raise AttributeError(f"the stand-in ForceController has no attribute {name!r}")
            current = getattr(controller, name)
            coerced = None if value is None and name in self.nullable else _coerced(current, value, name)
            setattr(controller, name, coerced)
            self.seen.note(name, coerced)


def _coerced(current, value, name: str):
    """``value`` from the student's process, as the type of the reference's ``current`` value of ``name``."""
    try:
        if isinstance(current, np.ndarray):
            array = np.array(value, dtype=float)
            if array.shape != current.shape:
                raise ValueError(f"shape {array.shape}, not {current.shape}")
            return array
        if current is None:
            array = np.array(value, dtype=float)
            if array.size > MAX_SYNCED_ARRAY:
                raise ValueError(f"{array.size} values")
            return array
        if isinstance(current, (bool, np.bool_)):
            return bool(value)
        if isinstance(current, (int, float, np.floating, np.integer)) and not isinstance(value, (str, bytes)):
            return float(value) if isinstance(current, (float, np.floating)) else int(value)
        if isinstance(current, tuple):
            return tuple(float(v) for v in value)[:16]
        if isinstance(current, str):
            return str(value)[:64]
    except (TypeError, ValueError) as error:
        raise ValueError(f"the stand-in ForceController's {name} was set to something unusable: {error}") from None
    raise ValueError(f"the stand-in ForceController's {name} cannot be set from the student's process")


class ReferenceService:
    """Answers a student process's calls to remote substitutes, with the reference in this process."""

    def __init__(self):
        self._models: dict[str, mujoco.MjModel] = {}
        self.episode: sim.Episode | None = None
        self._mirror = None  # [model, data, reference controller, speculative step] of the current experiment
        self._sync: _StateSync | None = None  # the reference controller's attributes, as the student's process has them
        self._methods: tuple[str, ...] = ()  # the reference ForceController's methods

    def begin_experiment(self, spec: dict | None) -> None:
        self.episode = experiments.make(spec).episode if spec else None
        self._mirror = None

    def _model(self, variant: dict | None) -> mujoco.MjModel:
        key = repr(sorted((variant or {}).items()))
        if key not in self._models:
            self._models[key] = scene.load_model(variant)
        return self._models[key]

    def handle(self, call: dict, granted, back=None) -> object:
        """Answer one call to a remote substitute; only a substitute the grader granted answers.

        ``back(message) -> reply``: a call back into the student's process, for a method the
        student's subclass of the stand-in overrides (None: nothing is called back).
        """
        target = call.get("target")
        if target not in granted or not granted[target].get("remote"):
            raise PermissionError(f"no remote substitute {target!r} was granted to this submission")
        if target == "ForceController":
            return self._force_controller(call, back)
        raise ValueError(f"no remote substitute for {target!r}")

    def _force_controller(self, call: dict, back):
        if call["method"] == "__init__" or self._mirror is None:
            model, data = sim.start(self.episode)
            ids = scene.ids(model)
            cls = reference.namespace()["ForceController"]
            controller = cls(model, data, ids["ee_body"], ids["force_sensor"])
            self._methods = tuple(n for n in dir(cls) if callable(getattr(cls, n)) and not n.startswith("__"))
            self._mirror = [model, data, controller, None]
            self._sync = _StateSync(controller)
            self._saved = mujoco.MjData(model)  # the state before a speculative step (allocated once: MjData is costly)
        model, data, controller, ahead = self._mirror
        sync, methods = self._sync, self._methods
        pending = np.asarray(call.get("pending_ctrl", np.zeros((0, model.nu))), dtype=float).reshape(-1, model.nu)
        if ahead is not None:  # the mirror was stepped ahead with the torques last returned
            saved, tau = ahead
            self._mirror[3] = None
            if len(pending) and np.array_equal(pending[0], tau):
                pending = pending[1:]
            else:
                mujoco.mj_copyData(data, model, saved)
        for row in pending:
            data.ctrl[:] = row
            mujoco.mj_step(model, data)
        method, args = call["method"], call.get("args", [])
        if method == "__init__":
            return {"value": None, "state": sync.give(controller), "methods": list(methods)}
        sync.take(controller, call.get("state"))
        if method not in methods:
            raise AttributeError(f"ForceController has no method {method!r}")
        overrides = [name for name in call.get("overrides") or () if name in methods]
        shadowed = {name: controller.__dict__.get(name) for name in overrides}  # a call made from a call back
        for name in overrides:  # the reference's own calls of these go back to the student's subclass
            setattr(controller, name, functools.partial(self._called_back, back, controller, sync, str(name)))
        try:
            result = getattr(type(controller), method)(controller, *args)
        finally:
            for name, previous in shadowed.items():
                if previous is None:
                    controller.__dict__.pop(name, None)
                else:
                    controller.__dict__[name] = previous
        if method != "compute_torques":
            return {"value": _plain(result), "state": sync.give(controller)}
        tau = np.asarray(result, dtype=float)
        saved = self._saved
        mujoco.mj_copyData(saved, model, data)
        data.ctrl[:] = tau
        mujoco.mj_step(model, data)
        self._mirror[3] = (saved, tau)
        # the reading one step ahead, unless the student's subclass reads its force its own way
        after = None if "get_measured_force" in overrides else np.asarray(controller.get_measured_force(), dtype=float)
        return {"value": {"tau": tau, "force_after": after}, "state": sync.give(controller)}

    @staticmethod
    def _called_back(back, controller, sync: _StateSync, name: str, *args):
        """The student's own ``name`` (its subclass overrides it), run in the student's process."""
        if back is None:
            raise StudentCallbackFailed(f"your {name} override cannot be called from here")
        reply = back({"op": "callback", "method": name, "args": list(args), "state": sync.give(controller)})
        if not isinstance(reply, dict) or "error" in reply:
            error = reply.get("error") if isinstance(reply, dict) else "an unreadable reply"
            raise StudentCallbackFailed(str(error)[:1500])
        sync.take(controller, reply.get("state"))
        value = reply.get("result")
        return None if value is None else np.asarray(value, dtype=float)


def _plain(value):
    if isinstance(value, (np.ndarray, float, int, str, bool)) or value is None:
        return value
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


class Sandbox:
    """A student's code in its own process. Use as a context manager."""

    def __init__(
        self,
        modules: dict[str, list[str]],
        substitutes: dict | None = None,
        limits: Limits | None = None,
        isolated: bool = True,
    ):
        self.modules = modules
        self.substitutes = dict(substitutes or {})
        self.limits = limits or Limits()
        self.isolated = isolated
        self.reference = ReferenceService()
        self.load_report: dict = {}
        self.starts = 0
        self._process: subprocess.Popen | _ForkedProcess | None = None
        self._workdir: str | None = None
        self._harness = None
        self._load_failure: tuple | None = None  # (exception class, text): a failed load is not retried
        self.confinement: dict | None = None

    # -- life cycle ----------------------------------------------------------
    def __enter__(self) -> Sandbox:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self) -> None:
        self.starts += 1
        self._workdir = tempfile.mkdtemp(prefix="forcelab-student-")
        if not self.isolated:
            from forcelab.runtime import harness

            self._harness = harness.Harness(self._workdir, _DirectChannel(self.reference, self.substitutes))
        else:
            request_r, request_w = os.pipe()
            response_r, response_w = os.pipe()
            zygote = _current_zygote()
            try:
                self._process = zygote.start(request_r, response_w, self._workdir, self.limits) if zygote else None
            except ZygoteUnavailable:
                self._process = None
            if self._process is None:
                self._process = _start_runtime(
                    "forcelab.runtime.harness", (request_r, response_w), (self._workdir,), self._workdir, self.limits
                )
            os.close(request_r)
            os.close(response_w)
            os.set_blocking(request_w, False)  # a student's process that stops reading cannot block the grader
            self._request_fd, self._response_fd = request_w, response_r
        report = self._exchange(
            {"op": "load", "modules": self.modules, "substitutes": self.substitutes}, self.limits.load_timeout
        )
        if not isinstance(report, dict) or not isinstance(report.get("modules"), dict):
            raise WorkerCrashed("the student's process sent back an unreadable answer to loading the code")
        self.load_report = report["modules"]
        self.confinement = report.get("confinement") if isinstance(report.get("confinement"), dict) else None

    def close(self) -> None:
        if self._process is not None:
            try:
                wire.send(self._request_fd, {"op": "exit"})
            except OSError:
                pass
            self._kill()
        self._harness = None
        if self._workdir:
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    def _kill(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        process.wait()
        for fd in (self._request_fd, self._response_fd):
            try:
                os.close(fd)
            except OSError:
                pass
        if self._workdir:  # the next start makes a fresh scratch folder: nothing of this one is kept
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    # -- requests ------------------------------------------------------------
    def ensure_started(self) -> None:
        """Start the student's process (and load the code) unless it is running."""
        if self._load_failure is not None:
            kind, text = self._load_failure
            raise kind(text)
        if self._process is None and self._harness is None:
            try:
                self._start()
            except WorkerTimeout as error:
                self._load_failure = (WorkerTimeout, f"loading your code took too long ({error})")
            except WorkerCrashed as error:
                self._load_failure = (WorkerCrashed, f"while loading your code: {error}")
            except Exception as error:  # noqa: BLE001 - whatever the student's process sent back while loading
                self._kill()
                self._load_failure = (WorkerCrashed, f"while loading your code: {type(error).__name__}")
            if self._load_failure is not None:
                kind, text = self._load_failure
                raise kind(text)

    def request(self, message: dict, timeout: float) -> dict:
        """Send one request; its answer, or WorkerTimeout / WorkerCrashed (the process is then replaced)."""
        self.ensure_started()
        self.reference.begin_experiment(message.get("spec"))
        return self._exchange(message, timeout)

    def _exchange(self, message: dict, timeout: float) -> dict:
        if self._harness is not None:
            return self._direct(message)
        deadline = time.monotonic() + timeout
        calls = {"made": 0, "limit": MAX_REFERENCE_CALLS_PER_STEP * int(message.get("max_steps", 0)) + 100, "depth": 0}
        try:
            wire.send(self._request_fd, message, deadline)
            while True:
                answer = self._receive(deadline)
                if answer.get("op") != "ref_call":
                    return answer
                self._answer_reference_call(answer, calls, deadline)
        except wire.WireTimeout:
            memory = self._memory_note()
            self._kill()
            raise WorkerTimeout(f"no answer within {timeout:g} s{memory}") from None
        except (wire.WireError, OSError) as error:
            status = self._exit_status()
            raise WorkerCrashed(status or str(error)) from None

    def _receive(self, deadline: float) -> dict:
        answer = wire.recv(self._response_fd, max(0.0, deadline - time.monotonic()))
        if not isinstance(answer, dict):
            raise wire.WireError("the student's process sent something that is not a message")
        return answer

    def _answer_reference_call(self, call: dict, calls: dict, deadline: float) -> None:
        """Answer one ``ref_call``; the reference may call back into the student's process meanwhile."""
        calls["made"] += 1
        if calls["made"] > calls["limit"]:
            raise wire.WireError(f"more than {calls['limit']} calls to the grader in one request")

        def back(callback: dict) -> dict:
            wire.send(self._request_fd, callback, deadline)
            while True:
                reply = self._receive(deadline)
                if reply.get("op") == "callback_result":
                    return reply
                if reply.get("op") != "ref_call":
                    raise wire.WireError("the student's process answered a call back with something else")
                if calls["depth"] >= MAX_CALL_BACK_DEPTH:  # refused: the student's override gets the error
                    too_deep = "your overrides and the stand-in ForceController called each other more than "
                    wire.send(self._request_fd, {"error": too_deep + f"{MAX_CALL_BACK_DEPTH} deep"}, deadline)
                    continue
                calls["depth"] += 1
                try:
                    self._answer_reference_call(reply, calls, deadline)  # the override called the stand-in itself
                finally:
                    calls["depth"] -= 1

        try:
            reply = {"result": self.reference.handle(call, self.substitutes, back)}
        except (wire.WireError, OSError):
            raise
        except Exception as error:  # noqa: BLE001
            reply = {"error": f"{type(error).__name__}: {error}"[:2000]}
        wire.send(self._request_fd, reply, deadline)

    def _memory_note(self) -> str:
        """Where a slow process was also filling its memory, say so: it was on its way to the memory limit.

        Read from ``/proc/<pid>/status`` (VmPeak, the largest address space it held) before it is killed;
        the note is given from half the limit up, where time spent allocating is the likely cause.
        """
        process = self._process
        if process is None:
            return ""
        try:
            status = Path(f"/proc/{process.pid}/status").read_text()
        except OSError:
            return ""
        for line in status.splitlines():
            if line.startswith("VmPeak:"):
                peak_bytes = int(line.split()[1]) * 1024  # [B] (the file gives kB)
                break
        else:
            return ""
        limit_bytes = self.limits.memory_bytes
        if peak_bytes < limit_bytes / 2:
            return ""
        return f"; by then it held {peak_bytes / 1024**3:.1f} GB of its {limit_bytes / 1024**3:.1f} GB memory limit"

    def _exit_status(self) -> str:
        process = self._process
        if process is None:
            return ""
        try:
            code = process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            code = None
        self._kill()
        if code is None:
            return "the process stopped answering"
        if code < 0:
            return f"the process was killed by signal {signal.Signals(-code).name}"
        return f"the process exited with code {code}"

    def _direct(self, message: dict) -> dict:
        handler = getattr(self._harness, f"op_{message['op']}")
        return handler(message)


class _DirectChannel:
    """In-process stand-in for the pipe (the benchmark's 'no isolation' mode)."""

    def __init__(self, reference_service: ReferenceService, granted: dict):
        self.reference_service = reference_service
        self.granted = granted  # the substitutes the grader granted: only these answer

    def call_grader(self, message, on_callback=None):
        return self.reference_service.handle(message, self.granted, on_callback)
