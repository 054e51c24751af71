"""The student's JupyterLab: the student's nbgrader tools only, and no error dialogs.

    forcelab-lab [FOLDER] [JUPYTER LAB OPTIONS ...]

starts JupyterLab on FOLDER (default: here) with nbgrader's **Validate**
button, and without the instructor's tools (Formgrader, Create Assignment,
the Course List of Formgraders).
The notebooks open clean: their kernel metadata is made this Python's
first, so that JupyterLab does not mark an untouched notebook unsaved; the
server gives every notebook it opens that metadata too
(:class:`CleanOpeningContentsManager`), so that notebooks that arrive later
(fetched through the Assignment List) open clean as well.
The Assignment List is shown only where the course's
exchange folder exists (nbgrader's ``Exchange.root``, read from the
``nbgrader_config.py`` files nbgrader itself reads); elsewhere they are
hidden, instead of opening on "exchange directory does not exist" errors.

It changes none of the student's own Jupyter settings: it writes its
settings into a folder of its own (``~/.forcelab/student-lab``, or
``$FORCELAB_LAB_CONFIG``) and puts that folder first on
``JUPYTER_CONFIG_PATH`` for this JupyterLab only.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

NBGRADER_LAB = "@jupyter/nbgrader"
NBGRADER_SERVER = "nbgrader.server_extensions"
# lab plugins of nbgrader a student never needs: the Course List is the instructor's list of the Formgraders
# they can open ("Error fetching courses!" where there is none)
INSTRUCTOR_TOOLS = ("formgrader", "create-assignment", "course-list")
EXCHANGE_TOOLS = ("assignment-list",)  # it needs an exchange folder
SERVER_EXTENSIONS = {  # nbgrader's server extensions, by the lab plugin that uses them
    "formgrader": "formgrader",
    "assignment-list": "assignment_list",
    "course-list": "course_list",
}
QUIET = ("@jupyterlab/apputils-extension:announcements",)  # "get notified about Jupyter news?" (needs a network)
DEFAULT_EXCHANGE = "/srv/nbgrader/exchange"  # nbgrader's default Exchange.root


def config_folder() -> Path:
    return Path(os.environ.get("FORCELAB_LAB_CONFIG") or Path.home() / ".forcelab" / "student-lab")


def exchange_root(folder: Path) -> Path:
    """The exchange folder nbgrader would use from ``folder``: ``Exchange.root`` of its config files, or its default.

    nbgrader reads ``nbgrader_config.py`` from each Jupyter config folder and from the working folder;
    the last one that sets ``Exchange.root`` wins, as in nbgrader. A config file that cannot be read
    is skipped (it would not give a working exchange either).
    """
    from jupyter_core.paths import jupyter_config_path
    from traitlets.config.loader import PyFileConfigLoader

    root = DEFAULT_EXCHANGE
    candidates = [*reversed(jupyter_config_path()), str(folder)]
    for directory in candidates:
        if not (Path(directory) / "nbgrader_config.py").is_file() or Path(directory) == config_folder():
            continue
        try:
            config = PyFileConfigLoader("nbgrader_config.py", path=directory).load_config()
        except Exception:  # noqa: BLE001 - an unreadable config gives no exchange
            continue
        if "Exchange" in config and "root" in config.Exchange:
            root = config.Exchange.root
    return Path(root)


def has_exchange(folder: Path) -> bool:
    """Whether the course's exchange folder is there and usable (nbgrader lists and submits through it)."""
    root = exchange_root(folder)
    return root.is_dir() and os.access(root, os.R_OK | os.W_OK | os.X_OK)


def hidden_tools(folder: Path) -> list[str]:
    """The nbgrader lab plugins the student's JupyterLab leaves out (without an exchange, its menu is empty too)."""
    return list(INSTRUCTOR_TOOLS) + ([] if has_exchange(folder) else [*EXCHANGE_TOOLS, "menu"])


def open_clean(folder: Path) -> list[Path]:
    """Give the notebooks in ``folder`` this Python's ``language_info``; returns the notebooks changed.

    JupyterLab writes the kernel's language_info (with its exact Python version) into a notebook as
    soon as the kernel starts, which marks a notebook that nobody touched as unsaved. Only that
    metadata is changed, as JupyterLab's own save would.
    """
    import nbformat

    wanted = language_info()
    changed = []
    for path in sorted(Path(folder).glob("*.ipynb")):
        try:
            notebook = nbformat.read(path, as_version=4)
        except Exception:  # noqa: BLE001 - JupyterLab shows an unreadable notebook's own error
            continue
        if notebook.metadata.get("language_info") != wanted:
            notebook.metadata["language_info"] = wanted
            nbformat.write(notebook, path)
            changed.append(path)
    return changed


def language_info() -> dict:
    """The ``language_info`` this Python's kernel reports (what JupyterLab writes into a notebook it runs)."""
    from ipykernel.ipkernel import IPythonKernel

    return json.loads(json.dumps(IPythonKernel.language_info))


CONTENTS_MANAGER = "forcelab.studentlab.CleanOpeningContentsManager"


def __getattr__(name: str):
    """``CleanOpeningContentsManager``, made on first use (importing this launcher loads no Jupyter server)."""
    if name != "CleanOpeningContentsManager":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from jupyter_server.services.contents.largefilemanager import AsyncLargeFileManager

    class CleanOpeningContentsManager(AsyncLargeFileManager):
        """Jupyter server's own contents manager, but a notebook it opens carries this Python's ``language_info``.

        Only the model sent to the browser changes (the file is written when the student saves),
        so a notebook fetched through the Assignment List opens without the unsaved marker.
        """

        async def get(self, path, content=True, type=None, format=None, **options):  # noqa: A002 - the API's names
            model = await super().get(path, content=content, type=type, format=format, **options)
            if content and model.get("type") == "notebook" and isinstance(model.get("content"), dict):
                model["content"]["metadata"]["language_info"] = language_info()
            return model

    globals()[name] = CleanOpeningContentsManager
    return CleanOpeningContentsManager


def write_config(folder: Path, destination: Path | None = None) -> Path:
    """Write the student JupyterLab's settings for ``folder`` into ``destination``; returns it."""
    destination = Path(destination or config_folder())
    hidden = hidden_tools(folder)
    (destination / "labconfig").mkdir(parents=True, exist_ok=True)
    disabled = {f"{NBGRADER_LAB}:{plugin}": True for plugin in hidden}
    disabled.update({plugin: True for plugin in QUIET})
    page_config = {"disabledExtensions": disabled}
    (destination / "labconfig" / "page_config.json").write_text(json.dumps(page_config, indent=1), encoding="utf-8")
    server = {f"{NBGRADER_SERVER}.{module}": plugin not in hidden for plugin, module in SERVER_EXTENSIONS.items()}
    server[f"{NBGRADER_SERVER}.validate_assignment"] = True
    server_config = {"ServerApp": {"jpserver_extensions": server, "contents_manager_class": CONTENTS_MANAGER}}
    (destination / "jupyter_server_config.json").write_text(json.dumps(server_config, indent=1), encoding="utf-8")
    return destination


def environment(config_dir: Path) -> dict:
    environment = dict(os.environ)
    previous = environment.get("JUPYTER_CONFIG_PATH")
    environment["JUPYTER_CONFIG_PATH"] = os.pathsep.join([str(config_dir), *([previous] if previous else [])])
    return environment


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    folder = Path(argv.pop(0) if argv and not argv[0].startswith("-") else ".").resolve()
    if not folder.is_dir():
        print(f"forcelab-lab: {folder} is not a folder", file=sys.stderr)
        return 2
    config_dir = write_config(folder)
    open_clean(folder)
    for sub in sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")):
        open_clean(sub)  # FOLDER may be the bundle, with the assignment's notebooks one level down
    command = [sys.executable, "-m", "jupyterlab", f"--ServerApp.root_dir={folder}", *argv]
    if os.name == "posix":
        os.execve(sys.executable, command, environment(config_dir))  # the server takes this process's place
    return subprocess.call(command, env=environment(config_dir))


if __name__ == "__main__":
    sys.exit(main())
