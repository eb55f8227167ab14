"""A logger callback that keeps the FMUs' log messages, per instance name.

FMI 2.0's logger is variadic, which ctypes callbacks cannot be. fmpy solves this with a
native proxy (``fmpy.logging.addLoggerProxy``) that formats the message and forwards it
to a Python callback; the proxy keeps that callback in one process-wide slot. So this
module installs one Python callback for the whole process and routes each message by
the instance name the FMU passes, and every instance created by ``callbacks()`` re-arms
the slot (something else, e.g. ``fmpy.simulate_fmu(logger=...)``, may have taken it).
"""

from __future__ import annotations

import threading
from ctypes import byref
from dataclasses import dataclass

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy

STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
MAX_PER_INSTANCE = 10_000


@dataclass(frozen=True)
class LogMessage:
    instance: str
    status: int
    category: str
    message: str

    def __str__(self) -> str:
        status = STATUS_NAMES[self.status] if 0 <= self.status < len(STATUS_NAMES) else str(self.status)
        return f"[{self.instance}] {status} {self.category}: {self.message}"


_lock = threading.Lock()
_messages: dict[str, list[LogMessage]] = {}


def _decode(raw: bytes | None) -> str:
    return "" if raw is None else raw.decode("utf-8", errors="replace")


def _on_message(_env, instance_name, status, category, message):
    entry = LogMessage(_decode(instance_name), int(status), _decode(category), _decode(message))
    with _lock:
        kept = _messages.setdefault(entry.instance, [])
        if len(kept) < MAX_PER_INSTANCE:
            kept.append(entry)


# Kept alive for the life of the process: the FMUs hold pointers to it.
_LOGGER = fmi2CallbackLoggerTYPE(_on_message)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)


def callbacks() -> fmi2CallbackFunctions:
    """A fresh callbacks struct whose logger records into this module.

    Pass it to ``FMU2Slave.instantiate(callbacks=...)``; fmpy keeps a reference to it on
    the slave for as long as the instance lives.
    """
    functions = fmi2CallbackFunctions()
    functions.logger = _LOGGER
    functions.allocateMemory = _ALLOCATE
    functions.freeMemory = _FREE
    # stepFinished and componentEnvironment stay NULL (no asynchronous stepping).
    addLoggerProxy(byref(functions))
    return functions


def messages(instance: str) -> list[LogMessage]:
    """The messages logged so far by the instance of that name."""
    with _lock:
        return list(_messages.get(instance, ()))


def clear(instance: str | None = None) -> None:
    with _lock:
        if instance is None:
            _messages.clear()
        else:
            _messages.pop(instance, None)
