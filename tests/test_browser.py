"""The lab as students and instructors meet it: JupyterLab in headless chromium, end to end.

One student JupyterLab (``forcelab-lab`` of the student bundle, installed alone in a fresh venv) serves
every student test; screenshots of each step go to ``tests/screenshots/``. Skipped, with the reason,
where no chromium is installed.
"""

from __future__ import annotations

import shutil

import nbformat
import pytest
from browser import (
    LabServer,
    launch_browser,
    open_notebook,
    run_all,
    save,
    screenshot,
    set_cell_source,
    validate,
)

from forcelab.export import NOTEBOOKS
from grader import course
from grader.layout import ASSIGNMENT, COURSE_ROOT

playwright_api = pytest.importorskip(
    "playwright.sync_api", reason="playwright is in the test extra: pip install -e .[test]"
)
RELEASE = COURSE_ROOT / "release" / ASSIGNMENT


@pytest.fixture(scope="session")
def browser():
    with playwright_api.sync_playwright() as playwright:
        chromium = launch_browser(playwright)
        yield chromium
        chromium.close()


@pytest.fixture()
def page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    yield context.new_page()
    context.close()


@pytest.fixture(scope="session")
def student_lab(student_environment, browser):
    """The student JupyterLab of the bundle, on a fresh copy of its notebooks (no course exchange)."""
    folder = student_environment.home / "browser" / ASSIGNMENT
    shutil.copytree(student_environment.bundle_dir / ASSIGNMENT, folder)
    server = LabServer(
        [str(student_environment.venv / "bin" / "forcelab-lab"), str(folder)],
        cwd=folder,
        env=student_environment.environment(),
        log=student_environment.home / "student-lab.log",
    )
    server.folder = folder
    yield server
    server.stop()


def solution_source(notebook: str, grade_id: str) -> str:
    """The instructor's solution of one cell, as a student would write it (markers removed)."""
    filled = course.student_notebooks(COURSE_ROOT, ASSIGNMENT)[notebook]
    return next(cell.source for cell in filled.cells if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id)


def cell_index(notebook: str, grade_id: str) -> int:
    cells = nbformat.read(RELEASE / notebook, as_version=4).cells
    return next(i for i, cell in enumerate(cells) if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id)


# -- the student's JupyterLab ---------------------------------------------------------------


def test_the_student_lab_shows_validate_and_no_instructor_tools_and_no_errors(student_lab, page):
    panel = open_notebook(page, student_lab, "01_force_sensing.ipynb", "tools")
    page.wait_for_timeout(2000)  # late dialogs and notifications
    screenshot(page, "student-lab-01-untouched")
    assert panel.locator(".jp-Toolbar .validate-button").count() == 1, "no Validate button in the notebook toolbar"
    menus = page.locator(".lm-MenuBar-itemLabel").all_inner_texts()
    assert "Nbgrader" not in menus, f"an Nbgrader menu (instructor tools, an Assignment List without exchange): {menus}"
    body = page.locator("body").inner_text()
    for tool in ("Formgrader", "Create Assignment", "Assignment List", "Error fetching courses", "exchange directory"):
        assert tool not in body, f"the student lab shows {tool!r}"
    assert page.locator(".jp-Dialog").count() == 0, page.locator(".jp-Dialog").all_inner_texts()
    assert page.locator(".jp-Notification-Toast").count() == 0, page.locator(".jp-Notification-Toast").all_inner_texts()
    log = student_lab.log_text()
    for error in ("ExchangeError", "Traceback", "No nbgrader_config.py file found", "formgrader"):
        assert error not in log, f"the student lab's server log has {error!r}:\n{log[-3000:]}"


@pytest.mark.parametrize("notebook", NOTEBOOKS)
def test_a_notebook_opens_clean_without_the_unsaved_marker(student_lab, page, notebook):
    open_notebook(page, student_lab, notebook, f"clean-{notebook[:2]}")
    page.wait_for_timeout(1500)  # the kernel's metadata arrives after the idle status
    tabs = page.locator(".lm-DockPanel-tabBar .lm-TabBar-tab")
    assert tabs.count() == 1
    assert "jp-mod-dirty" not in (tabs.first.get_attribute("class") or ""), f"{notebook} opens marked unsaved"


def test_validate_passes_notebook_02_filled_with_a_correct_jacobian(student_lab, page):
    notebook = "02_jacobian.ipynb"
    panel = open_notebook(page, student_lab, notebook, "filled-02")
    set_cell_source(
        page, panel, cell_index(notebook, "nb02_compute_jacobian"), solution_source(notebook, "nb02_compute_jacobian")
    )
    save(page)
    run_all(page, panel)
    screenshot(page, "student-lab-02-filled-run-all")
    errors = panel.locator(".jp-OutputArea-output[data-mime-type='application/vnd.jupyter.stderr']").all_inner_texts()
    assert not any("Error" in text for text in errors), errors
    result = validate(page, panel)
    screenshot(page, "student-lab-02-filled-validate")
    assert "Success! Your notebook passes all the tests." in result, result


def notebook_01_has_a_graded_cell() -> bool:
    cells = nbformat.read(RELEASE / "01_force_sensing.ipynb", as_version=4).cells
    return any(cell.metadata.get("nbgrader", {}).get("grade") for cell in cells)


@pytest.mark.xfail(
    not notebook_01_has_a_graded_cell(),
    reason="notebook 01's own graded cell comes with the grading-validity issue: until then Validate passes it",
    strict=True,
)
def test_validate_reports_a_failure_on_the_untouched_notebook_01(student_lab, page):
    panel = open_notebook(page, student_lab, "01_force_sensing.ipynb", "untouched-01")
    result = validate(page, panel)
    screenshot(page, "student-lab-01-untouched-validate")
    assert "Success" not in result, result
    assert "failed" in result.lower() or "error" in result.lower(), result
