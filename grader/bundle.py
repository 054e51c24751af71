"""What students receive: the release notebooks and the student-side library, without the answers.

``forcelab release`` writes the bundle of each assignment into
``<course>/bundle/<assignment>/``::

    README.md                                   how to install it and start the lab
    forcelab_student-<version>-py3-none-any.whl the student-side library (see wheel_version)
    <assignment>/*.ipynb                        the release notebooks

and the same as ``<course>/bundle/<assignment>.zip``, the one file to hand out.

The wheel is a distribution of its own, ``forcelab-student``, that installs
the ``forcelab`` package with only what the release notebooks import
(found by following their imports, so a new assignment's notebooks bring
their own modules), the student JupyterLab launcher (``forcelab-lab``) and
the scene assets; the notebooks and self-check modules of an assignment come
from the lab manifest (:mod:`forcelab.manifest`). It holds no solution code, no instructor notebook, no
grader check and no hidden variant: the ``grader`` package, ``solutions/``
and ``notebooks/source/`` stay with the instructor, whose install
(``pip install -e .``) keeps all of them.
"""

from __future__ import annotations

import ast
import base64
import hashlib
import json
import re
import shutil
import sys
import zipfile
from pathlib import Path

import forcelab
from forcelab import manifest
from grader.layout import REPO_ROOT

DISTRIBUTION = "forcelab-student"
PACKAGE_DIR = Path(forcelab.__file__).resolve().parent
ASSETS = REPO_ROOT / "assets"
LAUNCHER_MODULE = "forcelab.studentlab"  # the student JupyterLab (`forcelab-lab`): not imported by any notebook
# The wheel's files get one fixed date, so that the same code gives the same wheel.
WHEEL_DATE = (2026, 1, 1, 0, 0, 0)


# -- what the notebooks import ----------------------------------------------------


def _imported_forcelab_modules(code: str, package: str | None = None) -> set[str]:
    """The ``forcelab`` modules ``code`` imports (``import forcelab.x``, ``from forcelab import x``, relative too)."""
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return set()
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.split(".")[0] == "forcelab"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level and package:
                parent = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{parent}.{base}" if base else parent
            if base.split(".")[0] != "forcelab":
                continue
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}  # a submodule, or a name (dropped below)
    return found


def _module_path(module: str) -> Path | None:
    """The source file of a ``forcelab`` module, or None when ``module`` names no module (a function, a class)."""
    relative = Path(*module.split(".")[1:])
    for candidate in (PACKAGE_DIR / relative / "__init__.py", (PACKAGE_DIR / relative).with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _notebook_code(notebook_path: Path) -> str:
    """The code cells of a notebook, IPython magics and shell lines dropped."""
    notebook = json.loads(Path(notebook_path).read_text(encoding="utf-8"))
    lines = []
    for cell in notebook.get("cells", []):
        if cell.get("cell_type") == "code":
            source = cell.get("source", "")
            source = "".join(source) if isinstance(source, list) else source
            lines += [line for line in source.splitlines() if not line.lstrip().startswith(("%", "!"))]
            lines.append("")
    return "\n".join(lines)


def student_modules(notebook_dirs: list[Path], also: tuple[str, ...] = ()) -> list[str]:
    """Every ``forcelab`` module the notebooks in ``notebook_dirs`` need: what they import, and what that imports.

    The package itself and its parents always count (``import forcelab.selfcheck.x`` runs both
    ``__init__``), and so do the launcher of the student JupyterLab and the modules in ``also``
    (the lab manifest's self-check modules of the assignment).
    """
    wanted = {"forcelab", LAUNCHER_MODULE, *also}
    for folder in notebook_dirs:
        for path in sorted(Path(folder).glob("*.ipynb")):
            wanted |= _imported_forcelab_modules(_notebook_code(path))
    modules, queue = set(), sorted(wanted)
    while queue:
        module = queue.pop()
        path = _module_path(module)
        if path is None or module in modules:
            continue
        modules.add(module)
        parts = module.split(".")
        queue += [".".join(parts[:i]) for i in range(1, len(parts))]
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        queue += sorted(_imported_forcelab_modules(path.read_text(encoding="utf-8"), package))
    return sorted(modules)


# -- the wheel ----------------------------------------------------------------------


def _requirements() -> list[str]:
    """The instructor's pinned dependencies (pyproject.toml): students run on the versions the grader runs on."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10: the installed forcelab's metadata says the same
        from importlib.metadata import requires

        return [line for line in requires("forcelab") or [] if ";" not in line]
    with open(REPO_ROOT / "pyproject.toml", "rb") as handle:
        return list(tomllib.load(handle)["project"]["dependencies"])


def _record_line(name: str, data: bytes) -> str:
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{name},sha256={digest},{len(data)}"


def wheel_files(modules: list[str]) -> dict[str, bytes]:
    """{path in the wheel: content} of the ``forcelab`` package: ``modules`` and the scene assets."""
    files = {}
    for module in modules:
        path = _module_path(module)
        files[path.relative_to(PACKAGE_DIR.parent).as_posix()] = path.read_bytes()
    for asset in sorted(ASSETS.iterdir()):
        if asset.is_file() and asset.suffix in (".xml", ".md", ".png", ".stl", ".obj"):
            files[f"forcelab/assets/{asset.name}"] = asset.read_bytes()
    return files


def wheel_version(assignment: str | None = None) -> str:
    """The ``forcelab-student`` version of ``assignment``'s bundle: later assignments of the manifest, later versions.

    Every bundle's wheel is the same distribution (it installs the ``forcelab`` package), so
    a student who does the core lab and then its extensions in one venv must get the second
    wheel installed over the first: pip keeps an installed wheel of the same version. The
    core lab's is ``forcelab.__version__``; the n-th assignment after it ``<version>.post<n>``.
    """
    order = list(manifest.ASSIGNMENTS)
    index = order.index(assignment) if assignment in order else 0
    return forcelab.__version__ if index == 0 else f"{forcelab.__version__}.post{index}"


def write_wheel(out_dir: Path, modules: list[str], assignment: str | None = None) -> Path:
    """Write ``assignment``'s ``forcelab-student`` wheel of ``modules`` into ``out_dir``; returns its path."""
    version = wheel_version(assignment)
    dist_info = f"forcelab_student-{version}.dist-info"
    metadata = [
        "Metadata-Version: 2.1",
        f"Name: {DISTRIBUTION}",
        f"Version: {version}",
        "Summary: ForceLab for students: the lab library the notebooks import (no grader, no solutions)",
        "Requires-Python: >=3.10,<3.13",
        *[f"Requires-Dist: {requirement}" for requirement in _requirements()],
    ]
    files = wheel_files(modules)
    files[f"{dist_info}/METADATA"] = ("\n".join(metadata) + "\n").encode()
    files[f"{dist_info}/WHEEL"] = (
        b"Wheel-Version: 1.0\nGenerator: forcelab release\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    )
    files[f"{dist_info}/entry_points.txt"] = f"[console_scripts]\nforcelab-lab = {LAUNCHER_MODULE}:main\n".encode()
    files[f"{dist_info}/top_level.txt"] = b"forcelab\n"
    record = [_record_line(name, data) for name, data in files.items()] + [f"{dist_info}/RECORD,,"]
    files[f"{dist_info}/RECORD"] = ("\n".join(record) + "\n").encode()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"forcelab_student-{version}-py3-none-any.whl"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as wheel:
        for name, data in files.items():
            info = zipfile.ZipInfo(name, WHEEL_DATE)
            info.external_attr = 0o644 << 16
            info.compress_type = zipfile.ZIP_DEFLATED
            wheel.writestr(info, data)
    return path


# -- the bundle -----------------------------------------------------------------------

STUDENT_README = """\
# {assignment}: ForceLab, the student bundle

What is in this folder:

* `{assignment}/`: the lab's notebooks, to work through in order;
* `{wheel}`: the lab's library, which the notebooks import (the scene, the experiments, the
  plots and videos, the self-checks).

Set up once (Python 3.10-3.12; the videos also need an `ffmpeg` program, e.g. `sudo apt-get install ffmpeg`):

```bash
python3 -m venv .venv
.venv/bin/pip install {wheel}
```

Then start the lab:

```bash
.venv/bin/forcelab-lab {assignment}
```

JupyterLab opens on the notebooks, with nbgrader's **Validate** button in each notebook's toolbar
(it runs the notebook top to bottom and reports any failing check). Save each notebook before you start
the next one: later notebooks import your code from the saved earlier ones.
{earlier}"""
EARLIER_LABS_NOTE = """
These notebooks also import your code from {folders}: put {those} (with your saved notebooks)
here, next to `{assignment}/`, before you start.
"""
# forcelab.use_student_code("../lab07") in a notebook: the folder of an earlier lab it imports from
EARLIER_LAB_CALL = re.compile(r"""use_student_code\(\s*["']\.\./([A-Za-z0-9_.-]+)/?["']""")


def earlier_labs(notebook_dir: Path) -> list[str]:
    """The folders of earlier labs the notebooks in ``notebook_dir`` import the student's code from (``../<name>``)."""
    found = set()
    for path in sorted(Path(notebook_dir).glob("*.ipynb")):
        found |= set(EARLIER_LAB_CALL.findall(_notebook_code(path)))
    return sorted(found)


def readme(assignment: str, wheel: str, notebook_dir: Path) -> str:
    """The bundle's README: what is in it, how to install it and start the lab, and the earlier labs it needs."""
    folders = earlier_labs(notebook_dir)
    earlier = ""
    if folders:
        names = ", ".join(f"`../{name}`" for name in folders)
        those = ", ".join(f"your `{name}` folder" for name in folders)
        earlier = EARLIER_LABS_NOTE.format(folders=names, those=those, assignment=assignment)
    return STUDENT_README.format(assignment=assignment, wheel=wheel, earlier=earlier)


def earlier_assignments(assignment: str) -> list[str]:
    """The manifest's assignments before ``assignment`` (the core lab before its extensions)."""
    order = list(manifest.ASSIGNMENTS)
    return order[: order.index(assignment)] if assignment in order else []


def bundle_modules(course_root: Path, assignment: str) -> list[str]:
    """The modules of ``assignment``'s wheel: what its release notebooks and those of every earlier assignment need.

    A later bundle holds every earlier one's library, so the last one installed serves
    all the notebooks a student has (see :func:`wheel_version`).
    """
    names = [*earlier_assignments(assignment), assignment]
    folders = [Path(course_root) / "release" / name for name in names]
    selfchecks = tuple(
        criterion.selfcheck
        for name in names
        if name in manifest.ASSIGNMENTS
        for criterion in manifest.get(name).criteria
    )
    return student_modules([folder for folder in folders if folder.is_dir()], selfchecks)


def build(course_root: Path, assignment: str, bundle_root: Path | None = None) -> Path:
    """Write ``<bundle_root>/<assignment>/`` (and its ``.zip``) from the course's release; returns the folder.

    ``bundle_root`` defaults to the course's ``bundle/`` folder.
    """
    course_root = Path(course_root).resolve()
    release_dir = course_root / "release" / assignment
    if not any(release_dir.glob("*.ipynb")):
        raise FileNotFoundError(f"{release_dir} holds no notebooks: generate the release first")
    bundle_dir = Path(bundle_root or course_root / "bundle") / assignment
    shutil.rmtree(bundle_dir, ignore_errors=True)
    (bundle_dir / assignment).mkdir(parents=True)
    spec = manifest.ASSIGNMENTS.get(assignment)  # the lab manifest's notebooks and self-checks, where it has them
    names = spec.notebook_files if spec is not None else sorted(p.name for p in release_dir.glob("*.ipynb"))
    missing = [name for name in names if not (release_dir / name).is_file()]
    if missing:
        raise FileNotFoundError(f"{release_dir} lacks {', '.join(missing)}: generate the release first")
    for name in names:
        shutil.copy(release_dir / name, bundle_dir / assignment / name)
    wheel = write_wheel(bundle_dir, bundle_modules(course_root, assignment), assignment)
    (bundle_dir / "README.md").write_text(readme(assignment, wheel.name, bundle_dir / assignment), encoding="utf-8")
    archive = bundle_dir.parent / f"{assignment}.zip"
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as handle:
        for path in sorted(bundle_dir.rglob("*")):
            if path.is_file():
                info = zipfile.ZipInfo(f"{assignment}/{path.relative_to(bundle_dir).as_posix()}", WHEEL_DATE)
                info.external_attr = 0o644 << 16
                info.compress_type = zipfile.ZIP_DEFLATED
                handle.writestr(info, path.read_bytes())
    return bundle_dir


def bundle_texts(bundle_dir: Path) -> dict[str, str]:
    """{where: text} of what a student can read in a bundle: each file, each file in the wheel, each notebook."""
    texts = {}
    for path in sorted(Path(bundle_dir).rglob("*")):
        if not path.is_file():
            continue
        where = path.relative_to(bundle_dir).as_posix()
        if path.suffix in (".whl", ".zip"):
            with zipfile.ZipFile(path) as archive:
                for name in archive.namelist():
                    texts[f"{where}!{name}"] = archive.read(name).decode("utf-8", errors="replace")
        elif path.suffix == ".ipynb":  # the cells' code and text as a student sees them (JSON quotes every line)
            notebook = json.loads(path.read_text(encoding="utf-8"))
            cells = [cell.get("source", "") for cell in notebook.get("cells", [])]
            texts[where] = "\n".join("".join(c) if isinstance(c, list) else c for c in cells)
            texts[f"{where}!json"] = path.read_text(encoding="utf-8")
        else:
            texts[where] = path.read_bytes().decode("utf-8", errors="replace")
    return texts


if __name__ == "__main__":  # python -m grader.bundle COURSE ASSIGNMENT
    print(build(Path(sys.argv[1]), sys.argv[2]))
