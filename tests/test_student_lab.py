"""The student JupyterLab's settings (``forcelab-lab``): the student's nbgrader tools only, whatever the course has.

The browser tests (tests/test_browser.py) open it; these check what it switches off, with and without
a course exchange, and that notebooks are made to open clean.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import shutil

import nbformat
from ipykernel.ipkernel import IPythonKernel
from traitlets.utils.importstring import import_item

from forcelab import studentlab
from grader.layout import ASSIGNMENT, COURSE_ROOT


def settings(config_dir):
    page = json.loads((config_dir / "labconfig" / "page_config.json").read_text())["disabledExtensions"]
    server = json.loads((config_dir / "jupyter_server_config.json").read_text())["ServerApp"]["jpserver_extensions"]
    return page, server


def test_without_an_exchange_only_validate_is_left(tmp_path, monkeypatch):
    monkeypatch.setenv("JUPYTER_CONFIG_DIR", str(tmp_path / "home-jupyter"))
    monkeypatch.setattr(studentlab, "DEFAULT_EXCHANGE", str(tmp_path / "no-such-exchange"))
    page, server = settings(studentlab.write_config(tmp_path, tmp_path / "config"))
    for plugin in ("formgrader", "create-assignment", "assignment-list", "course-list", "menu"):
        assert page.get(f"@jupyter/nbgrader:{plugin}") is True, plugin
    assert "@jupyter/nbgrader:validate-assignment" not in page
    assert server["nbgrader.server_extensions.validate_assignment"] is True
    for extension in ("formgrader", "assignment_list", "course_list"):
        assert server[f"nbgrader.server_extensions.{extension}"] is False, extension


def test_with_the_courses_exchange_the_assignment_list_stays_and_the_instructor_tools_go(tmp_path, monkeypatch):
    exchange = tmp_path / "exchange"
    exchange.mkdir()
    folder = tmp_path / "work"
    folder.mkdir()
    (folder / "nbgrader_config.py").write_text(f"c = get_config()\nc.Exchange.root = {str(exchange)!r}\n")
    monkeypatch.setenv("JUPYTER_CONFIG_DIR", str(tmp_path / "home-jupyter"))
    page, server = settings(studentlab.write_config(folder, tmp_path / "config"))
    for plugin in ("formgrader", "create-assignment", "course-list"):  # the Course List lists Formgraders
        assert page.get(f"@jupyter/nbgrader:{plugin}") is True, plugin
    for plugin in ("assignment-list", "menu"):
        assert f"@jupyter/nbgrader:{plugin}" not in page, plugin
    assert server["nbgrader.server_extensions.assignment_list"] is True
    assert server["nbgrader.server_extensions.formgrader"] is False
    assert server["nbgrader.server_extensions.course_list"] is False


def test_notebooks_get_this_pythons_language_info_so_they_open_clean(tmp_path):
    shutil.copytree(COURSE_ROOT / "release" / ASSIGNMENT, tmp_path / ASSIGNMENT)
    changed = studentlab.open_clean(tmp_path / ASSIGNMENT)
    assert len(changed) == 6
    for path in changed:
        notebook = nbformat.read(path, as_version=4)
        assert notebook.metadata["language_info"] == IPythonKernel.language_info
    assert studentlab.open_clean(tmp_path / ASSIGNMENT) == []  # the second start changes nothing


def test_the_student_server_opens_every_notebook_with_this_pythons_language_info(tmp_path):
    """Notebooks that arrive after the start (fetched through the Assignment List) open clean too."""
    shutil.copy(COURSE_ROOT / "release" / ASSIGNMENT / "02_jacobian.ipynb", tmp_path / "02_jacobian.ipynb")
    server = json.loads(
        (studentlab.write_config(tmp_path, tmp_path / "config") / "jupyter_server_config.json").read_text()
    )
    manager_class = import_item(server["ServerApp"]["contents_manager_class"])
    # in a thread of its own: the session's browser tests keep an event loop running in this one
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as thread:
        model = thread.submit(asyncio.run, manager_class(root_dir=str(tmp_path)).get("02_jacobian.ipynb")).result()
    assert model["content"]["metadata"]["language_info"] == IPythonKernel.language_info
    on_disk = nbformat.read(tmp_path / "02_jacobian.ipynb", as_version=4).metadata["language_info"]
    assert on_disk != IPythonKernel.language_info, "the release already carries it: this test shows nothing"
