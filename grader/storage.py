"""Writing a run's files so that no interrupt or full disk leaves half of one.

:func:`write_atomically` writes a temporary file beside the target, flushes
it to disk and renames it over the target. A run killed at any moment leaves
the old file or the new one. A full disk raises :class:`StorageFull`, which
names the folder, and leaves no temporary file behind.
"""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from pathlib import Path

TEMPORARY_SUFFIX = ".tmp"
FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
# how the programs a run calls (nbgrader, SQLite) say the disk is full
FULL_MESSAGES = ("No space left on device", "Disk quota exceeded", "database or disk is full")
_UMASK = os.umask(0o022)  # read once (it can only be read by setting it), and put back at once
os.umask(_UMASK)


class StorageFull(RuntimeError):
    """No space left in a folder the run writes to (the message names it; nothing already written was lost)."""

    def __init__(self, folder: str | Path, detail: str = ""):
        self.folder = str(folder)
        super().__init__(
            f"no space left in {self.folder}{f' ({detail})' if detail else ''}: free some space there, then run "
            "the same command again (everything graded so far is kept)"
        )

    def __reduce__(self):  # raised in a worker process, read in the run's process
        return (StorageFull, (self.folder,))


def is_full(error: BaseException | str) -> bool:
    """Is this error (or a program's error output) a full disk?"""
    if isinstance(error, OSError):
        return error.errno in FULL_ERRNOS
    return any(text in str(error) for text in FULL_MESSAGES)


def write_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half a file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    temporary = None
    try:
        handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX)
        os.fchmod(handle, 0o666 & ~_UMASK)  # as an ordinary write would make it (mkstemp makes it private)
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
        temporary = None
    except OSError as error:
        if is_full(error):
            raise StorageFull(path.parent) from None
        raise
    finally:
        if temporary is not None:
            with contextlib.suppress(OSError):
                os.unlink(temporary)
    return path


def remove_temporaries(folder: str | Path) -> list[Path]:
    """Delete the temporary files a killed writer left in ``folder`` (call it while no writer runs)."""
    removed = []
    for path in Path(folder).glob(f".*{TEMPORARY_SUFFIX}") if Path(folder).is_dir() else ():
        with contextlib.suppress(OSError):
            path.unlink()
            removed.append(path)
    return removed
