"""JupyterLab in a real browser for the tests: Debian's chromium driven by Playwright (from PyPI).

No browser is downloaded: Playwright launches the system's ``chromium``
(``apt-get install chromium``; ``.ci/run`` installs it). Where there is none,
the browser tests are skipped, saying so. Screenshots go to
``tests/screenshots/`` (README: "Browser tests").
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest

SCREENSHOTS = Path(__file__).resolve().parent / "screenshots"
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]
SERVER_START_SECONDS = 90.0  # [s] JupyterLab's start on a loaded 2-core machine (about 10 s alone)
UI_SECONDS = 180.0  # [s] for one UI step (a page, a dialog) to appear, on a loaded 2-core machine
KERNEL_IDLE = "| Idle"  # the status bar's kernel item once the kernel has started: "Python 3 (ipykernel) | Idle"
RUN_SECONDS = 300.0  # [s] for Run All of one notebook, or a Validate


def chromium_path() -> str | None:
    for candidate in (os.environ.get("FORCELAB_CHROMIUM"), shutil.which("chromium"), "/usr/bin/chromium"):
        if candidate and Path(candidate).is_file():
            return candidate
    return None


def launch_browser(playwright):
    executable = chromium_path()
    if executable is None:
        pytest.skip("no chromium installed (Debian/Ubuntu: apt-get install chromium; .ci/run installs it)")
    return playwright.chromium.launch(executable_path=executable, args=CHROMIUM_FLAGS)


def free_port() -> int:
    with contextlib.closing(socket.socket()) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class LabServer:
    """A JupyterLab server process on 127.0.0.1 with a token; :meth:`stop` ends it and its kernels."""

    def __init__(self, command: list[str], cwd: Path, env: dict, log: Path):
        self.port, self.token = free_port(), secrets.token_hex(16)
        self.log = log
        command = [
            *command,
            "--no-browser",
            f"--port={self.port}",
            "--ServerApp.ip=127.0.0.1",
            f"--IdentityProvider.token={self.token}",
            "--ServerApp.port_retries=0",
        ]
        if os.geteuid() == 0:
            command.append("--allow-root")
        self.handle = open(log, "w")  # noqa: SIM115 - closed in stop()
        self.process = subprocess.Popen(
            command, cwd=cwd, env=env, stdout=self.handle, stderr=subprocess.STDOUT, start_new_session=True
        )
        deadline = time.monotonic() + SERVER_START_SECONDS
        while True:
            if self.process.poll() is not None:
                raise RuntimeError(f"JupyterLab exited ({self.process.returncode}):\n{log.read_text()[-3000:]}")
            try:
                with urllib.request.urlopen(f"{self.url}/api/status?token={self.token}", timeout=5):
                    break
            except OSError:
                if time.monotonic() > deadline:
                    self.stop()
                    raise RuntimeError(f"JupyterLab did not start in {SERVER_START_SECONDS:g} s") from None
                time.sleep(0.5)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def page_url(self, path: str) -> str:
        separator = "&" if "?" in path else "?"
        return f"{self.url}{path}{separator}token={self.token}"

    def log_text(self) -> str:
        self.handle.flush()
        return self.log.read_text(errors="replace")

    def stop(self) -> None:
        if self.process.poll() is None:
            os.killpg(self.process.pid, 15)  # the server's own process group: it and its kernels
            try:
                self.process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(self.process.pid, 9)
                self.process.wait()
        self.handle.close()


def open_notebook(page, server: LabServer, notebook: str, workspace: str):
    """Open ``notebook`` in a fresh workspace and wait for its kernel; returns the visible notebook panel."""
    page.goto(server.page_url(f"/lab/workspaces/{workspace}/tree/{notebook}?reset"))
    panel = page.locator(".jp-NotebookPanel:visible")
    panel.locator(".jp-Cell").first.wait_for(timeout=UI_SECONDS * 1000)
    page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").first.wait_for(timeout=UI_SECONDS * 1000)
    # the toolbar's indicator reads idle before any kernel is there: the status bar says when the kernel is
    page.locator(".jp-StatusBar-Widget", has_text=KERNEL_IDLE).first.wait_for(timeout=UI_SECONDS * 1000)
    return panel


def screenshot(page, name: str) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=False)
    return path


def run_all(page, panel) -> None:
    """Run > Run All Cells, then wait until no cell is queued or running."""
    page.locator(".lm-MenuBar-item", has_text="Run").first.click()
    page.locator(".lm-Menu-item", has_text="Run All Cells").first.click()
    deadline = time.monotonic() + RUN_SECONDS
    time.sleep(1.0)
    while time.monotonic() < deadline:
        busy = panel.locator(".jp-InputArea-prompt", has_text="[*]").count()
        idle = page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").count()
        if not busy and idle:
            return
        time.sleep(0.5)
    raise AssertionError(f"Run All did not finish in {RUN_SECONDS:g} s")


def validate(page, panel) -> str:
    """Click Validate and return the text of its dialog once the spinner is gone (the dialog stays open)."""
    panel.locator(".jp-Toolbar .validate-button").first.click()
    dialog = page.locator(".jp-Dialog")
    dialog.first.wait_for(timeout=UI_SECONDS * 1000)
    deadline = time.monotonic() + RUN_SECONDS
    while time.monotonic() < deadline:
        text = dialog.first.inner_text()
        if text.strip() and not dialog.locator(".jp-Spinner, .nbgrader-spinner, .fa-spinner").count():
            if "Validating" not in text or "Success" in text or "failed" in text.lower():
                return text
        time.sleep(0.5)
    raise AssertionError(f"Validate gave no result in {RUN_SECONDS:g} s: {dialog.first.inner_text()!r}")


def set_cell_source(page, panel, index: int, text: str) -> None:
    """Type ``text`` into cell ``index`` in place of its source, as a student pasting their code would."""
    cell = panel.locator(".jp-Notebook .jp-Cell").nth(index)
    cell.scroll_into_view_if_needed()
    editor = cell.locator(".cm-content").first
    editor.click()
    page.keyboard.press("Control+a")
    page.keyboard.insert_text(text)
    page.keyboard.press("Escape")  # command mode


def save(page) -> None:
    page.keyboard.press("Control+s")
    page.locator(".lm-TabBar-tab.jp-mod-current.jp-mod-dirty").wait_for(state="detached", timeout=UI_SECONDS * 1000)
