"""Grading a class on a dask.distributed cluster: one task per submission, the records back on this machine.

``forcelab autograde --scheduler tcp://HOST:PORT`` sends each submission that
has no grade record to the cluster as one task (:func:`grade_task`). The task
carries the submission's files (its notebooks and code files: what
:func:`grader.records.submission_hash` covers), so the workers need no shared
file system and never see the course directory: not the other students'
work, not the gradebook. On the worker the task writes them to a scratch
folder and grades them in a **subprocess** (``python -m grader.cluster``)
with its own time limit, because Dask cannot cancel a running task: that
subprocess is :func:`grader.records.grade_record`, exactly what a local
``-j N`` worker runs (the same isolated, confined student processes, the same
limits), and it dies with the worker. The record comes back to the
instructor's machine, which saves it (:func:`grader.records.save`) and does
the gradebook, the feedback and the exports centrally.

A worker that is lost mid-task (killed, out of memory, its node gone) has
its tasks re-run by the scheduler on another worker. A record is only ever
written here, once per student, from the first result that arrives, and only
if it was made from the submission's current content (same hash): nothing
is graded into the gradebook twice, and nothing is lost. A run that is
interrupted resumes as a local one does (the records already saved are kept).

Workers need the instructor's environment: the same ForceLab checkout and
pinned packages (``scripts/setup``, or ``environment.yml``). Before any task
is sent, :func:`connect` compares a fingerprint of the grader's code and
pinned versions on every worker with this machine's and refuses a cluster
whose grader differs (it would give other grades). See the README's cluster
section for Slurm and Kubernetes.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from urllib.parse import urlparse

from forcelab import manifest
from grader import layout
from grader.rubric import nothing_graded

# Light imports only above: `forcelab autograde --scheduler` checks the address before it loads the grader.
CRITERION_BUDGET = 180.0  # [s] grader.sandbox.Limits.criterion_budget (tests/test_grading_at_scale.py checks)

CONNECT_SECONDS = 10.0  # [s] to reach the scheduler (a refused connection fails at once)
WORKERS_SECONDS = 30.0  # [s] to wait for the scheduler's first worker
RETRIES = 2  # a task whose grading subprocess failed (not a student's fault) is tried this many more times
# [s] a whole submission's grading, beyond which its subprocess is killed: each criterion may use its budget,
# and the checks under way at the budget's end may finish; the reference takes ~20 s.
SUBMISSION_SECONDS = max(len(a.criteria) for a in manifest.ASSIGNMENTS.values()) * (CRITERION_BUDGET + 60.0)
STARTUP_SECONDS = 60.0  # [s] the grading subprocess's start-up (imports) on a slow node
FINGERPRINT_PACKAGES = ("grader", "forcelab")  # their code decides the grades: it must be the same everywhere
FINGERPRINT_FILES = ("assets",)


class ClusterError(RuntimeError):
    """The cluster cannot be used (the message says why and what to do)."""


# -- the environment every node must share -------------------------------------------------------


def fingerprint() -> str:
    """sha256 of what decides a grade: the grader's and the lab's code, the scene, and the pinned packages."""
    import mujoco
    import numpy

    digest = hashlib.sha256(
        f"python {sys.version_info[:2]} mujoco {mujoco.__version__} numpy {numpy.__version__}".encode()
    )
    for top in (*FINGERPRINT_PACKAGES, *FINGERPRINT_FILES, "notebooks/release"):
        folder = layout.REPO_ROOT / top
        for path in sorted(folder.rglob("*")):
            if path.is_file() and path.suffix in (".py", ".xml", ".ipynb", ".stl", ".obj", ".png"):
                digest.update(str(path.relative_to(layout.REPO_ROOT)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def describe_node() -> dict:
    """What a worker runs (sent back by :func:`connect`'s probe)."""
    return {
        "fingerprint": fingerprint(),
        "python": sys.executable,
        "host": socket.gethostname(),
        "root": str(layout.REPO_ROOT),
    }


# -- connecting ------------------------------------------------------------------------------------


def check_reachable(address: str, seconds: float = CONNECT_SECONDS) -> None:
    """Fail at once (ClusterError) when nothing listens at a tcp:// address; other protocols are left to Dask."""
    parsed = urlparse(address if "://" in address else f"tcp://{address}")
    if parsed.scheme not in ("tcp", "tls"):
        return
    if not parsed.hostname or not parsed.port:
        raise ClusterError(f"{address!r} is not a scheduler address: give tcp://HOST:PORT (as `dask scheduler` prints)")
    try:
        with socket.create_connection((parsed.hostname, parsed.port), timeout=seconds):
            pass
    except OSError as error:
        raise ClusterError(
            f"no Dask scheduler reachable at {address} ({error.strerror or error}): start one with "
            f"`dask scheduler --port {parsed.port}` and workers with `dask worker {address}` "
            "(README: grading on a cluster); nothing was graded or changed"
        ) from None


class _OneLineRecords(logging.Filter):
    """A log record of dask.distributed's client as one line: its traceback cut to the exception's last line.

    The instructor's run says itself what a lost scheduler or worker means and what to
    do; distributed's own records (it retries, reconnects, gives up) stay, without the
    internals' tracebacks.
    """

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            error = record.exc_info[1]
            record.msg = f"{record.getMessage()} ({type(error).__name__}: {error})"
            record.args = ()
        record.exc_info = record.exc_text = record.stack_info = None
        return True


def _quiet_distributed_logs() -> None:
    """Every handler of the ``distributed`` loggers writes one-line records (see :class:`_OneLineRecords`)."""
    for handler in logging.getLogger("distributed").handlers:
        if not any(isinstance(f, _OneLineRecords) for f in handler.filters):
            handler.addFilter(_OneLineRecords())


def connect(address: str, log: Callable[[str], None] = print):
    """A ``distributed.Client`` on the scheduler at ``address``, with workers that run this very grader."""
    try:
        import distributed
    except ImportError:
        raise ClusterError(
            "--scheduler needs dask.distributed: install the cluster extra (pip install -e '.[cluster]')"
        ) from None
    check_reachable(address)
    _quiet_distributed_logs()
    try:
        client = distributed.Client(address, timeout=CONNECT_SECONDS, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise ClusterError(
            f"could not connect to the Dask scheduler at {address}: {error}; nothing was changed"
        ) from None
    try:
        try:
            client.wait_for_workers(1, timeout=WORKERS_SECONDS)
        except (TimeoutError, distributed.TimeoutError):
            raise ClusterError(
                f"the Dask scheduler at {address} has no workers after {WORKERS_SECONDS:g} s: start them with "
                f"`dask worker {address}` on the nodes; nothing was changed"
            ) from None
        mine = fingerprint()
        nodes = client.run(describe_node)
        differing = {worker: node for worker, node in nodes.items() if node["fingerprint"] != mine}
        if differing:
            names = ", ".join(f"{w} ({n['host']}: {n['root']})" for w, n in sorted(differing.items()))
            raise ClusterError(
                f"{len(differing)} of the {len(nodes)} Dask workers run another version of the grader or of its "
                f"pinned packages, so they would give other grades: {names}. Give every node this checkout and "
                "`scripts/setup` (README: grading on a cluster); nothing was changed"
            )
        log(f"Dask scheduler {address}: {len(nodes)} worker{'s' if len(nodes) != 1 else ''}, same grader as here")
    except BaseException:
        client.close()
        raise
    return client


# -- one task: one submission ------------------------------------------------------------------------


def submission_files(path: Path) -> dict[str, bytes]:
    """{file name: bytes} of what the grader reads of a submission folder (as ``records.submission_hash`` does)."""
    path = Path(path)
    return {p.name: p.read_bytes() for p in sorted(path.iterdir()) if p.is_file() and p.suffix in (".ipynb", ".py")}


def _die_with_parent() -> None:
    import ctypes
    import signal

    os.setsid()  # its own process group: the student processes it starts go with it on a timeout
    ctypes.CDLL(None).prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG: a lost worker leaves no grader behind


def grade_task(student: str, assignment: str, files: dict[str, bytes], seconds: float = SUBMISSION_SECONDS) -> dict:
    """Grade one submission on a worker, in a subprocess with a time limit; returns its grade record.

    The record's paths are the worker's scratch folder; :func:`localize` puts the
    instructor's in their place. Raises (so that Dask retries the task
    elsewhere) only when the grading subprocess itself failed.
    """
    with tempfile.TemporaryDirectory(prefix="forcelab-task-") as scratch:
        folder = Path(scratch) / "submitted" / student / assignment
        folder.mkdir(parents=True)
        for name, content in files.items():
            (folder / Path(name).name).write_bytes(content)
        output = Path(scratch) / "record.json"
        command = [sys.executable, "-m", "grader.cluster", str(folder), str(output)]
        process = subprocess.Popen(
            command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=_die_with_parent, cwd=scratch
        )
        try:
            _, stderr = process.communicate(timeout=seconds + STARTUP_SECONDS)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, 9)
            process.communicate()
            return _timed_out_record(folder, seconds, assignment)
        if process.returncode != 0 or not output.exists():
            tail = stderr.decode(errors="replace").strip().splitlines()[-5:]
            raise RuntimeError(f"the grading subprocess exited with {process.returncode}: {' / '.join(tail)}")
        record = json.loads(output.read_text(encoding="utf-8"))
        record["worker_folder"] = str(folder)
        return record


def _timed_out_record(folder: Path, seconds: float, assignment: str = manifest.DEFAULT) -> dict:
    """The record of a submission whose grading was stopped: every criterion of its assignment at 0, with why."""
    from grader import records

    reason = f"grading this submission took longer than {seconds:g} s and was stopped; tell your instructor"
    return {
        "version": records.RECORD_VERSION,
        "hash": records.submission_hash(folder),
        "path": str(folder),
        "worker_folder": str(folder),
        "error": reason,
        "plots": {},
        "grade": nothing_graded(reason, assignment).as_dict(),
        "seconds_total": seconds,
    }


def localize(record: dict, path: Path) -> dict:
    """The worker's record with the instructor's submission path wherever the worker's scratch path was."""
    worker_folder = record.pop("worker_folder", None)
    if worker_folder:
        text = json.dumps(record).replace(json.dumps(worker_folder)[1:-1], json.dumps(str(path))[1:-1])
        record = json.loads(text)
    record["path"] = str(path)
    return record


# -- the class ---------------------------------------------------------------------------------------


def grade_on_cluster(
    client,
    assignment: str,
    paths: dict[str, Path],
    out_dir: Path,
    on_record: Callable[[str, dict | None, str | None], None],
) -> None:
    """Grade ``paths`` ({student: submission folder}) on the cluster; ``on_record(student, record, error)`` each.

    Each record is saved into ``out_dir`` (once per student) before ``on_record``
    sees it. A record made from other content than the submission's current
    one (it changed during the run) is not saved: the next run grades it.
    """
    import distributed

    from grader import records

    futures = {}
    for student, path in paths.items():
        future = client.submit(
            grade_task,
            student,
            assignment,
            submission_files(path),
            key=f"forcelab-grade-{assignment}-{student}-{records.submission_hash(path)[:16]}-{time.time_ns()}",
            pure=False,
            retries=RETRIES,
        )
        futures[future] = student
    saved: set[str] = set()
    try:
        for future in distributed.as_completed(futures, loop=client.loop):
            student = futures[future]
            if student in saved:
                continue
            try:
                record = future.result()
            except Exception as error:  # noqa: BLE001 - one submission's failure must not stop the class
                on_record(student, None, f"grading failed on the cluster: {error}")
                continue
            record = localize(record, paths[student])
            if record.get("hash") != records.submission_hash(paths[student]):
                on_record(student, None, "the submission changed while it was graded: run autograde again")
                continue
            records.save(out_dir, student, record)
            saved.add(student)
            on_record(student, record, None)
    finally:
        client.cancel(list(futures), force=True)


# -- a cluster on this machine (tests, the benchmark, trying it out) -------------------------------------


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as probe:
        probe.bind((host, 0))
        return probe.getsockname()[1]


class LocalCluster:
    """A real ``dask scheduler`` and ``dask worker`` processes (one thread each) on 127.0.0.1.

    Each process is its own process group (``kill`` takes a worker's nanny
    and its worker, and the grading they run, at once). The same commands
    start a cluster by hand: README, grading on a cluster.
    """

    def __init__(self, scratch: Path, workers: int = 2):
        self.scratch = Path(scratch)
        self.scratch.mkdir(parents=True, exist_ok=True)
        self.port = free_port()
        self.address = f"tcp://127.0.0.1:{self.port}"
        self.scheduler = self._start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", str(self.port))
        self.workers: list[subprocess.Popen] = []
        for _ in range(workers):
            self.add_worker()

    def _start(self, name: str, *arguments: str) -> subprocess.Popen:
        dask = Path(sys.executable).parent / "dask"
        with open(self.scratch / f"{name}.log", "w") as log:
            return subprocess.Popen(
                [str(dask), *arguments, "--no-dashboard"],
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                start_new_session=True,
                cwd=self.scratch,
            )

    def add_worker(self) -> subprocess.Popen:
        worker = self._start(f"worker{len(self.workers) + 1}", "worker", self.address, "--nthreads", "1")
        self.workers.append(worker)
        return worker

    def wait_for_workers(self, count: int | None = None, seconds: float = 120.0) -> None:
        import distributed

        count = len([w for w in self.workers if w.poll() is None]) if count is None else count
        with distributed.Client(self.address, timeout=seconds, set_as_default=False) as client:
            client.wait_for_workers(count, timeout=seconds)

    @staticmethod
    def kill(process: subprocess.Popen) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, 9)
        process.wait(timeout=30)

    def close(self) -> None:
        processes = [*self.workers, self.scheduler]
        for process in processes:
            if process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, 15)
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.kill(process)

    def __enter__(self) -> LocalCluster:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def main(argv: Iterable[str] | None = None) -> int:
    """``python -m grader.cluster SUBMISSION OUTPUT``: a task's grading subprocess (the record to OUTPUT)."""
    from grader import records

    submission_folder, output = (list(argv) if argv is not None else sys.argv[1:])[:2]
    record = records.grade_record(Path(submission_folder))
    temporary = Path(output).with_suffix(".tmp")
    temporary.write_text(json.dumps(record), encoding="utf-8")
    os.replace(temporary, output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
