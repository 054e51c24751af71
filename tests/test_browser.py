"""The lab as students and instructors meet it: JupyterLab in headless chromium, end to end.

One student JupyterLab (``forcelab-lab`` of the student bundle, installed alone in a fresh venv) serves
every student test; screenshots of each step go to ``tests/screenshots/``. Skipped, with the reason,
where no chromium is installed.
"""

from __future__ import annotations

import dataclasses
import getpass
import os
import shutil
import sys
from pathlib import Path

import nbformat
import pytest
from browser import (
    RUN_SECONDS,
    UI_SECONDS,
    LabServer,
    launch_browser,
    open_notebook,
    run_all,
    save,
    screenshot,
    set_cell_source,
    validate,
)

from forcelab import manifest
from forcelab.export import NOTEBOOKS
from forcelab.messages import SAVE_FIRST
from grader import course
from grader.example_class import EXCHANGE, release_through_exchange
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


def test_answers_typed_in_06_but_not_saved_get_the_save_message(student_lab, page):
    notebook = "06_analysis.ipynb"
    panel = open_notebook(page, student_lab, notebook, "unsaved-06")
    answers, autograder = cell_index(notebook, "nb06_answers"), cell_index(notebook, "autograder_analysis")
    assert autograder == answers + 1, "the autograder cell follows the answers cell"
    set_cell_source(page, panel, answers, solution_source(notebook, "nb06_answers"))
    page.keyboard.press("Shift+Enter")  # runs the answers cell, selects the autograder cell
    page.keyboard.press("Shift+Enter")  # runs the autograder cell: the public checks of the saved answers
    output = panel.locator(".jp-Notebook .jp-Cell").nth(autograder).locator(".jp-OutputArea")
    output.get_by_text(SAVE_FIRST, exact=False).first.wait_for(timeout=RUN_SECONDS * 1000)
    screenshot(page, "student-lab-06-answers-not-saved")
    text = output.inner_text()
    assert "does not assign ANSWERS" not in text.split(SAVE_FIRST)[0], text
    assert page.locator(".lm-TabBar-tab.jp-mod-current.jp-mod-dirty").count() == 1  # it was indeed not saved


# -- the instructor's JupyterLab ----------------------------------------------------------------


@pytest.fixture(scope="session")
def example_course(tmp_path_factory):
    """A course with one student who submitted the reference through nbgrader's exchange, collected, not graded."""
    root = tmp_path_factory.mktemp("instructor") / "course"
    return course.make_example_class(root, {STUDENT: {}}, ASSIGNMENT, log=lambda _: None)


@pytest.fixture(scope="session")
def instructor_lab(example_course, browser):
    """Plain JupyterLab (every nbgrader tool) on the course root, as the instructor runs it."""
    environment = {k: v for k, v in os.environ.items() if not k.startswith("JUPYTER")}
    environment["PATH"] = str(Path(sys.executable).parent) + os.pathsep + environment.get("PATH", "")
    environment["HOME"] = str(example_course.parent)  # the instructor's own Jupyter settings, not this machine's
    server = LabServer(
        [sys.executable, "-m", "jupyterlab", f"--ServerApp.root_dir={example_course}"],
        cwd=example_course,
        env=environment,
        log=example_course.parent / "instructor-lab.log",
    )
    yield server
    server.stop()


STUDENT = "ada"
AUTOGRADE_SECONDS = 600.0  # [s] one submission's physics grading and nbgrader autograde, on a busy machine


def test_formgrader_autogrades_a_submission_with_the_forcelab_grader(instructor_lab, example_course, page):
    page.goto(instructor_lab.page_url("/lab/workspaces/formgrader?reset"))
    page.locator(".lm-MenuBar-item", has_text="Nbgrader").first.click(timeout=UI_SECONDS * 1000)
    items = page.locator(".lm-Menu-item:visible .lm-Menu-itemLabel").all_inner_texts()
    assert "Formgrader" in items, f"the instructor's Nbgrader menu has no Formgrader: {items}"
    page.locator(".lm-Menu-item", has_text="Formgrader").first.click()
    page.frame_locator("iframe").locator("text=Manage Assignments").first.wait_for(timeout=UI_SECONDS * 1000)
    screenshot(page, "instructor-lab-formgrader")
    # Formgrader's page of the assignment's submissions (the one its "# submissions" link opens)
    page.goto(instructor_lab.page_url(f"/formgrader/manage_submissions/{ASSIGNMENT}"))
    row = page.locator("tr", has_text=STUDENT)
    row.locator("text=needs autograding").wait_for(timeout=UI_SECONDS * 1000)
    row.locator(".autograde a").click()
    modal = page.locator("#success-modal, #error-modal")
    modal.first.wait_for(timeout=AUTOGRADE_SECONDS * 1000)
    screenshot(page, "instructor-formgrader-autograded")
    assert page.locator("#success-modal").count() == 1, modal.first.inner_text()
    page.locator("#success-modal button", has_text="OK").first.click()
    row.locator("text=100 / 100").wait_for(timeout=UI_SECONDS * 1000)  # the physics grade of the reference
    # the force criterion's own cell in 04 and its sensing share's cell in 01 carry the reference's full marks
    force = manifest.LAB07.criterion("force_control")
    cells = [(force.notebook, force.autograder_cell, force.title, force.cell_points)]
    cells += [(share.notebook, share.autograder_cell, share.title, share.points) for share in force.shares]
    for notebook, grade_id, title, points in cells:
        autograded = example_course / "autograded" / STUDENT / ASSIGNMENT / notebook
        cell = next(
            cell
            for cell in nbformat.read(autograded, as_version=4).cells
            if cell.metadata.get("nbgrader", {}).get("grade_id") == grade_id
        )
        text = "".join(output.get("data", {}).get("text/plain", "") for output in cell.outputs)
        expected = f"ForceLab grader: {title}: {points:g} / {points:g}"
        assert expected in text, f"{notebook}: no ForceLab grade {expected!r} in the cell: {text[:500]!r}"


def test_feedback_read_offline_shows_typeset_math(example_course, browser):
    """nbgrader generate_feedback through the course's config (what Formgrader's feedback button runs)."""
    if not (example_course / "autograded" / STUDENT).is_dir():
        course.autograde(example_course, ASSIGNMENT, jobs=1, feedback=False, export_grades=False, log=lambda _: None)
    course.nbgrader(example_course, "generate_feedback", ASSIGNMENT, f"--student={STUDENT}", "--force")
    feedback = example_course / "feedback" / STUDENT / ASSIGNMENT / "04_force_control.html"
    offline = browser.new_context(viewport={"width": 1400, "height": 900}, offline=True)
    try:
        reader = offline.new_page()
        reader.goto(feedback.as_uri())
        reader.locator("math").first.wait_for(timeout=UI_SECONDS * 1000)
        block = reader.locator("math[display='block']").first
        block.scroll_into_view_if_needed()
        screenshot(reader, "feedback-04-offline-math")
        body = reader.locator("body").inner_text()
        assert "$$" not in body, "raw LaTeX is visible in the feedback"
        assert "\\mathrm" not in body and "\\mathbf" not in body, "raw LaTeX is visible in the feedback"
        assert reader.locator("math").count() > 10
        assert block.bounding_box()["height"] > 10, "the displayed formula is not laid out"
    finally:
        offline.close()


# -- the student's JupyterLab on a course with an nbgrader exchange -------------------------------------------

STUDENT_NBGRADER_CONFIG = """\
# what a course gives its students: where its nbgrader exchange is
c = get_config()  # noqa: F821
c.Exchange.root = {exchange!r}
"""


@pytest.fixture(scope="session")
def exchange_course(tmp_path_factory):
    """A course whose instructor released the lab into its own nbgrader exchange (nbgrader release_assignment)."""
    return release_through_exchange(tmp_path_factory.mktemp("exchange") / "course", ASSIGNMENT, log=lambda _: None)


@pytest.fixture(scope="session")
def course_student_lab(student_environment, exchange_course, browser):
    """The student JupyterLab of the bundle (``forcelab-lab``) for a student of that course.

    The student's own account (a home of its own) has the course's exchange in its Jupyter
    config (``~/.jupyter/nbgrader_config.py``) and an empty working folder.
    """
    student = dataclasses.replace(student_environment, home=student_environment.home.parent / "course-student")
    (student.home / ".jupyter").mkdir(parents=True)
    exchange = exchange_course / EXCHANGE
    (student.home / ".jupyter" / "nbgrader_config.py").write_text(
        STUDENT_NBGRADER_CONFIG.format(exchange=str(exchange))
    )
    work = student.home / "work"
    work.mkdir()
    server = LabServer(
        [str(student.venv / "bin" / "forcelab-lab"), str(work)],
        cwd=work,
        env=student.environment(),
        log=student.home / "student-lab.log",
    )
    server.folder = work
    yield server
    server.stop()


def no_error_shown(page) -> None:
    body = page.locator("body").inner_text()
    for error in ("Error fetching courses", "exchange directory", "Traceback", "Invalid Submission"):
        assert error not in body, f"the student lab shows {error!r}"
    assert page.locator(".jp-Dialog").count() == 0, page.locator(".jp-Dialog").all_inner_texts()


def test_the_assignment_list_fetches_and_submits_the_lab_through_the_courses_exchange(
    course_student_lab, exchange_course, page
):
    """The instructor released the lab; the student's Assignment List lists it, fetches it and submits it."""
    page.goto(course_student_lab.page_url("/lab/workspaces/assignments?reset"))
    page.locator(".lm-MenuBar-item", has_text="Nbgrader").first.click(timeout=UI_SECONDS * 1000)
    items = page.locator(".lm-Menu-item:visible .lm-Menu-itemLabel").all_inner_texts()
    assert "Assignment List" in items, f"the student's Nbgrader menu has no Assignment List: {items}"
    for tool in ("Formgrader", "Create Assignment", "Course List"):
        assert tool not in items, f"the student's Nbgrader menu has the instructor's {tool}: {items}"
    page.locator(".lm-Menu-item", has_text="Assignment List").first.click()

    released = page.locator("#released_assignments_list .list_item", has_text=ASSIGNMENT)
    released.first.wait_for(timeout=UI_SECONDS * 1000)
    screenshot(page, "student-lab-assignment-list-released")
    no_error_shown(page)
    released.locator("button", has_text="Fetch").first.click()

    fetched = page.locator("#fetched_assignments_list .list_item", has_text=ASSIGNMENT)
    fetched.first.wait_for(timeout=UI_SECONDS * 1000)
    screenshot(page, "student-lab-assignment-list-fetched")
    no_error_shown(page)
    work = course_student_lab.folder / ASSIGNMENT
    assert sorted(p.name for p in work.glob("*.ipynb")) == sorted(NOTEBOOKS), "the fetch did not bring the notebooks"

    fetched.locator("button", has_text="Submit").first.click()
    submitted = page.locator("#submitted_assignments_list .list_item", has_text=ASSIGNMENT)
    submitted.first.wait_for(timeout=UI_SECONDS * 1000)
    screenshot(page, "student-lab-assignment-list-submitted")
    no_error_shown(page)

    course.nbgrader(exchange_course, "collect", ASSIGNMENT)  # the instructor collects it
    collected = exchange_course / "submitted" / getpass.getuser() / ASSIGNMENT
    assert sorted(p.name for p in collected.glob("*.ipynb")) == sorted(NOTEBOOKS), f"nothing collected: {collected}"
    log = course_student_lab.log_text()
    for error in ("ExchangeError", "Traceback", "No nbgrader_config.py file found", "formgrader"):
        assert error not in log, f"the student lab's server log has {error!r}:\n{log[-3000:]}"


def test_a_fetched_notebook_opens_clean_with_validate(course_student_lab, page):
    """A notebook fetched through the Assignment List opens like a bundle's: no unsaved marker, a Validate button."""
    notebook = f"{ASSIGNMENT}/02_jacobian.ipynb"
    if not (course_student_lab.folder / notebook).is_file():
        pytest.skip("the lab was not fetched (see the Assignment List test above)")
    panel = open_notebook(page, course_student_lab, notebook, "fetched-02")
    page.wait_for_timeout(1500)  # the kernel's metadata arrives after the idle status
    screenshot(page, "student-lab-fetched-02-opened")
    assert panel.locator(".jp-Toolbar .validate-button").count() == 1, "no Validate button in the notebook toolbar"
    tabs = page.locator(".lm-DockPanel-tabBar .lm-TabBar-tab")
    assert "jp-mod-dirty" not in (tabs.first.get_attribute("class") or ""), f"{notebook} opens marked unsaved"
