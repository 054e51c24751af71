"""The machinery every criterion's checks use: requests to the student's process, replay, measurement.

A check is a function ``check(ctx) -> Outcome`` registered with :func:`check`
in one of the modules of :mod:`grader.checks`. It asks the student's process
for values (``ctx.query``) or for a closed-loop run (``ctx.run``), which this
module replays in the grader's own simulation and measures with the
experiment's own ``measure`` (the same code the notebooks use), then it
compares the figures with its thresholds and says, in physical terms, what
it measured and what it expected.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable

import mujoco
import numpy as np

from forcelab import experiments, sim
from grader.rubric import CheckResult, CriterionResult
from grader.sandbox import Sandbox, WorkerCrashed, WorkerTimeout

INTERNAL_ERROR = "internal grader error in this check"


class StudentError(Exception):
    """The student's code raised, or returned something unusable; the message says what, for the student."""


@dataclasses.dataclass
class Outcome:
    fraction: float  # [0, 1] of the check's points
    message: str


@dataclasses.dataclass(frozen=True)
class Check:
    name: str
    points: float
    function: Callable[[Context], Outcome]
    decides: tuple[str, ...] = ()  # parts (manifest ``Part``) that stand in for later criteria when this fails
    part: str | None = None  # the share of its criterion it is reported in (grader.rubric.PARTS), None: its own cell


def check(name: str, points: float, registry: list, decides: tuple[str, ...] = (), part: str | None = None):
    """Register ``function(ctx) -> Outcome`` as a check worth ``points`` in ``registry``.

    ``decides``: the parts of the student's code (``compute_jacobian``, ``ForceController``)
    that this check tests for the later criteria that need them: when it fails, those
    criteria are graded with the part's stand-in (see :mod:`forcelab.manifest`).
    """

    def register(function):
        registry.append(Check(name, points, function, decides, part))
        return function

    return register


@dataclasses.dataclass
class Run:
    """A closed-loop run, as the grader replayed and measured it."""

    experiment: experiments.Experiment
    figures: dict[str, float]
    trace: sim.Trace
    returned: object  # what the student's function returned (sanitized data), or None
    error: str | None  # the student's exception during the run, if any
    diverged: bool  # the student's process's state did not match the replay
    fault: str | None  # the run was stopped (a NaN or inf torque command)

    @property
    def incomplete(self) -> str:
        """Why the run is shorter than the experiment plans (a run cut short is not measured), or ''."""
        planned = self.experiment.planned_steps
        if planned is None or len(self.trace) >= planned:
            return ""
        return f"the run stopped after {len(self.trace)} of its {planned} steps"

    def failure(self) -> str:
        """Why this run cannot be scored (stopped by the safety rule, raised, cut short), or ''."""
        if self.fault or self.error or self.incomplete:
            return self.problem()
        return ""

    def problem(self) -> str:
        """A sentence on what went wrong in the student's process, or ''."""
        parts = []
        if self.fault:
            parts.append(
                f"the run was stopped: {self.fault} (a torque that is not a number cannot be applied: "
                "a real arm's controller stops there)"
            )
        if self.error:
            parts.append(f"your code raised during the run: {last_line(self.error)}")
        if self.incomplete and not (self.fault or self.error):
            parts.append(self.incomplete)
        if self.diverged:
            parts.append(
                "your code changed the simulation state outside mj_step; the grader measured the replay of "
                "the torques you applied"
            )
        return "; ".join(parts)


def last_line(text: str) -> str:
    lines = [line for line in str(text).strip().splitlines() if line.strip()]
    return lines[-1].strip() if lines else str(text)


class _SilentMujocoWarnings:
    """MuJoCo prints warnings (e.g. NaN ctrl) on stderr; during a replay they are counted instead."""

    def __enter__(self):
        self.count = 0

        def handler(message):
            self.count += 1

        mujoco.set_mju_user_warning(handler)
        return self

    def __exit__(self, *exc):
        mujoco.set_mju_user_warning(None)


class Context:
    """What a check sees: the student's process (through the sandbox) and the grader's measurements."""

    def __init__(self, sandbox: Sandbox, criterion: str):
        self.sandbox = sandbox
        self.criterion = criterion
        self._runs: dict[str, Run] = {}
        self.kept: dict[str, Run] = {}  # runs the feedback plots
        self.ignored_arguments: dict[str, set[str]] = {}  # a stand-in's method -> extra arguments it ignored

    # -- what the student defined ---------------------------------------------
    def defined(self, name: str) -> bool:
        self._ensure_started()
        return any(name in module.get("names", []) for module in self.sandbox.load_report.values())

    def require(self, *names: str) -> None:
        """Raise StudentError unless every name is defined by the student's modules."""
        self._ensure_started()
        missing = [name for name in names if not self.defined(name) and not self._substituted(name)]
        if missing:
            errors = [
                f"{module}.py: {error}"
                for module, report in self.sandbox.load_report.items()
                for error in (report.get("errors", []) if isinstance(report, dict) else [])
            ]
            detail = f" (loading your code: {last_line(errors[0])})" if errors else ""
            raise StudentError(f"{', '.join(missing)} is not defined in your code{detail}")

    def _substituted(self, name: str) -> bool:
        return name in self.sandbox.substitutes

    def _ensure_started(self) -> None:
        self.sandbox.ensure_started()

    # -- requests ---------------------------------------------------------------
    def query(self, message: dict, timeout: float = 30.0) -> list[dict]:
        """The per-item results of a query: each ``{"value": float array}`` or ``{"error": text}``.

        Whatever the student's process sent is checked here: anything else is
        the student's process misbehaving, and fails the check with a message.
        """
        answer = self.sandbox.request(message, timeout)
        if "error" in answer:
            raise StudentError(last_line(answer["error"]))
        if "missing" in answer:
            raise StudentError(f"{answer['missing']} is not defined in your code")
        items = answer.get("results")
        expected = len(message.get("items") or message.get("axes") or [])
        if not isinstance(items, list) or len(items) != expected:
            raise StudentError("your code's process sent back an unreadable answer")
        results = []
        for item in items:
            if isinstance(item, dict) and isinstance(item.get("error"), str):
                results.append({"error": item["error"][:2000]})
                continue
            try:
                value = np.asarray(item["value"], dtype=float)
            except (TypeError, KeyError, ValueError):
                raise StudentError("your code's process sent back an unreadable answer") from None
            results.append({"value": value, "recomputed": item.get("recomputed") is True})
        return results

    def call(self, function: str, items: list[dict], variant: dict | None = None, shape=None) -> list[dict]:
        """``function(model, data, *item["args"])`` of the student's code at each item's state (``qpos``, default
        home), in the scene ``variant``: results as :meth:`query`'s. For a check module that needs no operation of
        its own in the student's process (``op_call`` in :mod:`forcelab.runtime.harness`)."""
        message = {"op": "call", "function": function, "items": items, "variant": variant}
        if shape is not None:
            message["shape"] = list(shape)
        return self.query(message)

    def run(self, experiment: experiments.Experiment, keep: str | None = None) -> Run:
        """Run ``experiment`` with the student's code, replay it here, and measure it (cached per experiment)."""
        spec = experiment.spec()
        key = json.dumps(spec, sort_keys=True, default=str)
        if key not in self._runs:
            self._runs[key] = self._run(experiment, spec)
        run = self._runs[key]
        if keep:
            self.kept[keep] = run
        return run

    def _run(self, experiment, spec) -> Run:
        limits = self.sandbox.limits
        per_step = limits.seconds_per_step * getattr(experiment, "step_cost", 1.0)  # heavier steps get more time
        if "ForceController" in self.sandbox.substitutes:
            per_step *= 4  # a round trip to the grader's reference ForceController at every step
        timeout = limits.seconds_per_request + per_step * experiment.max_steps
        answer = self.sandbox.request({"op": "experiment", "spec": spec, "max_steps": experiment.max_steps}, timeout)
        if "ctrl" not in answer:
            raise StudentError(last_line(answer.get("error", "the run returned nothing")))
        model, data = sim.start(experiment.episode)
        try:
            ctrl = np.asarray(answer["ctrl"], dtype=float)
            np.asarray(answer.get("final_qpos", np.zeros(0)), dtype=float)
        except (TypeError, ValueError):
            raise StudentError("your code's process sent back an unreadable answer") from None
        if ctrl.ndim != 2 or ctrl.shape[1] != model.nu or len(ctrl) > experiment.max_steps + 1:
            raise StudentError("the run's torques could not be read back")
        if answer.get("error") is not None and not isinstance(answer["error"], str):
            answer["error"] = "an unreadable error"
        ignored = answer.get("ignored_arguments")
        if isinstance(ignored, dict) and "ForceController" in self.sandbox.substitutes:
            for method, names in list(ignored.items())[:8]:
                if isinstance(names, list):
                    self.ignored_arguments.setdefault(str(method)[:40], set()).update(str(n)[:40] for n in names[:8])
        with _SilentMujocoWarnings():
            replayed = sim.replay(experiment.episode, ctrl)
        student_qpos = np.asarray(answer.get("final_qpos", np.zeros(0)), dtype=float)
        final_qpos = replayed.final_qpos
        diverged = student_qpos.shape != final_qpos.shape or not np.array_equal(student_qpos, final_qpos)
        if len(replayed.trace) < 2:
            why = replayed.fault or last_line(answer.get("error") or "") or "no mujoco.mj_step(model, data) was called"
            raise StudentError(f"your code did not run the simulation ({why})")
        if getattr(experiment, "measures_returned", False):  # figures about what the student's code reported
            figures = experiment.measure(replayed.trace, model, data, answer.get("returned"))
        else:
            figures = experiment.measure(replayed.trace, model, data)
        return Run(
            experiment,
            figures,
            replayed.trace,
            answer.get("returned"),
            answer.get("error"),
            bool(diverged and not replayed.fault),
            replayed.fault,
        )


def run_criterion(
    name: str, max_points: float, checks: list[Check], sandbox: Sandbox, notes: list[str] | None = None
) -> tuple[CriterionResult, set[str]]:
    """Run every check of one criterion; returns the result and the names of checks that failed."""
    result = CriterionResult(name, max_points, notes=list(notes or []))
    failed: set[str] = set()
    started = time.perf_counter()
    context = Context(sandbox, name)
    for spec in checks:
        budget = sandbox.limits.criterion_budget
        if time.perf_counter() - started > budget:
            failed.add(spec.name)
            result.checks.append(
                CheckResult(
                    spec.name,
                    0.0,
                    spec.points,
                    f"not run: this criterion's time budget "
                    f"({budget:g} s) was used up by the checks before it "
                    "(your code is very slow or hangs)",
                    spec.part,
                )
            )
            continue
        try:
            outcome = spec.function(context)
            fraction = min(1.0, max(0.0, float(outcome.fraction))) if math.isfinite(outcome.fraction) else 0.0
            message = outcome.message
        except StudentError as error:
            fraction, message = 0.0, str(error)
        except WorkerTimeout as error:
            fraction = 0.0
            message = f"timed out: your code did not finish in time ({error}); an infinite loop, or very slow code?"
        except WorkerCrashed as error:
            fraction, message = 0.0, f"your code crashed the Python process that ran it ({error})"
        except Exception as error:  # noqa: BLE001 - a grader bug costs this check only, and says so loudly
            fraction = 0.0
            message = f"{INTERNAL_ERROR}: {type(error).__name__}: {error} (tell your instructor)"
        score = round(spec.points * fraction, 3)
        if score < spec.points - 1e-9:
            failed.add(spec.name)
        result.checks.append(CheckResult(spec.name, score, spec.points, message, spec.part))
    result.seconds = time.perf_counter() - started
    result.runs = context.kept
    for method, names in sorted(context.ignored_arguments.items()):
        result.notes.append(
            f"Your code called the stand-in ForceController's {method} with {', '.join(sorted(names))}, which "
            f"the lab's {method} does not take: the stand-in accepted and ignored "
            f"{'it' if len(names) == 1 else 'them'} (your own ForceController may use "
            f"{'it' if len(names) == 1 else 'them'})."
        )
    _not_written(result)
    return result, failed


NOT_WRITTEN = "not written yet"


def _not_written(result: CriterionResult) -> None:
    """A stub (NotImplementedError) reads as code not written yet, said in full once per criterion."""
    said = False
    for check in result.checks:
        if "NotImplementedError" not in check.message or check.score > 0:
            continue
        if said:
            check.message = NOT_WRITTEN
        else:
            check.message = f"{NOT_WRITTEN}: {_stub_detail(check.message)}"
            said = True


def _stub_detail(message: str) -> str:
    """The first sentence of a message about a stub, without the details of what could not be measured."""
    for part in message.split("; "):
        if "NotImplementedError" in part:
            return part.strip() + " (the stub: replace it with your code)"
    return message


def not_written(result: CriterionResult) -> bool:
    """Every check of ``result`` failed because the code is a stub (nothing of this criterion is written)."""
    return bool(result.checks) and all(check.message.startswith(NOT_WRITTEN) for check in result.checks)


def not_submitted(result: CriterionResult) -> bool:
    """Every check of ``result`` failed because its code is not there at all (a stub, or not defined)."""
    return bool(result.checks) and all(
        check.score == 0 and (check.message.startswith(NOT_WRITTEN) or "is not defined in your code" in check.message)
        for check in result.checks
    )


PRESSED_FRACTION = 0.5  # [-] a run pressed when its steady force is at least this share of the force it asks for
PRESSED_DRIFT = 0.05  # [m] ... and its tip stayed this close to where it was sent (a fallen arm lies far away)


def torque_limit_outcome(run: Run, what: str, not_pressing: str = "") -> Outcome:
    """The torque-limit check of one run whose commands the student's own code wrote (a run function's loop).

    A command outside an actuator's ``ctrlrange`` is applied saturated (the motor
    cannot give more), so it costs this check only: full marks if no command left
    the range, none otherwise, with the joint, time and amount in the message.
    Credit needs commands that did the run's task: ``not_pressing`` (the calling
    check's physical gate, '' when the run pressed on the table as asked) says why
    they did not, and then the run scores 0 however small its torques were: zero
    torques, or no controller at all, stay within every limit and show nothing.
    """
    problem = f" ({run.problem()})" if run.problem() else ""
    if not_pressing:
        return Outcome(0.0, f"in {what} {not_pressing}, so its torques say nothing{problem}")
    model, _ = sim.start(run.experiment.episode)
    violation = sim.torque_limit_violation(model, run.trace)
    limits = ", ".join(f"{hi:g}" for hi in model.actuator_ctrlrange[:, 1])
    if violation.excess <= 0.0:
        return Outcome(1.0, f"in {what} every torque command stayed within the actuators' ctrlrange{problem}")
    return Outcome(
        0.0,
        f"in {what} {violation.describe()}: clip each joint to its own range (model.actuator_ctrlrange, "
        f"±[{limits}] N·m), not one number for every joint{problem}",
    )


POSITION_TOLERANCE = 2e-3  # [m] a recorded position may be one step early or late (a step moves < 1 mm)


def history_problem(run: Run, function: str, keys) -> str:
    """Why the history dict ``function`` returned in ``run`` is not one row per step of ``keys``; '' if it is."""
    returned = run.returned
    if not isinstance(returned, dict) or "dict" not in returned:
        return f"{function} did not return a dict"
    history = returned["dict"]
    missing = [key for key in keys if "array" not in history.get(key, {})]
    if missing:
        return f"the history {function} returned lacks {', '.join(missing)}"
    wrong = [key for key in keys if len(history[key]["array"]) != len(run.trace)]
    if wrong:
        return f"the history's {', '.join(wrong)} should have one row per step ({len(run.trace)})"
    # the recorded tip positions must be the tip's (the grader's replay of the run), to a step's motion
    tip = run.trace.tip_pos
    recorded = {
        "x": (tip if np.ndim(history["x"]["array"]) == 2 else tip[:, 0]) if "x" in keys else None,
        "y": tip[:, 1] if "y" in keys else None,
        "z": tip[:, 2] if "z" in keys else None,
    }
    for key, truth in recorded.items():
        if truth is None:
            continue
        values = np.asarray(history[key]["array"], dtype=float)
        if values.shape != truth.shape or not np.all(np.abs(values - truth) <= POSITION_TOLERANCE):
            return f"the history's {key} is not the tip's position (end_effector origin) at each step"
    return ""


def fmt(value: float, unit: str = "", digits: int = 3) -> str:
    """A number for a student to read: 3 significant digits and its unit."""
    if value is None or not math.isfinite(value):
        return "not measurable" if value is None or math.isnan(value) else ("∞" if value > 0 else "-∞")
    if value == 0 or 1e-3 <= abs(value) < 1e5:
        decimals = max(0, digits - 1 - int(math.floor(math.log10(abs(value))))) if value else 0
        text = f"{round(value, decimals):.{decimals}f}"
    else:
        text = f"{value:.{digits}g}"
    return f"{text} {unit}".strip()


def within(measured: float, expected: float, relative: float) -> bool:
    return math.isfinite(measured) and abs(measured - expected) <= relative * abs(expected)
