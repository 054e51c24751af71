"""The student side of grading: the process that runs a submission's code.

The grader (``grader.sandbox``) starts ``python -m forcelab.runtime.harness REQ_FD RESP_FD
WORKDIR`` in a fresh, resource-limited process, sends the student's code and
then one request per check. This process never computes a score: it runs the
student's functions and returns what they returned (arrays), and for
closed-loop checks the torques the controller applied at every step. The
grader replays those torques in its own simulation and measures the physics
there, so nothing done here - replacing ``numpy``, ``mujoco`` or this very
module, editing the state - can change what the grader measures.

Where a criterion needs a part that failed its own checks (force control
needs a Jacobian; surface following needs a ForceController), the grader asks
for a *remote* substitute: a stand-in whose calls are answered by the
grader's reference in the grader's process, so no reference code is ever
loaded here.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import traceback
import types

import mujoco
import numpy as np

from forcelab import experiments, manifest, scene, sim
from forcelab.runtime import confine, wire

MODULE_ORDER = manifest.all_module_names()  # every student module of every assignment, in dependency order
MAX_RETURNED_VALUES = 2_000_000  # floats a returned history may hold before it is dropped
CELL_TIME_LIMIT = 10.0  # [s] a cell of top-level code that runs longer is interrupted and skipped


class CellTimeout(BaseException):
    """Raised inside a student's top-level cell that runs too long (best effort: the grader also kills)."""


def _alarm(signum, frame):
    raise CellTimeout(f"this cell's top-level code ran for more than {CELL_TIME_LIMIT:g} s")


class Channel:
    """How the harness talks to the grader: replies to requests, and calls back for remote substitutes."""

    def __init__(self, request_fd: int, response_fd: int):
        self.request_fd, self.response_fd = request_fd, response_fd

    def receive(self):
        return wire.recv(self.request_fd)

    def reply(self, message) -> None:
        wire.send(self.response_fd, message)

    def call_grader(self, message, on_callback=None):
        """Ask the grader's reference; while it answers, it may call back (``op: callback``) into ``on_callback``."""
        wire.send(self.response_fd, {"op": "ref_call", **message})
        answer = wire.recv(self.request_fd)
        while isinstance(answer, dict) and answer.get("op") == "callback":
            reply = on_callback(answer) if on_callback is not None else {"error": "nothing here to call back"}
            wire.send(self.response_fd, {"op": "callback_result", **reply})
            answer = wire.recv(self.request_fd)
        if not isinstance(answer, dict):
            raise RuntimeError("the grader's reference substitute sent an unreadable answer")
        if "error" in answer:
            raise RuntimeError(f"grader's reference substitute failed: {answer['error']}")
        return answer["result"]


# What the confinement refuses, recognised by the calls in the traceback of a PermissionError (EPERM/EACCES)
REFUSED_OPERATIONS = (
    (("socket", "connect", "create_connection", "bind", "getaddrinfo"), "opening a network socket"),
    (
        ("fork", "_fork_exec", "fork_exec", "_execute_child", "posix_spawn", "spawn", "system", "exec", "Popen"),
        "starting another process (fork, exec, subprocess, multiprocessing)",
    ),
    (("kill", "killpg", "ptrace"), "signalling another process"),
)


def refused_operation(error: BaseException, student_dir: str = "") -> str:
    """What the sandbox refused when ``error`` is its PermissionError ('' otherwise).

    Only the calls from the student's first frame on are read (not the harness's own).
    """
    if not isinstance(error, PermissionError):
        return ""
    frames = traceback.extract_tb(error.__traceback__)
    first = next((i for i, frame in enumerate(frames) if frame.filename.startswith(student_dir)), 0)
    calls = " ".join(f"{frame.name} {frame.line or ''}" for frame in frames[first:])
    for names, what in REFUSED_OPERATIONS:
        if any(name in calls for name in names):
            return what
    if getattr(error, "filename", None):
        return (
            f"opening {os.path.basename(str(error.filename))} (graded code may read only Python, the lab's "
            "library and scene, and write only its scratch folder)"
        )
    return ""


def student_traceback(error: BaseException, student_dir: str) -> str:
    """The exception and the frames of the student's own files (paths made relative).

    A refusal of the grader's confinement (fork, exec, a socket, a file outside
    the scratch folder) says what was refused, not only "Operation not permitted".
    """
    frames = [f for f in traceback.extract_tb(error.__traceback__) if f.filename.startswith(student_dir)]
    lines = []
    for frame in frames[-6:]:
        name = os.path.relpath(frame.filename, student_dir)
        lines.append(f'  File "{name}", line {frame.lineno}, in {frame.name}\n    {frame.line or ""}'.rstrip())
    last = "".join(traceback.format_exception_only(type(error), error)).strip()
    refused = refused_operation(error, student_dir)
    if refused:
        last += f" - refused by the grader's sandbox: {refused} is not allowed in graded code"
    return ("\n".join(lines) + "\n" if lines else "") + last[:2000]


def as_float_array(value, what: str, shape: tuple | None = None) -> np.ndarray:
    """``value`` as a float64 array (raises TypeError/ValueError with a readable reason)."""
    if isinstance(value, (str, bytes, dict)):
        raise TypeError(f"{what} is a {type(value).__name__}, not an array of numbers")
    try:
        array = np.array(value, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as error:
        raise TypeError(f"{what} is not an array of numbers ({type(value).__name__})") from error
    if shape is not None and array.shape != tuple(shape):
        raise ValueError(f"{what} has shape {array.shape}, expected {tuple(shape)}")
    return array


class Harness:
    def __init__(self, workdir: str, channel: Channel | None):
        self.workdir = os.path.abspath(workdir)
        self.student_dir = os.path.join(self.workdir, "student")
        os.makedirs(self.student_dir, exist_ok=True)
        self.channel = channel
        self.namespace: dict = {}
        self.load_report: dict = {}
        self.substitutes: dict[str, dict] = {}
        self.ignored_arguments: dict[str, set[str]] = {}  # stand-in method -> extra arguments it was given
        self._models: dict[str, mujoco.MjModel] = {}
        self.variant: dict | None = None
        self.recorder: sim.Recorder | None = None
        self.confinement: dict | None = None  # what forcelab.runtime.confine applied (None: not confined, in-process)

    # -- loading -----------------------------------------------------------------
    def op_load(self, message):
        """Load the student's modules cell by cell; a cell that fails is reported and skipped."""
        self.substitutes = dict(message.get("substitutes") or {})
        sys.path.insert(0, self.student_dir)
        report = {}
        requested = message.get("modules") or {}
        # a module whose part the grader answers remotely is not the student's: its cells are not run
        remote_modules = {
            module for spec in self.substitutes.values() if spec.get("remote") for module in spec.get("install_in", ())
        }
        for name in MODULE_ORDER:
            if name not in requested and name not in remote_modules:
                continue  # not part of this criterion (or not submitted): importing it fails, as it should
            cells = [] if name in remote_modules else requested.get(name)
            module = types.ModuleType(name)
            path = os.path.join(self.student_dir, f"{name}.py")
            module.__file__ = path
            sys.modules[name] = module
            errors = []
            with open(path, "w", encoding="utf-8") as handle:
                handle.write("\n\n".join(cells))
            line = 1
            previous = signal.signal(signal.SIGALRM, _alarm)
            for index, source in enumerate(cells):
                try:
                    code = compile("\n" * (line - 1) + source, path, "exec")
                    signal.setitimer(signal.ITIMER_REAL, CELL_TIME_LIMIT)
                    try:
                        exec(code, module.__dict__)  # noqa: S102 - running the student's code is the point
                    finally:
                        signal.setitimer(signal.ITIMER_REAL, 0)
                except BaseException as error:  # noqa: BLE001 - SystemExit in a cell must not end the harness
                    errors.append(f"cell {index + 1}: {student_traceback(error, self.student_dir)}")
                line += source.count("\n") + 2
            signal.signal(signal.SIGALRM, previous)
            self._install_substitutes(name, module)
            report[name] = {
                "errors": errors,
                "names": sorted(k for k in vars(module) if not k.startswith("_")),
                "uses": _borrowed(name, module),
            }
            self.namespace.update({k: v for k, v in vars(module).items() if not k.startswith("__")})
        self._install_substitutes_in_namespace()
        self.load_report = report
        return {"modules": report, "confinement": self.confinement}

    def _stand_in(self, name: str):
        """The stand-in for a failed part: public code the grader sent, or a proxy the grader's reference answers."""
        spec = self.substitutes[name]
        if spec.get("remote"):
            return REMOTE_STAND_INS[name](self)
        namespace: dict = {}
        exec(compile(spec["code"], f"<grader substitute {name}>", "exec"), namespace)  # noqa: S102
        return namespace[name]

    def _install_substitutes(self, module_name: str, module: types.ModuleType) -> None:
        """Replace a failed part in the modules that define or import it, before later modules import it."""
        for name, spec in self.substitutes.items():
            if module_name in spec.get("install_in", ()):
                setattr(module, name, self._stand_in(name))

    def _install_substitutes_in_namespace(self) -> None:
        for name in self.substitutes:
            self.namespace[name] = self._stand_in(name)

    def lab(self) -> experiments.Lab:
        return experiments.Lab.from_namespace(self.namespace)

    # -- scenes ------------------------------------------------------------------
    def model(self, variant: dict | None) -> mujoco.MjModel:
        key = json.dumps(variant or {}, sort_keys=True)
        if key not in self._models:
            self._models[key] = scene.load_model(variant)
        self.variant = variant
        return self._models[key]

    def _state(self, model, qpos, qvel=None) -> mujoco.MjData:
        data = mujoco.MjData(model)
        scene.reset_home(model, data)
        data.qpos[:] = qpos
        data.qvel[:] = 0.0 if qvel is None else qvel
        mujoco.mj_forward(model, data)
        lo, hi = model.actuator_ctrlrange.T
        data.ctrl[:] = np.clip(data.qfrc_bias, lo, hi)
        mujoco.mj_forward(model, data)
        return data

    # -- queries -----------------------------------------------------------------
    def _call(self, function, what, shape):
        try:
            return {"value": as_float_array(function(), what, shape)}
        except BaseException as error:  # noqa: BLE001
            return {"error": student_traceback(error, self.student_dir)}

    def op_jacobian(self, message):
        model = self.model(message.get("variant"))
        compute_jacobian = self.namespace.get("compute_jacobian")
        if compute_jacobian is None:
            return {"missing": "compute_jacobian"}
        results = []
        for item in message["items"]:
            data = self._state(model, item["qpos"])
            body_id = model.body(item["body"]).id
            results.append(
                self._call(lambda d=data, b=body_id: compute_jacobian(model, d, b), "compute_jacobian(...)", None)
            )
        return {"results": results}

    def op_call(self, message):
        """The student's function ``message["function"](model, data, *item["args"])`` at each item's state.

        A generic query, for a check module that needs no operation of its own: each item gives ``qpos``
        (default: the home keyframe) and ``args``; a result must be a float array of ``message["shape"]``
        (when given).
        """
        model = self.model(message.get("variant"))
        name = message["function"]
        function = self.namespace.get(name)
        if function is None:
            return {"missing": name}
        shape = tuple(message["shape"]) if message.get("shape") is not None else None
        results = []
        for item in message["items"]:
            data = self._state(model, item.get("qpos", model.key(scene.HOME_KEY).qpos))
            args = list(item.get("args", []))
            results.append(self._call(lambda d=data, a=args: function(model, d, *a), f"{name}(...)", shape))
        return {"results": results}

    def op_impedance_query(self, message):
        """Call one ImpedanceController method at given states."""
        model = self.model(message.get("variant"))
        controller_class = self.namespace.get("ImpedanceController")
        if controller_class is None:
            return {"missing": "ImpedanceController"}
        ee = model.body(scene.EE_BODY).id
        results = []
        for item in message["items"]:
            data = self._state(model, item["qpos"], item.get("qvel"))

            def call(item=item, data=data):
                controller = controller_class(model, data, ee)
                if item.get("gains") is not None:
                    controller.set_impedance(*item["gains"])
                method = getattr(controller, item["method"])
                return method(*item.get("args", []))

            shape = (model.nu,) if item["method"] == "compute_torques" else (6,)
            results.append(self._call(call, f"{item['method']}(...)", shape))
        return {"results": results}

    def op_sensor_query(self, message):
        """get_measured_force at states the grader gives: ``qpos`` (and ``qvel``), then ``ctrl`` and ``xfrc_applied``
        (nbody, 6) or raw ``sensordata`` written after mj_forward; ``recomputed`` says whether the call rewrote the
        sensors. With ``"function": "sensor_wrench_world"`` the student's conversion is called directly instead."""
        model = self.model(message.get("variant"))
        direct = message.get("function") == "sensor_wrench_world"
        name = "sensor_wrench_world" if direct else "ForceController"
        controller_class = self.namespace.get(name)
        if controller_class is None:
            return {"missing": name}
        ids = scene.ids(model)
        results = []
        for item in message["items"]:
            data = self._state(model, item["qpos"], item.get("qvel"))
            if "ctrl" in item:
                data.ctrl[:] = np.asarray(item["ctrl"], dtype=float)
                data.xfrc_applied[:] = np.asarray(item["xfrc_applied"], dtype=float)
                mujoco.mj_forward(model, data)
            if "sensordata" in item:
                data.sensordata[:] = np.asarray(item["sensordata"], dtype=float)
            shown = data.sensordata.copy()

            def call(data=data):
                if direct:
                    return controller_class(model, data, ids["force_sensor"], ids["ee_body"])
                controller = controller_class(model, data, ids["ee_body"], ids["force_sensor"])
                return controller.get_measured_force()

            result = self._call(call, f"{'sensor_wrench_world' if direct else 'get_measured_force'}()", (6,))
            result["recomputed"] = not np.array_equal(data.sensordata, shown)
            results.append(result)
        return {"results": results}

    def op_force_axis(self, message):
        """Construct a ForceController, call set_force_axis for each axis, report S_f, S_p and the integral."""
        model = self.model(message.get("variant"))
        controller_class = self.namespace.get("ForceController")
        if controller_class is None:
            return {"missing": "ForceController"}
        ids = scene.ids(model)
        data = self._state(model, model.key(scene.HOME_KEY).qpos)
        results = []
        try:
            controller = controller_class(model, data, ids["ee_body"], ids["force_sensor"])
        except BaseException as error:  # noqa: BLE001
            return {"error": student_traceback(error, self.student_dir)}
        for axis in message["axes"]:

            def call(axis=axis):
                controller.force_integral = np.full(6, 0.5)
                controller.set_force_axis(axis)
                return np.concatenate(
                    [
                        as_float_array(controller.S_f, "S_f", (6, 6)).ravel(),
                        as_float_array(controller.S_p, "S_p", (6, 6)).ravel(),
                        as_float_array(controller.force_integral, "force_integral", (6,)),
                    ]
                )

            results.append(self._call(call, f"set_force_axis({axis!r})", (78,)))
        return {"results": results}

    # -- closed-loop runs --------------------------------------------------------
    def op_experiment(self, message):
        experiment = experiments.make(message["spec"])
        episode = experiment.episode
        self.variant = episode.variant.as_dict()
        model, data = sim.start(episode)
        self.recorder = recorder = sim.Recorder(model, data, truth=False)  # the grader measures its replay
        error = None
        returned = None
        try:
            lab = (
                experiment.lab_class.from_namespace(self.namespace) if hasattr(experiment, "lab_class") else self.lab()
            )
            with sim.recording(model, data, recorder, experiment.max_steps):
                returned = experiment.drive(lab, model, data)
        except sim.TorqueLimitFault:
            pass  # the grader finds the fault in its own replay of the commands
        except BaseException as caught:  # noqa: BLE001 - includes SystemExit and KeyboardInterrupt from student code
            error = student_traceback(caught, self.student_dir)
        finally:
            self.recorder = None
        ctrl = np.array(recorder.requested).reshape(-1, model.nu)
        ignored = {method: sorted(names) for method, names in self.ignored_arguments.items()}
        return {
            "ctrl": ctrl,
            "final_qpos": np.array(data.qpos),
            "error": error,
            "returned": sanitize(returned),
            "ignored_arguments": ignored,
        }


def sanitize(value, depth: int = 0):
    """What a student's function returned, as data the wire can carry (dicts of arrays), or a description."""
    if value is None:
        return None
    if isinstance(value, dict) and depth == 0:
        out = {}
        for key, item in list(value.items())[:32]:
            out[str(key)[:64]] = sanitize(item, depth + 1)
        return {"dict": out}
    try:
        array = np.array(value, dtype=np.float64)
        if array.size > MAX_RETURNED_VALUES:
            return {"type": f"array of {array.size} values (too large)"}
        return {"array": array}
    except (TypeError, ValueError):
        return {"type": type(value).__name__}
    except BaseException:  # noqa: BLE001 - an object whose __array__ raises anything at all
        return {"type": "unconvertible"}


def _borrowed(name: str, module: types.ModuleType) -> dict[str, str]:
    """{name: module} of the functions and classes ``module`` takes from the student's other modules.

    Imported by name (``from impedance_controller import pose_error``) or inherited
    (a class whose base is defined there): the helpers a bug can travel in.
    """
    borrowed = {}
    for key, value in list(vars(module).items()):
        if key.startswith("__"):
            continue
        origin = getattr(value, "__module__", None) if callable(value) else None
        if origin in MODULE_ORDER and origin != name:
            borrowed[key] = origin
        if isinstance(value, type) and origin == name:
            for base in value.__mro__[1:]:
                if getattr(base, "__module__", None) in MODULE_ORDER and base.__module__ != name:
                    borrowed[base.__name__] = base.__module__
    return dict(sorted(borrowed.items()))


# The helper methods of the release's ForceController skeleton (notebook 04), besides its API: a subclass may
# call them, as self.<helper>(...) or super().<helper>(...) (tests/test_stand_in_subclass.py checks the list).
FORCE_CONTROLLER_HELPERS = ("_orientation_error", "_guarded_approach")


class _StandInLink:
    """The bookkeeping of one stand-in ForceController: which of its attributes are the reference's, as last
    synced with the grader, which methods the reference has, and the torque commands already sent."""

    def __init__(self):
        self.names: tuple[str, ...] = ()  # the reference's attributes, kept in step with the grader's
        self.seen = wire.SeenValues()  # their values as the grader last had them
        self.methods: tuple[str, ...] = ()  # the reference ForceController's methods
        self._overrides: dict[type, list[str]] = {}  # class -> the reference's methods it defines itself
        self.sent = 0  # recorded steps already sent to the grader's mirror
        self.ahead = None  # (step, torques, the reading one step ahead) from the last compute_torques

    def outgoing(self, instance) -> dict:
        """The reference's attributes this process changed since the grader last had them."""
        return self.seen.changed({name: instance.__dict__[name] for name in self.names if name in instance.__dict__})

    def incoming(self, instance, state, adopt: bool = False) -> None:
        """Take the grader's changes (``adopt``: the reference's whole state, after ``__init__``)."""
        if not isinstance(state, dict):
            return
        if adopt:
            self.names = tuple(str(name) for name in state)
        for name, value in state.items():
            if name in self.names:
                instance.__dict__[name] = value
                self.seen.note(name, value)

    def overrides(self, cls) -> list[str]:
        """The reference's methods that ``cls`` (a subclass of the stand-in) defines itself (found once a class)."""
        if not self.methods:  # before __init__'s answer: nothing is known to override yet (and nothing cached)
            return []
        if cls not in self._overrides:
            own = []
            for name in self.methods:
                for klass in cls.__mro__:
                    if name in vars(klass):
                        if "_is_force_controller_stand_in" not in vars(klass):
                            own.append(name)
                        break
            self._overrides[cls] = own
        return self._overrides[cls]


def make_remote_force_controller(harness: Harness):
    """A ForceController whose methods the grader's reference answers, on the grader's mirror of the episode.

    Its attributes live in this process, as on any object: the reference's (the skeleton's gains, selection
    matrices, integral and approach state) are copied here by ``__init__`` and kept in step with the
    reference's, both ways, at every call (only what changed travels). A subclass (notebooks 09 and 10
    subclass the student's ForceController) keeps its own attributes here, and a method of the reference
    that it overrides is the one the reference calls too: the grader calls back into this process for it.
    """

    class RemoteForceController:
        _is_force_controller_stand_in = True

        def __init__(self, model, data, ee_body_id, sensor_id):
            self.model = model
            self.data = data
            self.ee_body_id = ee_body_id
            self.sensor_id = sensor_id
            self.__link = _StandInLink()
            self.__ask("__init__")

        def __ask(self, method, *args):
            link = self.__link
            recorder = harness.recorder
            steps = recorder.steps if recorder is not None else 0
            stepped = recorder.requested[link.sent : steps] if recorder is not None else []
            pending = np.array(stepped).reshape(-1, self.model.nu)
            link.sent = steps
            message = {
                "target": "ForceController",
                "method": method,
                "args": list(args),
                "pending_ctrl": pending,
                "state": link.outgoing(self),
                "overrides": link.overrides(type(self)),
            }
            answer = harness.channel.call_grader(message, on_callback=self.__answer_call_back)
            if not isinstance(answer, dict):
                raise RuntimeError("the grader's reference substitute sent an unreadable answer")
            if method == "__init__":
                link.methods = tuple(str(name) for name in answer.get("methods") or ())
            link.incoming(self, answer.get("state"), adopt=method == "__init__")
            return answer.get("value")

        def __answer_call_back(self, message) -> dict:
            """The grader's reference calls a method this object's class overrides: run it here."""
            link = self.__link
            name = str(message.get("method"))
            try:
                link.incoming(self, message.get("state"))
                value = getattr(self, name)(*(message.get("args") or []))
                if value is not None:
                    value = as_float_array(value, f"{type(self).__name__}.{name}()")
                return {"result": value, "state": link.outgoing(self)}
            except BaseException as error:  # noqa: BLE001 - the student's override: reported, never fatal here
                return {"error": f"your {type(self).__name__}.{name}: {student_traceback(error, harness.student_dir)}"}

        def compute_torques(self, x_des, quat_des, F_des, dt=0.002, *extra_args, **extra_kwargs):
            """The lab's signature; anything the student's code adds is accepted, ignored and named in a note."""
            args = [np.asarray(x_des, float), np.asarray(quat_des, float), np.asarray(F_des, float), float(dt)]
            self.__note_extras("compute_torques", extra_args, extra_kwargs)
            answer = self.__ask("compute_torques", *args)
            # The grader also sends the reading one step ahead, assuming ctrl = these torques:
            # it saves a round trip for the usual `ctrl = tau; mj_step; get_measured_force()`.
            tau = np.array(answer["tau"], dtype=float)
            after = answer.get("force_after")
            self.__link.ahead = None if after is None else (self.__link.sent + 1, tau, np.array(after, dtype=float))
            return tau

        def __note_extras(self, method, extra_args, extra_kwargs):
            names = [f"{len(extra_args)} extra positional argument(s)"] if extra_args else []
            names += sorted(str(key) for key in extra_kwargs)
            if names:
                seen = harness.ignored_arguments.setdefault(method, set())
                seen.update(names)

        def get_measured_force(self, *extra_args, **extra_kwargs):
            self.__note_extras("get_measured_force", extra_args, extra_kwargs)
            link = self.__link
            ahead = link.ahead
            steps = harness.recorder.steps if harness.recorder is not None else 0
            last = harness.recorder.requested[steps - 1] if steps else None
            if ahead is not None and steps == ahead[0] == link.sent + 1 and np.array_equal(last, ahead[1]):
                return ahead[2].copy()  # that step stays pending: the grader's mirror already took it
            return np.array(self.__ask("get_measured_force"), dtype=float)

        def set_force_axis(self, axis="z", *extra_args, **extra_kwargs):
            self.__note_extras("set_force_axis", extra_args, extra_kwargs)
            self.__ask("set_force_axis", str(axis))

        def __getattr__(self, name):
            """The reference's other methods (the skeleton's helpers), answered by the grader."""
            link = self.__dict__.get("_RemoteForceController__link")
            if name.startswith("__") or link is None or name not in link.methods:
                raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

            return forwarder(name).__get__(self)

    def forwarder(name):
        def method(self, *args, **kwargs):
            self._RemoteForceController__note_extras(name, (), kwargs)
            return self._RemoteForceController__ask(name, *args)

        return method

    for name in FORCE_CONTROLLER_HELPERS:  # defined on the class, so that super().<helper>(...) finds them
        setattr(RemoteForceController, name, forwarder(name))
    RemoteForceController.__name__ = RemoteForceController.__qualname__ = "ForceController"
    for method in ("__init__", "compute_torques", "get_measured_force", "set_force_axis", *FORCE_CONTROLLER_HELPERS):
        getattr(RemoteForceController, method).__qualname__ = f"ForceController.{method}"
    return RemoteForceController


# The parts whose stand-in the grader's reference answers call by call (``stand_in="remote"`` in the manifest).
REMOTE_STAND_INS = {"ForceController": make_remote_force_controller}


def serve(harness: Harness) -> None:
    channel = harness.channel
    while True:
        try:
            message = channel.receive()
        except wire.WireError:
            return
        op = message.get("op")
        handler = getattr(harness, f"op_{op}", None)
        if op == "exit":
            channel.reply({"ok": True})
            return
        try:
            response = handler(message) if handler else {"error": f"unknown op {op!r}"}
        except BaseException as error:  # noqa: BLE001
            response = {"error": student_traceback(error, harness.student_dir)}
        try:
            channel.reply(response)
        except TypeError as error:
            channel.reply({"error": f"could not send the result: {error}"})


class _NoSelfChecks:
    """Graded code may not use the public self-checks (one of them holds a finite-difference Jacobian)."""

    def find_spec(self, name, path=None, target=None):
        if name == "forcelab.selfcheck" or name.startswith("forcelab.selfcheck."):
            raise ImportError("forcelab.selfcheck is for working in the notebooks; graded code cannot import it")
        return None


def main(argv: list[str]) -> None:
    request_fd, response_fd, workdir = int(argv[1]), int(argv[2]), argv[3]
    sys.meta_path.insert(0, _NoSelfChecks())
    os.chdir(workdir)
    # The student's prints go nowhere: never into the protocol, never into anyone's feedback.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    harness = Harness(workdir, Channel(request_fd, response_fd))
    try:
        harness.confinement = confine.confine(workdir)
    except OSError as error:
        harness.confinement = {"landlock": 0, "seccomp": False, "error": str(error)}
    serve(harness)
    os._exit(0)


if __name__ == "__main__":
    main(sys.argv)
