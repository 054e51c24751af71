"""nbgrader's gradebook may live in a PostgreSQL server: a SQLAlchemy URL in nbgrader_config.py is all it takes.

A throwaway PostgreSQL server (initdb in a temporary folder, a Unix socket,
no TCP) holds the gradebook of a one-student course; `forcelab autograde`
records the reference submission's 100 points in it. Skipped where no
PostgreSQL server is installed (.ci/run installs one).
"""

from __future__ import annotations

import os
import pwd
import shutil
import subprocess
import tempfile
from pathlib import Path

import nbformat
import pytest

from grader import course

pytestmark = pytest.mark.slow


def _server_bin(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    for base in sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True):
        if (base / name).exists():
            return str(base / name)
    return None


@pytest.fixture(scope="module")
def postgres():
    initdb, pg_ctl = _server_bin("initdb"), _server_bin("pg_ctl")
    if not (initdb and pg_ctl):
        pytest.skip("no PostgreSQL server installed (apt-get install postgresql)")
    pytest.importorskip("psycopg2")
    root = Path(tempfile.mkdtemp(prefix="forcelab-postgres-"))  # not pytest's tmp_path: the server's user must enter
    data, socket_dir = root / "data", root / "socket"
    socket_dir.mkdir()
    prefix: list[str] = []
    if os.geteuid() == 0:  # the server refuses to run as root
        try:
            user = pwd.getpwnam("postgres")
        except KeyError:
            pytest.skip("running as root and there is no postgres user to run the server")
        for path in (root, socket_dir):
            os.chown(path, user.pw_uid, user.pw_gid)
        prefix = ["runuser", "-u", "postgres", "--"]
    subprocess.run(
        [*prefix, initdb, "-D", str(data), "-U", "forcelab", "--auth=trust"], check=True, capture_output=True
    )
    options = f"-c listen_addresses='' -c unix_socket_directories={socket_dir} -c fsync=off"
    subprocess.run(
        [*prefix, pg_ctl, "-D", str(data), "-o", options, "-w", "-l", str(root / "log"), "start"],
        check=True,
        capture_output=True,
    )
    try:
        import psycopg2

        connection = psycopg2.connect(dbname="postgres", user="forcelab", host=str(socket_dir))
        connection.autocommit = True
        connection.cursor().execute("CREATE DATABASE gradebook")
        connection.close()
        yield f"postgresql+psycopg2://forcelab@/gradebook?host={socket_dir}"
    finally:
        subprocess.run([*prefix, pg_ctl, "-D", str(data), "-m", "immediate", "stop"], capture_output=True)
        shutil.rmtree(root, ignore_errors=True)


def test_autograde_records_the_grades_in_a_postgresql_gradebook(postgres, tmp_path):
    course_root = tmp_path / "course"
    (course_root / "source").mkdir(parents=True)
    shutil.copytree(course.COURSE_ROOT / "source" / course.ASSIGNMENT, course_root / "source" / course.ASSIGNMENT)
    config = (course.COURSE_ROOT / course.CONFIG_FILE).read_text()
    (course_root / course.CONFIG_FILE).write_text(config + f"\nc.CourseDirectory.db_url = {postgres!r}\n")
    course.release(course_root)
    submitted = course_root / "submitted" / "ada" / course.ASSIGNMENT
    submitted.mkdir(parents=True)
    for name, notebook in course.student_notebooks(course_root, course.ASSIGNMENT).items():
        nbformat.write(notebook, submitted / name)
    (submitted / "timestamp.txt").write_text("2026-12-14 09:00:00.000000 UTC")

    course.autograde(course_root, jobs=1, feedback=False, export_grades=False, log=lambda *_: None)

    assert not (course_root / "gradebook.db").exists(), "the grades went to SQLite, not to the server"
    from nbgrader.api import Gradebook

    with Gradebook(postgres) as gradebook:
        submission = gradebook.find_submission(course.ASSIGNMENT, "ada")
        assert submission.score == pytest.approx(100.0)
        scores = {
            grade.name: grade.score
            for notebook in submission.notebooks
            for grade in notebook.grades
            if grade.name.startswith("autograder_")
        }
    assert scores == {
        "autograder_jacobian": 15.0,
        "autograder_impedance": 25.0,
        "autograder_force_sensing": 4.0,
        "autograder_force_control": 21.0,
        "autograder_surface_following": 20.0,
        "autograder_analysis": 15.0,
    }
