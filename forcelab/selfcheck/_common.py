"""What every self-check module shares: running named checks and reporting them."""

from __future__ import annotations

import traceback
from collections.abc import Callable

import numpy as np

from forcelab.messages import NOT_IMPLEMENTED, SAVE_FIRST, warn_if_unsaved


class SelfCheckFailed(AssertionError):
    """At least one public self-check failed (the message lists which and why).

    In a notebook it shows as its one line (the failed checks are listed above it), not as a traceback.
    """

    def _render_traceback_(self) -> list[str]:  # IPython shows this instead of the traceback
        return [f"{type(self).__name__}: {self}"]


class NotImplementedYet(SelfCheckFailed, NotImplementedError):
    """The checks failed only because the code they call is still the stub."""


def stop_if_not_implemented(call, what: str) -> None:
    """Raise NotImplementedError at once if ``call()`` does (a stub): no list of failed checks for empty code.

    Any other outcome, error or not, is left to the checks to report.
    """
    try:
        call()
    except NotImplementedError:
        raise NotImplementedYet(
            f"{what} is {NOT_IMPLEMENTED}: write it in its cell above, run that cell, then run this one again"
        ) from None
    except Exception:  # noqa: BLE001 - the checks themselves report it
        pass


class Report:
    """Collects check results; :meth:`finish` prints them and raises if any failed."""

    def __init__(self, title: str):
        self.title = title
        self.lines: list[tuple[bool, str, str]] = []

    def check(self, name: str, condition: bool, message: str = "") -> bool:
        self.lines.append((bool(condition), name, message))
        return bool(condition)

    def run(self, name: str, function: Callable[[], tuple[bool, str]]) -> bool:
        """Run ``function() -> (ok, message)``; an exception is a failure with its last line as the reason."""
        try:
            ok, message = function()
        except NotImplementedError:
            ok, message = False, f"{NOT_IMPLEMENTED} (the stub still raises NotImplementedError)"
        except Exception as error:  # noqa: BLE001 - a student's bug must become a readable line
            last = traceback.format_exception_only(type(error), error)[-1].strip()
            ok, message = False, f"raised {last}"
        return self.check(name, ok, message)

    def finish(self) -> None:
        """Print the results (one line when everything still waits for a stub) and raise if any check failed.

        It also says when the saved notebooks differ from what this kernel ran (:data:`SAVE_FIRST`):
        the self-checks test the code in the kernel, the grader the saved file.
        """
        failed = [(name, message) for ok, name, message in self.lines if not ok]
        if failed and all(message.startswith(NOT_IMPLEMENTED) for _, message in failed):
            raise NotImplementedYet(
                f"the code these checks call is {NOT_IMPLEMENTED} (a stub still raises NotImplementedError): write "
                "it, run its cell, then run this one again. Waiting: " + "; ".join(name for name, _ in failed)
            )
        print(self.title)
        for ok, name, message in self.lines:
            mark = "PASS" if ok else "FAIL"
            print(f"  [{mark}] {name}" + (f": {message}" if message else ""))
        if not any(SAVE_FIRST in message for _, _, message in self.lines):
            warn_if_unsaved()
        if failed:
            names = ", ".join(name for name, _ in failed)
            raise SelfCheckFailed(f"{len(failed)} of {len(self.lines)} self-checks failed: {names}")
        print(f"  all {len(self.lines)} self-checks passed")


def as_float_array(value, shape: tuple[int, ...], what: str) -> np.ndarray:
    """``value`` as a finite float array of ``shape``; a ValueError that says what is wrong otherwise."""
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{what} has shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{what} contains NaN or inf")
    return array
