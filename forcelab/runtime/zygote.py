"""One process that has imported the harness forks each of a submission's student processes.

Starting ``python -m forcelab.runtime.harness`` costs about 0.35 s of CPU
(the interpreter, numpy, mujoco, the lab library) before a line of the
student's code runs, and a submission starts one per criterion.
``grader.sandbox`` therefore starts this process once per submission
(``python -m forcelab.runtime.zygote FD``, with the student processes'
environment): it imports what the harness imports, then, for each request
on its control socket (``{"op": "start"}`` with the two pipe ends as file
descriptors), forks a child that becomes exactly what the command started
before:

* its own session and process group (``setsid``), the parent-death signal
  (SIGKILL when this process dies, and this process dies with the grader),
  the sandbox's resource limits (set in the child, so its CPU time counts
  from zero), no open file but the two pipe ends and stdin/out/err
  (``/dev/null``);
* its own scratch folder as working directory, ``sys.path[0]``, ``HOME`` and
  ``TMPDIR``, the environment the grader gives it (and nothing else), fresh
  seeds for ``random`` and numpy's global generator;
* the harness run as ``__main__`` (``runpy``), which confines the process
  (Landlock, seccomp) before it runs any student code.

No student code ever runs in this process. ``{"op": "wait"}`` answers a
child's exit code as ``subprocess`` gives it (negative: killed by that
signal); when the socket closes, the children left are killed and it exits.
"""

from __future__ import annotations

import ctypes
import importlib
import json
import os
import random
import resource
import runpy
import signal
import socket
import sys
import tempfile
import time

import forcelab.runtime

HARNESS = "forcelab.runtime.harness"
MAX_MESSAGE = 1 << 16  # [B] a request (the environment, the limits, the scratch folder) is a few kB
WAIT_POLL = 0.005  # [s] how often a wait with a time limit looks at the child
PR_SET_PDEATHSIG = 1  # linux/prctl.h

_libc = ctypes.CDLL(None, use_errno=True)


def _preload() -> tuple[str, dict[str, str]]:
    """Import the harness and all it imports; then forget the harness itself (each child runs it afresh).

    Returns the harness's file and the environment variables those imports set (mujoco sets
    ``PYOPENGL_PLATFORM``): a child gets them on top of its own environment, as its imports would have set them.
    """
    before = dict(os.environ)
    module = importlib.import_module(HARNESS)
    del sys.modules[HARNESS]
    if getattr(forcelab.runtime, "harness", None) is module:
        delattr(forcelab.runtime, "harness")  # as under ``python -m``: the package has no harness attribute
    return module.__file__, {key: value for key, value in os.environ.items() if before.get(key) != value}


def _become_student_process(
    message: dict, fds: list[int], parent_pid: int, ready_fd: int, harness_file: str, imports_set: dict[str, str]
):
    """In the forked child: the state ``python -m forcelab.runtime.harness`` had, then the harness. Never returns."""
    try:
        os.setsid()  # own process group: killing the group kills whatever it started
        _libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)  # it dies with this process, never outlives it
        if os.getppid() != parent_pid:  # this process died before the signal was armed
            os._exit(1)
        os.write(ready_fd, b"1")  # the grader may now kill the child's process group
        for which, value in message["rlimits"]:
            resource.setrlimit(which, (value, value))
        low = 3  # stdin, stdout and stderr stay (/dev/null, as the grader started this process)
        for fd in sorted(set(fds)):
            if low < fd:  # (closerange(n, n) would close every descriptor from n on: close_range(n, n - 1))
                os.closerange(low, fd)
            low = max(low, fd + 1)
        os.closerange(low, max(low + 1, resource.getrlimit(resource.RLIMIT_NOFILE)[0]))
        workdir = message["workdir"]
        os.chdir(workdir)
        os.environ.clear()
        os.environ.update(message["env"])
        os.environ.update(imports_set)
        tempfile.tempdir = None
        random.seed()
        if "numpy.random" in sys.modules:
            sys.modules["numpy.random"].seed()
        sys.path[0] = os.getcwd()  # what ``python -m`` puts first: the working directory
        sys.argv = [harness_file, str(fds[0]), str(fds[1]), workdir]
        runpy.run_module(HARNESS, run_name="__main__", alter_sys=True)
    except BaseException:  # noqa: BLE001 - nothing may return into the zygote's loop
        os._exit(1)
    os._exit(0)


def _exit_code(status: int) -> int:
    return os.waitstatus_to_exitcode(status)


class Zygote:
    def __init__(self, control: socket.socket, harness_file: str, imports_set: dict[str, str]):
        self.control = control
        self.harness_file = harness_file
        self.imports_set = imports_set  # the environment variables the harness's imports set
        self.running: set[int] = set()
        self.finished: dict[int, int] = {}  # pid -> exit code, of the children reaped before they were asked for

    def _reap(self) -> None:
        for pid in list(self.running):
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                self.running.discard(pid)
                self.finished[pid] = _exit_code(status)

    def start(self, message: dict, fds: list[int]) -> dict:
        if len(fds) != 2:
            for fd in fds:
                os.close(fd)
            return {"error": "a start needs the request and response pipe ends"}
        ready_r, ready_w = os.pipe()
        parent_pid = os.getpid()
        pid = os.fork()
        if pid == 0:
            os.close(ready_r)
            self.control.close()
            _become_student_process(message, fds, parent_pid, ready_w, self.harness_file, self.imports_set)
        os.close(ready_w)
        for fd in fds:
            os.close(fd)
        os.read(ready_r, 1)  # b"" if the child died first: its exit code says why
        os.close(ready_r)
        self.running.add(pid)
        return {"pid": pid}

    def wait(self, pid: int, timeout: float | None) -> dict:
        if pid in self.finished:
            return {"code": self.finished.pop(pid)}
        if pid not in self.running:
            return {"error": f"no child {pid}"}
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            done, status = os.waitpid(pid, 0 if deadline is None else os.WNOHANG)
            if done:
                self.running.discard(pid)
                return {"code": _exit_code(status)}
            if time.monotonic() >= deadline:
                return {"code": None}
            time.sleep(WAIT_POLL)

    def serve(self) -> None:
        while True:
            try:
                data, fds, _, _ = socket.recv_fds(self.control, MAX_MESSAGE, 2)
            except OSError:
                break
            if not data:
                for fd in fds:
                    os.close(fd)
                break
            self._reap()
            try:
                message = json.loads(data)
                if message.get("op") == "start":
                    answer = self.start(message, fds)
                elif message.get("op") == "wait":
                    answer = self.wait(int(message["pid"]), message.get("timeout"))
                else:
                    answer = {"error": f"unknown op {message.get('op')!r}"}
            except (ValueError, KeyError, TypeError, OSError) as error:
                answer = {"error": f"{type(error).__name__}: {error}"}
            try:
                self.control.send(json.dumps(answer).encode())
            except OSError:
                break
        self.stop()

    def stop(self) -> None:
        """Kill the children left (each one's process group) and reap them."""
        for pid in list(self.running):
            try:
                os.killpg(pid, signal.SIGKILL)
            except OSError:
                pass
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass
        self.running.clear()


def main(argv: list[str]) -> None:
    harness_file, imports_set = _preload()
    control = socket.socket(fileno=int(argv[1]))
    Zygote(control, harness_file, imports_set).serve()
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv)
