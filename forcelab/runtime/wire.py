"""Messages between the grader and the process that runs a student's code.

A message is a 4-byte big-endian length and a JSON document; numpy arrays
travel as ``{"__ndarray__": [dtype, shape, base64]}`` of float64/int64 data.
Nothing is pickled: a message is data, and decoding it cannot run code.
"""

from __future__ import annotations

import base64
import json
import os
import select
import struct
import time

import numpy as np

MAX_MESSAGE_BYTES = 256 * 1024 * 1024  # [B] a larger message is refused (a flood, not data)
_ALLOWED_DTYPES = {"float64", "int64", "bool"}


class WireError(RuntimeError):
    """The other side sent something that is not a message, or went away."""


class WireTimeout(WireError):
    """No message arrived before the deadline."""


def _default(value):
    if isinstance(value, np.ndarray):
        array = value
        if array.dtype.kind == "f":
            array = array.astype(np.float64)
        elif array.dtype.kind in "iu":
            array = array.astype(np.int64)
        elif array.dtype.kind == "b":
            array = array.astype(bool)
        else:
            raise TypeError(f"cannot send an array of dtype {array.dtype}")
        data = base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")
        return {"__ndarray__": [str(array.dtype), list(array.shape), data]}
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    raise TypeError(f"cannot send a {type(value).__name__}")


def _object_hook(obj: dict):
    if "__ndarray__" in obj and len(obj) == 1:
        dtype, shape, data = obj["__ndarray__"]
        if dtype not in _ALLOWED_DTYPES:
            raise WireError(f"array dtype {dtype!r} is not allowed")
        array = np.frombuffer(base64.b64decode(data), dtype=dtype)
        return array.reshape([int(n) for n in shape]).copy()
    return obj


def encode(message) -> bytes:
    body = json.dumps(message, default=_default, allow_nan=True).encode("utf-8")
    return struct.pack(">I", len(body)) + body


def decode(body: bytes):
    try:
        return json.loads(body.decode("utf-8"), object_hook=_object_hook)
    except (UnicodeDecodeError, json.JSONDecodeError, ValueError, TypeError, RecursionError) as error:
        raise WireError(f"not a message: {type(error).__name__}") from None


def send(fd: int, message, deadline: float | None = None) -> None:
    """Write a message; with a ``deadline`` (time.monotonic) a reader that stops reading cannot block us."""
    data = memoryview(encode(message))
    while data:
        if deadline is not None:
            wait = deadline - time.monotonic()
            ready = select.select([], [fd], [], max(0.0, wait))[1] if wait > 0 else []
            if not ready:
                raise WireTimeout("timed out writing")
        try:
            written = os.write(fd, data[: 1 << 16] if deadline is not None else data)
        except BlockingIOError:  # a non-blocking fd whose pipe is full: wait for room again
            continue
        data = data[written:]


def _read_exactly(fd: int, size: int, deadline: float | None) -> bytes:
    chunks, remaining = [], size
    while remaining:
        if deadline is not None:
            wait = deadline - time.monotonic()
            if wait <= 0:
                raise WireTimeout("timed out")
            ready, _, _ = select.select([fd], [], [], wait)
            if not ready:
                raise WireTimeout("timed out")
        chunk = os.read(fd, min(remaining, 1 << 20))
        if not chunk:
            raise WireError("the other side closed the connection")
        chunks.append(chunk)
        remaining -= len(chunk)
    return b"".join(chunks)


def recv(fd: int, timeout: float | None = None):
    """The next message from ``fd``; :class:`WireTimeout` after ``timeout`` [s]."""
    deadline = None if timeout is None else time.monotonic() + timeout
    (size,) = struct.unpack(">I", _read_exactly(fd, 4, deadline))
    if size > MAX_MESSAGE_BYTES:
        raise WireError(f"message of {size} bytes refused")
    return decode(_read_exactly(fd, size, deadline))


class SeenValues:
    """Attribute values as the other side of the pipe last had them: what changed since is what travels.

    Both sides of a stand-in ForceController keep one (the student's process, the grader's reference),
    so that only the attributes one side changed are sent to the other.
    """

    def __init__(self):
        self._seen: dict = {}

    def changed(self, values: dict) -> dict:
        """The entries of ``values`` new or different since last seen; they count as seen from now on."""
        out = {}
        for name, value in values.items():
            if name not in self._seen or not _same_value(value, self._seen[name]):
                out[name] = value
                self.note(name, value)
        return out

    def note(self, name: str, value) -> None:
        """``value`` of ``name`` is what the other side has now (an array copied: its owner may change it)."""
        self._seen[name] = value.copy() if isinstance(value, np.ndarray) else value


def _same_value(a, b) -> bool:
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and np.array_equal(a, b)
    try:
        return type(a) is type(b) and bool(a == b)
    except Exception:  # noqa: BLE001 - an object whose == misbehaves is simply sent again
        return False
