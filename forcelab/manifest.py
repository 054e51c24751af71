"""The lab, declared once: its notebooks, the student modules they export to, and the rubric's criteria.

Everything else that needs a list of notebooks, modules or criteria reads it
from here: the notebook export (:mod:`forcelab.export`), the student-side
runtime that loads a submission, the grader's loop over criteria, the
feedback, the release and the example class. A second assignment (the
lab text's extensions) is one more :class:`Assignment` in :data:`ASSIGNMENTS`.

Read the table at the bottom of this file as the lab's map::

    notebook file               role      exports to
    01_force_sensing.ipynb      step      impedance_controller
    ...
    criterion          points  loads                                   may substitute     checks / self-checks
    jacobian           15      impedance_controller                    -                  grader.checks.jacobian
    surface_following  20      impedance_controller, force_controller, compute_jacobian,  ...
                               surface_following                       ForceController

Which of a criterion's checks decide that a part failed (so that a later
criterion gets a stand-in) is said by the checks themselves
(``decides=`` in ``grader.checks.<criterion>``); this module only names the
parts and who provides them. The lab library never imports the grader: the
check modules are named here as dotted paths.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

STEP = "step"  # a notebook that teaches a step and exports code
ANALYSIS = "analysis"  # the notebook whose answer cell the analysis criterion grades
ROLES = (STEP, ANALYSIS)
AUTOGRADER_CELL_PREFIX = "autograder_"  # nbgrader grade_id of a criterion's autograder cell: autograder_<criterion>


@dataclasses.dataclass(frozen=True)
class Notebook:
    """One notebook of an assignment: its file, its place in the order, its role, the modules it exports to."""

    file: str  # e.g. "02_jacobian.ipynb"
    order: int  # 1, 2, ...: the order students work in and modules are built in
    role: str  # STEP or ANALYSIS
    title: str
    exports_to: tuple[str, ...] = ()  # the student modules its export cells go to

    @property
    def stem(self) -> str:
        return Path(self.file).stem


@dataclasses.dataclass(frozen=True)
class StudentModule:
    """A module built from the students' export cells, and the API names the lab asks it to define."""

    name: str  # e.g. "impedance_controller" (built as impedance_controller.py)
    api: tuple[str, ...]  # the names the notebooks ask the student to define in it
    graded_by: str = ""  # the criterion whose checks test this module's own code
    # (api name, criterion) for the functions of this module another criterion's checks test
    tested_by: tuple[tuple[str, str], ...] = ()


@dataclasses.dataclass(frozen=True)
class Part:
    """A piece of student code a later criterion needs, for which the grader has a stand-in.

    When the student's part fails the checks of ``provider`` that decide it
    (``decides=`` in that criterion's check module), the criteria that list
    the part in ``substitutable`` are graded with the stand-in, and their
    feedback carries ``note``.
    """

    name: str  # the API name, e.g. "compute_jacobian"
    provider: str  # the criterion whose checks decide whether the student's part works
    stand_in: str  # "code": public code sent to the student's process; "remote": the reference answers from the grader
    install_in: tuple[
        str, ...
    ]  # the student modules the stand-in replaces it in (the one defining it, those importing it)
    note: str  # what the feedback says when the stand-in was used
    only_when_short: bool = False  # decided and tried only when the criterion falls short with the student's own
    # part, and then kept only if it scores higher: a subclass of the student's own part (notebooks 09 and 10
    # subclass their ForceController) may rely on that part's own internals, which no stand-in has


@dataclasses.dataclass(frozen=True)
class Share:
    """A share of a criterion's points graded in another notebook's own autograder cell (``autograder_<name>``).

    The criterion's checks that name the share (``part=`` in its check module) are
    scored there; the rest in the criterion's own cell, which carries the points left.
    """

    name: str  # e.g. "force_sensing"
    title: str
    points: float
    notebook: str  # the notebook holding its autograder cell

    @property
    def autograder_cell(self) -> str:
        return AUTOGRADER_CELL_PREFIX + self.name


@dataclasses.dataclass(frozen=True)
class Criterion:
    """One rubric criterion: its points, where it is graded, what it loads and what may stand in for a failed part."""

    name: str  # e.g. "force_control"; its autograder cell's grade_id is autograder_<name>
    title: str
    points: float
    notebook: str  # the notebook holding its autograder cell
    loads: tuple[str, ...]  # the student modules its checks load (a broken later module never reaches it)
    checks: str  # the module of its checks (``CHECKS``, and ``feedback_plots``)
    selfcheck: str  # the module of the students' public self-checks
    substitutable: tuple[str, ...] = ()  # parts (see :class:`Part`) the grader may stand in when the student's failed
    shares: tuple[Share, ...] = ()  # shares of its points graded in other notebooks' cells

    @property
    def autograder_cell(self) -> str:
        return AUTOGRADER_CELL_PREFIX + self.name

    @property
    def cell_points(self) -> float:
        """The points of its own autograder cell: its points less its shares'."""
        return self.points - sum(share.points for share in self.shares)


@dataclasses.dataclass(frozen=True)
class Assignment:
    """One nbgrader assignment: its notebooks, student modules, substitutable parts and rubric."""

    name: str  # the nbgrader assignment id, e.g. "lab07"
    notebooks: tuple[Notebook, ...]
    modules: tuple[StudentModule, ...]  # in dependency order (a module may import the ones before it)
    parts: tuple[Part, ...]
    criteria: tuple[Criterion, ...]  # in rubric order
    # The assignment whose student modules this one's code imports (the student's own core lab, found beside
    # the submission in ``../<builds_on>``); its criteria decide the parts listed here whose provider they are.
    builds_on: str | None = None

    # -- derived lists: use these, never a hand-written copy -------------------------------------
    @property
    def notebook_files(self) -> tuple[str, ...]:
        return tuple(notebook.file for notebook in sorted(self.notebooks, key=lambda n: n.order))

    @property
    def module_names(self) -> tuple[str, ...]:
        return tuple(module.name for module in self.modules)

    @property
    def api_names(self) -> tuple[str, ...]:
        return tuple(name for module in self.modules for name in module.api)

    @property
    def criterion_names(self) -> tuple[str, ...]:
        return tuple(criterion.name for criterion in self.criteria)

    @property
    def points(self) -> dict[str, float]:
        """{criterion: points}, in rubric order."""
        return {criterion.name: criterion.points for criterion in self.criteria}

    @property
    def titles(self) -> dict[str, str]:
        return {criterion.name: criterion.title for criterion in self.criteria}

    @property
    def max_total(self) -> float:
        return sum(criterion.points for criterion in self.criteria)

    def notebooks_with_role(self, role: str) -> tuple[Notebook, ...]:
        return tuple(n for n in sorted(self.notebooks, key=lambda n: n.order) if n.role == role)

    @property
    def analysis_notebook(self) -> Notebook | None:
        """The notebook whose answer cell is graded (role ANALYSIS), whatever its position; None if there is none."""
        found = self.notebooks_with_role(ANALYSIS)
        return found[0] if found else None

    def criterion(self, name: str) -> Criterion:
        for criterion in self.criteria:
            if criterion.name == name:
                return criterion
        raise KeyError(f"{self.name} has no criterion {name!r} (it has {', '.join(self.criterion_names)})")

    def part(self, name: str) -> Part:
        for part in self.parts:
            if part.name == name:
                return part
        raise KeyError(f"{self.name} has no substitutable part {name!r}")

    def module_defining(self, api_name: str) -> str | None:
        """The student module that defines ``api_name``: this assignment's, else the one it builds on."""
        for module in self.modules:
            if api_name in module.api:
                return module.name
        return get(self.builds_on).module_defining(api_name) if self.builds_on else None

    def criterion_testing(self, function: str, module: str) -> str | None:
        """The criterion whose checks test ``function`` of this assignment's student module ``module`` (else None)."""
        for student_module in self.modules:
            if student_module.name == module:
                return dict(student_module.tested_by).get(function, student_module.graded_by or None)
        return None

    def module_graded_by(self, criterion: str) -> str | None:
        """The student module whose own code ``criterion`` grades (None: it grades no module of its own)."""
        for student_module in self.modules:
            if student_module.graded_by == criterion:
                return student_module.name
        return None

    def provider_assignment(self, part: Part) -> Assignment:
        """The assignment whose criterion ``part.provider`` decides the part: this one, or the one it builds on."""
        if part.provider in self.criterion_names or not self.builds_on:
            return self
        return get(self.builds_on)


# -- the lab: Lab 7.2, force control and compliance ------------------------------------------------

LAB07 = Assignment(
    name="lab07",
    notebooks=(
        Notebook("01_force_sensing.ipynb", 1, STEP, "Force sensing", ("impedance_controller",)),
        Notebook("02_jacobian.ipynb", 2, STEP, "The geometric Jacobian", ("impedance_controller",)),
        Notebook(
            "03_impedance_control.ipynb", 3, STEP, "Impedance control, compliant motion", ("impedance_controller",)
        ),
        Notebook("04_force_control.ipynb", 4, STEP, "Hybrid force control", ("force_controller",)),
        Notebook("05_surface_following.ipynb", 5, STEP, "Surface following", ("surface_following",)),
        Notebook("06_analysis.ipynb", 6, ANALYSIS, "Analysis: control modes and tuning"),
    ),
    modules=(
        StudentModule(
            "impedance_controller",
            (
                "sensor_wrench_world",
                "compute_jacobian",
                "orientation_error",
                "ImpedanceController",
                "run_impedance_control",
            ),
            graded_by="impedance",
            tested_by=(("compute_jacobian", "jacobian"), ("sensor_wrench_world", "force_control")),
        ),
        StudentModule("force_controller", ("ForceController", "run_force_control"), graded_by="force_control"),
        StudentModule("surface_following", ("surface_following",), graded_by="surface_following"),
    ),
    parts=(
        Part(
            "compute_jacobian",
            provider="jacobian",
            stand_in="code",
            install_in=("impedance_controller", "force_controller"),
            note=(
                "Your compute_jacobian failed its own checks, so this criterion's checks used the lab text's "
                "Jacobian (mj_jacBody at end_effector) in its place: a Jacobian bug costs Jacobian points only."
            ),
        ),
        Part(
            "ForceController",
            provider="force_control",
            stand_in="remote",
            install_in=("force_controller",),
            note=(
                "Your ForceController failed some of its own checks, so surface following was graded with the "
                "reference ForceController driving your surface_following: a force-control bug costs force-control "
                "points only."
            ),
        ),
    ),
    criteria=(
        Criterion(
            "jacobian",
            "Jacobian computation",
            15.0,
            "02_jacobian.ipynb",
            loads=("impedance_controller",),
            checks="grader.checks.jacobian",
            selfcheck="forcelab.selfcheck.jacobian",
        ),
        Criterion(
            "impedance",
            "Impedance controller",
            25.0,
            "03_impedance_control.ipynb",
            loads=("impedance_controller",),
            checks="grader.checks.impedance",
            selfcheck="forcelab.selfcheck.impedance",
            substitutable=("compute_jacobian",),
        ),
        Criterion(
            "force_control",
            "Force controller",
            25.0,
            "04_force_control.ipynb",
            loads=("impedance_controller", "force_controller"),
            checks="grader.checks.force_control",
            selfcheck="forcelab.selfcheck.force_control",
            substitutable=("compute_jacobian",),
            shares=(
                Share(
                    "force_sensing",
                    "Force sensing (sensor_wrench_world, part of the force controller)",
                    4.0,
                    "01_force_sensing.ipynb",
                ),
            ),
        ),
        Criterion(
            "surface_following",
            "Surface following",
            20.0,
            "05_surface_following.ipynb",
            loads=("impedance_controller", "force_controller", "surface_following"),
            checks="grader.checks.surface_following",
            selfcheck="forcelab.selfcheck.surface_following",
            substitutable=("compute_jacobian", "ForceController"),
        ),
        Criterion(
            "analysis",
            "Analysis",
            15.0,
            "06_analysis.ipynb",
            loads=("impedance_controller", "force_controller", "surface_following"),
            checks="grader.checks.analysis",
            selfcheck="forcelab.selfcheck.analysis",
        ),
    ),
)

# -- the extensions: Lab 7.2's four extensions for advanced students, a second nbgrader assignment ---------------
# Their code imports the student's own core lab (``impedance_controller``, ``force_controller``): the core lab's
# criteria decide whether its compute_jacobian and sensor_wrench_world work, and a failed one is stood in for.

CORE_NOTE = (
    "Your core lab's {part} (from your lab07 submission, next to this one) failed the core lab's own checks "
    "or was not found, so this extension was graded with a stand-in, {stand_in}, in its place: a core-lab bug costs "
    "core-lab points only."
)
CORE_MODULES = ("impedance_controller", "force_controller")  # what the extensions import from the core lab
CORE_MISSING_NOTE = (
    "This extension imports your core lab's {modules}, which was not found (neither in this folder nor in "
    "your lab07 submission next to it): hand in your core lab too."
)

LAB07_EXTENSIONS = Assignment(
    name="lab07_extensions",
    notebooks=(
        Notebook("07_admittance_control.ipynb", 7, STEP, "Admittance control", ("admittance_controller",)),
        Notebook("08_variable_impedance.ipynb", 8, STEP, "Variable impedance", ("variable_impedance",)),
        Notebook("09_sensorless_force.ipynb", 9, STEP, "Sensorless force estimation", ("force_estimation",)),
        Notebook("10_multi_contact.ipynb", 10, STEP, "Multi-point contact", ("multi_contact",)),
    ),
    modules=(
        StudentModule(
            "admittance_controller", ("AdmittanceController", "run_admittance_control"), graded_by="admittance"
        ),
        StudentModule(
            "variable_impedance",
            ("VariableImpedanceController", "run_variable_impedance"),
            graded_by="variable_impedance",
        ),
        StudentModule(
            "force_estimation",
            ("MomentumObserver", "SensorlessForceController", "run_sensorless_force_control"),
            graded_by="sensorless_force",
        ),
        StudentModule(
            "multi_contact",
            ("contact_forces", "contact_points", "center_of_pressure", "MultiContactController", "run_multi_contact"),
            graded_by="multi_contact",
        ),
    ),
    parts=(
        Part(
            "compute_jacobian",
            provider="jacobian",
            stand_in="code",
            install_in=CORE_MODULES,
            note=CORE_NOTE.format(part="compute_jacobian", stand_in="the lab text's Jacobian (mj_jacBody)"),
        ),
        Part(
            "sensor_wrench_world",
            provider="force_control",
            stand_in="code",
            install_in=("impedance_controller",),
            note=CORE_NOTE.format(part="sensor_wrench_world", stand_in="the lab's sensor conversion (conventions)"),
        ),
        dataclasses.replace(
            LAB07.part("ForceController"),
            note=(
                "Your core lab's ForceController (from your lab07 submission, next to this one) failed some of the "
                "core lab's own checks or was not found, and this extension fell short on it, so it was graded "
                "again on the reference ForceController (answering from the grader; your subclass keeps its own "
                "methods and attributes), and the better of the two grades is the one given: a core-lab bug "
                "costs core-lab points only."
            ),
            only_when_short=True,
        ),
    ),
    criteria=(
        Criterion(
            "admittance",
            "Admittance control",
            25.0,
            "07_admittance_control.ipynb",
            loads=("impedance_controller", "admittance_controller"),
            checks="grader.checks.admittance",
            selfcheck="forcelab.selfcheck.admittance",
            substitutable=("compute_jacobian", "sensor_wrench_world"),
        ),
        Criterion(
            "variable_impedance",
            "Variable impedance",
            25.0,
            "08_variable_impedance.ipynb",
            loads=("impedance_controller", "variable_impedance"),
            checks="grader.checks.variable_impedance",
            selfcheck="forcelab.selfcheck.variable_impedance",
            substitutable=("compute_jacobian", "sensor_wrench_world"),
        ),
        Criterion(
            "sensorless_force",
            "Sensorless force control",
            25.0,
            "09_sensorless_force.ipynb",
            loads=(*CORE_MODULES, "force_estimation"),
            checks="grader.checks.sensorless_force",
            selfcheck="forcelab.selfcheck.sensorless",
            substitutable=("compute_jacobian", "sensor_wrench_world", "ForceController"),
        ),
        Criterion(
            "multi_contact",
            "Multi-point contact",
            25.0,
            "10_multi_contact.ipynb",
            loads=(*CORE_MODULES, "multi_contact"),
            checks="grader.checks.multi_contact",
            selfcheck="forcelab.selfcheck.multi_contact",
            substitutable=("compute_jacobian", "sensor_wrench_world", "ForceController"),
        ),
    ),
    builds_on=LAB07.name,
)

ASSIGNMENTS: dict[str, Assignment] = {LAB07.name: LAB07, LAB07_EXTENSIONS.name: LAB07_EXTENSIONS}
DEFAULT = LAB07.name  # the assignment a command works on when none is named


def get(name: str | None = None) -> Assignment:
    """The assignment called ``name`` (default: the lab, ``lab07``)."""
    try:
        return ASSIGNMENTS[name or DEFAULT]
    except KeyError:
        raise KeyError(f"no assignment {name!r} in the lab manifest (known: {', '.join(ASSIGNMENTS)})") from None


def register(assignment: Assignment) -> Assignment:
    """Add (or replace) an assignment; what a second assignment's entry does at import time."""
    ASSIGNMENTS[assignment.name] = assignment
    return assignment


def assignment_for(folder: str | Path) -> Assignment:
    """The assignment a folder's files belong to: the first (in :data:`ASSIGNMENTS`) with a notebook or module there.

    A folder named after an assignment (nbgrader's ``submitted/<student>/<assignment>``) is that one's.
    A folder holding files of several (``solutions/``, a student's whole course) is the first's: the lab's.
    A notebook path stands for its own name only: ``02_jacobian.ipynb`` is the lab's wherever it is.
    """
    path = Path(folder)
    if path.name in ASSIGNMENTS and not path.is_file():
        return ASSIGNMENTS[path.name]
    for assignment in ASSIGNMENTS.values():
        if path.is_file():
            if path.name in assignment.notebook_files:
                return assignment
            continue
        files = [*assignment.notebook_files, *(f"{m}.py" for m in assignment.module_names)]
        if any((path / name).exists() for name in files):
            return assignment
    return get()


def all_notebook_files() -> tuple[str, ...]:
    """Every notebook of every assignment, assignment by assignment, each in its order."""
    return tuple(dict.fromkeys(file for a in ASSIGNMENTS.values() for file in a.notebook_files))


def all_module_names() -> tuple[str, ...]:
    """Every student module of every assignment (the names a student's process must never take from elsewhere)."""
    return tuple(dict.fromkeys(name for a in ASSIGNMENTS.values() for name in a.module_names))
