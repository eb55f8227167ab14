"""Run a function in a forked child process and get its result back.

Tests that feed an FMU bad input run their FMI calls here: if the FMU crashes the child
(segfault, abort, Rust panic across the boundary), that test fails with the signal's
name and pytest goes on; and "the process lives on" becomes something a test can check,
not something it can only hope for.

The function's return value must be picklable. An exception raised in the child comes
back as ``ChildRaised`` with the child's traceback.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import sys
import time
import traceback


class ChildCrashed(AssertionError):
    """The child died instead of returning."""


class ChildRaised(AssertionError):
    """The function raised in the child; the message holds its traceback."""


def run_in_child(fn, *args, timeout: float = 120.0, **kwargs):
    read_fd, write_fd = os.pipe()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # child
        os.close(read_fd)
        code = 0
        try:
            payload = ("ok", fn(*args, **kwargs))
        except BaseException:  # noqa: BLE001 - everything goes back to the parent
            payload = ("raised", traceback.format_exc())
        try:
            data = pickle.dumps(payload)
        except Exception:  # noqa: BLE001
            data = pickle.dumps(("raised", "result not picklable:\n" + traceback.format_exc()))
        try:
            with os.fdopen(write_fd, "wb") as pipe:
                pipe.write(data)
            sys.stdout.flush()
            sys.stderr.flush()
        except BaseException:  # noqa: BLE001
            code = 3
        os._exit(code)

    os.close(write_fd)
    chunks = []
    deadline = time.monotonic() + timeout
    timed_out = False
    with os.fdopen(read_fd, "rb") as pipe:
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                timed_out = True
                break
            ready, _, _ = select.select([pipe], [], [], left)
            if not ready:
                continue
            chunk = os.read(pipe.fileno(), 1 << 16)
            if not chunk:
                break
            chunks.append(chunk)
    if timed_out:
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    name = getattr(fn, "__qualname__", repr(fn))
    if timed_out:
        raise ChildCrashed(f"{name} did not finish within {timeout} s (killed)")
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        raise ChildCrashed(f"{name} crashed the process: killed by {signal.Signals(sig).name}")
    if os.WEXITSTATUS(status) != 0 or not chunks:
        raise ChildCrashed(f"{name}: the process exited with status {os.WEXITSTATUS(status)} before returning")
    kind, value = pickle.loads(b"".join(chunks))
    if kind == "raised":
        raise ChildRaised(f"{name} raised in the child process:\n{value}")
    return value
