"""A student's machine for the tests: the student bundle installed alone in a fresh virtual environment.

The venv gets the bundle's wheel (``forcelab-student``) from the bundle folder
only (``pip install --no-index``). Its third-party dependencies (MuJoCo,
numpy, JupyterLab, nbgrader, ...) are the ones this test run already has,
reused instead of downloaded again: a ``.pth`` line points the venv at a
folder of links to this environment's installed packages, *less* ForceLab's
own (the ``forcelab`` and ``grader`` packages, their metadata and the
editable-install hooks), so pip finds the pinned versions already there, and
nothing in the venv can import the repository. Jupyter's data and config
folders (kernels, lab extensions, server extension switches) are linked the
same way, so that JupyterLab and its nbgrader extension run from the venv.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import nbformat

from grader import bundle, course
from grader.layout import ASSIGNMENT, COURSE_ROOT, REPO_ROOT

STUDENT_KERNEL = "forcelab-student"
OWN_DISTRIBUTIONS = ("forcelab", "grader", "__editable__", "__editable___forcelab")


@dataclasses.dataclass
class StudentEnvironment:
    bundle_dir: Path  # the bundle as handed out
    venv: Path  # the student's virtual environment
    home: Path  # where the student works: a copy of the bundle's notebooks is in home / <assignment>

    @property
    def assignment(self) -> str:
        return self.bundle_dir.name

    @property
    def python(self) -> Path:
        return self.venv / "bin" / "python"

    def run(self, *arguments: str, cwd: Path | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
        """Run this venv's Python with ``arguments``, outside the repository, with no path into it."""
        return subprocess.run(
            [str(self.python), *arguments],
            cwd=cwd or self.home,
            env=self.environment(),
            capture_output=True,
            text=True,
            timeout=timeout,
        )

    def environment(self) -> dict:
        environment = {k: v for k, v in os.environ.items() if not k.startswith(("FORCELAB_", "PYTHON", "JUPYTER"))}
        environment["PATH"] = str(self.venv / "bin") + os.pathsep + environment.get("PATH", "")
        environment["HOME"] = str(self.home)  # the student's own Jupyter settings, not this machine's
        environment["FORCELAB_LAB_CONFIG"] = str(self.home / ".forcelab-lab")
        environment["VIRTUAL_ENV"] = str(self.venv)
        return environment

    def kernel_manager(self):
        """A Jupyter kernel manager that starts this venv's Python (for nbclient's ``km=``)."""
        from jupyter_client import KernelManager
        from jupyter_client.kernelspec import KernelSpecManager

        specs = KernelSpecManager(kernel_dirs=[str(self.kernel_spec_dir())])
        return KernelManager(kernel_name=STUDENT_KERNEL, kernel_spec_manager=specs)

    def kernel_spec_dir(self) -> Path:
        """A Jupyter kernel spec folder with this venv's Python as kernel ``forcelab-student``."""
        folder = self.home.parent / "kernels"
        spec = folder / STUDENT_KERNEL / "kernel.json"
        spec.parent.mkdir(parents=True, exist_ok=True)
        argv = [str(self.python), "-m", "ipykernel_launcher", "-f", "{connection_file}"]
        spec.write_text(json.dumps({"argv": argv, "display_name": STUDENT_KERNEL, "language": "python"}))
        return folder


def _is_own(name: str) -> bool:
    lowered = name.lower()
    return lowered.startswith(OWN_DISTRIBUTIONS) or lowered.endswith(".pth")


def make_student_environment(where: Path, course_root: Path = COURSE_ROOT, assignment: str = ASSIGNMENT):
    """Build the bundle of ``course_root``'s release into ``where`` and install it alone in a fresh venv there."""
    where = Path(where)
    bundle_dir = bundle.build(course_root, assignment, where / "bundle")
    venv = where / "venv"
    # no pip in the venv: this environment's pip installs into it (--python), which saves ensurepip's ~10 s
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    packages = where / "instructor-packages"  # links to this environment's packages, less ForceLab's own
    packages.mkdir()
    site_packages = Path(sysconfig.get_paths()["purelib"])
    for entry in sorted(site_packages.iterdir()):
        if not _is_own(entry.name):
            (packages / entry.name).symlink_to(entry)
    venv_site = Path(
        subprocess.run(
            [str(venv / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    )
    (venv_site / "instructor-packages.pth").write_text(str(packages) + "\n")
    for data in ("share/jupyter", "etc/jupyter"):
        source = Path(sys.prefix) / data
        if source.is_dir():
            (venv / data).parent.mkdir(parents=True, exist_ok=True)
            (venv / data).symlink_to(source)
    wheel = next(bundle_dir.glob("*.whl"))
    home = where / "student"
    home.mkdir()
    environment = StudentEnvironment(bundle_dir, venv, home)
    installed = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(environment.python), "install", "--no-index", "-q", str(wheel)],
        cwd=home,
        env=environment.environment(),
        capture_output=True,
        text=True,
    )
    assert installed.returncode == 0, f"pip install of the bundle's wheel failed:\n{installed.stderr[-3000:]}"
    subprocess.run(["cp", "-r", str(bundle_dir / assignment), str(home / assignment)], check=True)
    return environment


def complete_core_lab(environment: StudentEnvironment) -> Path:
    """The core lab (lab07) as a student who did it has it, beside a later assignment's notebooks: ``home/lab07``.

    The extensions' notebooks import the student's core-lab code from ``../lab07``
    (``forcelab.use_student_code("../lab07")``); here that is the release notebooks with the
    instructor's solution cells filled in. Returns the folder (written once).
    """
    if environment.assignment == ASSIGNMENT:
        raise ValueError(f"{environment.home / ASSIGNMENT} is the core lab's own untouched copy")
    folder = environment.home / ASSIGNMENT
    if not folder.is_dir():
        folder.mkdir()
        for name, notebook in course.student_notebooks(COURSE_ROOT, ASSIGNMENT).items():
            nbformat.write(notebook, folder / name)
    return folder


def repository_visible(environment: StudentEnvironment) -> list[str]:
    """What in the student's venv points into the repository: sys.path entries, importable grader/solutions."""
    probe = (
        "import importlib.util, json, sys, forcelab\n"
        "found = {'path': [p for p in sys.path if p and p.startswith(sys.argv[1])],\n"
        "         'modules': [m for m in ('grader', 'solutions', 'impedance_controller', 'force_controller',\n"
        "                                'surface_following') if importlib.util.find_spec(m) is not None],\n"
        "         'forcelab': forcelab.__file__}\n"
        "print(json.dumps(found))\n"
    )
    completed = environment.run("-c", probe, str(REPO_ROOT))
    assert completed.returncode == 0, completed.stderr
    found = json.loads(completed.stdout)
    problems = [f"sys.path entry {p}" for p in found["path"]] + [f"importable {m}" for m in found["modules"]]
    if not found["forcelab"].startswith(str(environment.venv)):
        problems.append(f"forcelab comes from {found['forcelab']}, not the venv")
    return problems
