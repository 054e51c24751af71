"""Confining the process that runs a student's code (Linux): what it may read, write, start and signal.

Applied by :mod:`forcelab.runtime.harness` after it has imported what it needs and
before it runs any student code; inherited by anything that process starts.

* **Landlock** (Linux >= 5.13): the process may read only the Python
  installation, the ``forcelab`` package and the scene assets, and the system
  libraries; it may write only in its scratch folder. The reference solutions,
  the grader's checks, the course directory and other students' files are out
  of reach. With Landlock ABI >= 4 it may not open or accept TCP connections,
  and with ABI >= 6 it may not signal processes outside itself (the grader).
* **seccomp**: no new processes (fork, vfork, clone without CLONE_THREAD,
  clone3), no kill/tkill/tgkill and no ptrace, so nothing is left behind and
  nothing else is touched; no changes to any file's metadata (chmod, chown,
  utimes, extended attributes: Landlock does not cover them) and no sockets.
* ``/proc`` is readable only for the process itself (and the machine-wide
  cpuinfo, meminfo, stat): not the grader's environment or command line.

Both need no privileges. :func:`confine` returns what it could apply; the
grader reports a weaker confinement in its notes rather than refusing to grade.
"""

from __future__ import annotations

import ctypes
import errno
import os
import platform
import struct
import sys

_libc = ctypes.CDLL(None, use_errno=True)

# --- Landlock (include/uapi/linux/landlock.h) ---------------------------------
_SYSCALLS = {
    "x86_64": {"landlock_create_ruleset": 444, "landlock_add_rule": 445, "landlock_restrict_self": 446},
    "aarch64": {"landlock_create_ruleset": 444, "landlock_add_rule": 445, "landlock_restrict_self": 446},
}
_LANDLOCK_CREATE_RULESET_VERSION = 1
_RULE_PATH_BENEATH = 1
_FS = {
    "EXECUTE": 1 << 0,
    "WRITE_FILE": 1 << 1,
    "READ_FILE": 1 << 2,
    "READ_DIR": 1 << 3,
    "REMOVE_DIR": 1 << 4,
    "REMOVE_FILE": 1 << 5,
    "MAKE_CHAR": 1 << 6,
    "MAKE_DIR": 1 << 7,
    "MAKE_REG": 1 << 8,
    "MAKE_SOCK": 1 << 9,
    "MAKE_FIFO": 1 << 10,
    "MAKE_BLOCK": 1 << 11,
    "MAKE_SYM": 1 << 12,
    "REFER": 1 << 13,
    "TRUNCATE": 1 << 14,
    "IOCTL_DEV": 1 << 15,
}
_FS_BY_ABI = {1: (1 << 13) - 1, 2: (1 << 14) - 1, 3: (1 << 15) - 1, 5: (1 << 16) - 1}
_NET_TCP = (1 << 0) | (1 << 1)  # BIND_TCP | CONNECT_TCP (ABI >= 4)
_SCOPE = (1 << 0) | (1 << 1)  # ABSTRACT_UNIX_SOCKET | SIGNAL (ABI >= 6)
_READ = _FS["EXECUTE"] | _FS["READ_FILE"] | _FS["READ_DIR"]
_O_PATH = getattr(os, "O_PATH", 0o10000000)

# --- seccomp (include/uapi/linux/seccomp.h, filter.h) --------------------------
_PR_SET_NO_NEW_PRIVS, _PR_SET_SECCOMP, _SECCOMP_MODE_FILTER = 38, 22, 2
_RET_ALLOW, _RET_ERRNO = 0x7FFF0000, 0x00050000
_LD_W_ABS, _JEQ_K, _JGE_K, _JSET_K, _RET_K = 0x20, 0x15, 0x35, 0x45, 0x06
_CLONE_THREAD = 0x00010000
_ARCH = {  # audit arch, then syscall numbers (None: the syscall does not exist there)
    "x86_64": (
        0xC000003E,
        {"fork": 57, "vfork": 58, "clone": 56, "clone3": 435, "kill": 62, "tkill": 200, "tgkill": 234, "ptrace": 101},
    ),
    "aarch64": (
        0xC00000B7,
        {
            "fork": None,
            "vfork": None,
            "clone": 220,
            "clone3": 435,
            "kill": 129,
            "tkill": 130,
            "tgkill": 131,
            "ptrace": 117,
        },
    ),
}
# Denied outright: a file's metadata (Landlock does not cover it: mode, owner, times, extended attributes)
# and network sockets (Landlock covers TCP only).
_DENIED = {
    "x86_64": {
        "chmod": 90,
        "fchmod": 91,
        "fchmodat": 268,
        "fchmodat2": 452,
        "chown": 92,
        "fchown": 93,
        "lchown": 94,
        "fchownat": 260,
        "utime": 132,
        "utimes": 235,
        "futimesat": 261,
        "utimensat": 280,
        "setxattr": 188,
        "lsetxattr": 189,
        "fsetxattr": 190,
        "removexattr": 197,
        "lremovexattr": 198,
        "fremovexattr": 199,
        "setxattrat": 463,
        "removexattrat": 466,
        "socket": 41,
    },
    "aarch64": {
        "fchmod": 52,
        "fchmodat": 53,
        "fchmodat2": 452,
        "fchown": 55,
        "fchownat": 54,
        "utimensat": 88,
        "setxattr": 5,
        "lsetxattr": 6,
        "fsetxattr": 7,
        "removexattr": 14,
        "lremovexattr": 15,
        "fremovexattr": 16,
        "setxattrat": 463,
        "removexattrat": 466,
        "socket": 198,
    },
}


def _syscall(name: str, *args) -> int:
    number = _SYSCALLS[platform.machine()][name]
    result = _libc.syscall(ctypes.c_long(number), *args)
    if result < 0:
        raise OSError(ctypes.get_errno(), f"{name}: {os.strerror(ctypes.get_errno())}")
    return result


def landlock_abi() -> int:
    """The kernel's Landlock ABI version, or 0 where Landlock is missing or disabled."""
    if platform.machine() not in _SYSCALLS or not sys.platform.startswith("linux"):
        return 0
    try:
        return _syscall(
            "landlock_create_ruleset", None, ctypes.c_size_t(0), ctypes.c_uint32(_LANDLOCK_CREATE_RULESET_VERSION)
        )
    except OSError:
        return 0


def _no_new_privs() -> None:
    if _libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS)")


def apply_landlock(read_only: list[str], read_write: list[str], abi: int) -> None:
    handled_fs = next(value for version, value in sorted(_FS_BY_ABI.items(), reverse=True) if abi >= version)
    fields = [handled_fs]
    if abi >= 4:
        fields.append(_NET_TCP)
    if abi >= 6:
        fields.append(_SCOPE)
    attr = struct.pack(f"<{len(fields)}Q", *fields)
    ruleset = _syscall("landlock_create_ruleset", ctypes.c_char_p(attr), ctypes.c_size_t(len(attr)), ctypes.c_uint32(0))
    try:
        for paths, access in ((read_only, _READ), (read_write, handled_fs)):
            for path in paths:
                if not os.path.exists(path):
                    continue
                fd = os.open(path, _O_PATH | os.O_CLOEXEC)
                try:
                    allowed = (
                        access
                        if os.path.isdir(path)
                        else access & (_FS["EXECUTE"] | _FS["READ_FILE"] | _FS["WRITE_FILE"] | _FS["TRUNCATE"])
                    )
                    rule = struct.pack("<Qi", allowed & handled_fs, fd)
                    _syscall(
                        "landlock_add_rule",
                        ctypes.c_int(ruleset),
                        ctypes.c_int(_RULE_PATH_BENEATH),
                        ctypes.c_char_p(rule),
                        ctypes.c_uint32(0),
                    )
                finally:
                    os.close(fd)
        _no_new_privs()
        _syscall("landlock_restrict_self", ctypes.c_int(ruleset), ctypes.c_uint32(0))
    finally:
        os.close(ruleset)


def _bpf(code: int, jt: int, jf: int, k: int) -> bytes:
    return struct.pack("<HBBI", code, jt, jf, k)


def apply_seccomp() -> None:
    """Deny new processes, signals, ptrace, metadata changes and sockets (EPERM; clone3: ENOSYS, libc falls back)."""
    audit_arch, numbers = _ARCH[platform.machine()]
    deny, allow = _RET_ERRNO | errno.EPERM, _RET_ALLOW
    program = [
        _bpf(_LD_W_ABS, 0, 0, 4),  # seccomp_data.arch
        _bpf(_JEQ_K, 1, 0, audit_arch),
        _bpf(_RET_K, 0, 0, deny),  # another ABI (e.g. 32-bit) on this machine: nothing allowed
        _bpf(_LD_W_ABS, 0, 0, 0),  # seccomp_data.nr
        _bpf(_JGE_K, 0, 1, 0x40000000),  # x32 syscall numbers
        _bpf(_RET_K, 0, 0, deny),
    ]
    denied = [numbers[n] for n in ("fork", "vfork", "kill", "tkill", "tgkill", "ptrace") if numbers[n] is not None]
    for number in denied + sorted(_DENIED[platform.machine()].values()):
        program += [_bpf(_JEQ_K, 0, 1, number), _bpf(_RET_K, 0, 0, deny)]
    program += [_bpf(_JEQ_K, 0, 1, numbers["clone3"]), _bpf(_RET_K, 0, 0, _RET_ERRNO | errno.ENOSYS)]
    program += [
        _bpf(_JEQ_K, 0, 4, numbers["clone"]),
        _bpf(_LD_W_ABS, 0, 0, 16),  # seccomp_data.args[0], low 32 bits: the clone flags
        _bpf(_JSET_K, 0, 1, _CLONE_THREAD),
        _bpf(_RET_K, 0, 0, allow),  # a thread
        _bpf(_RET_K, 0, 0, deny),  # a new process
        _bpf(_RET_K, 0, 0, allow),  # any other syscall
    ]
    buffer = ctypes.create_string_buffer(b"".join(program))
    fprog = struct.pack("<HxxxxxxQ", len(program), ctypes.addressof(buffer))
    _no_new_privs()
    if _libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.c_char_p(fprog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP)")


def default_read_only() -> list[str]:
    """What graded code may read: Python, its packages, forcelab and the scene assets, system libraries."""
    import forcelab
    from forcelab import scene

    paths = {
        sys.prefix,
        sys.base_prefix,
        sys.exec_prefix,
        sys.base_exec_prefix,
        os.path.dirname(os.path.abspath(forcelab.__file__)),
        str(scene.ASSET_DIR),
    }
    paths |= {"/usr", "/lib", "/lib64", "/lib32", "/etc", "/sys", "/dev", "/bin", "/sbin", "/opt"}
    # /proc: this process's own entries and the machine's, not other processes' (the grader's environment)
    paths |= {f"/proc/{os.getpid()}", "/proc/cpuinfo", "/proc/meminfo", "/proc/stat", "/proc/sys"}
    return sorted(paths)


def confine(scratch: str) -> dict:
    """Confine this process (and its future children); returns {"landlock": abi or 0, "seccomp": bool}."""
    applied = {"landlock": 0, "seccomp": False}
    if not sys.platform.startswith("linux"):
        return applied
    abi = landlock_abi()
    if abi:
        apply_landlock(default_read_only(), [scratch, os.devnull], abi)
        applied["landlock"] = abi
    if platform.machine() in _ARCH:
        apply_seccomp()
        applied["seccomp"] = True
    return applied
