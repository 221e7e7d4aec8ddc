"""FMU log messages: collected per instance (``(status, category, message)`` tuples), never
printed.

FMI 2.0 loggers are variadic; fmpy's native logger proxy formats them, and this module
registers one dispatcher for all instances, routing each message by the
``componentEnvironment`` it gives the instance. The proxy keeps a single process-wide pointer
to the last logger registered with ``fmpy.logging.addLoggerProxy``; the dispatcher lives as
long as the process and is re-registered at every ``setup``/``reset``. (Code that registers
its own logger there and lets it be garbage-collected leaves that pointer dangling -- an fmpy
limitation; keep such loggers alive.) FMI 3.0 loggers are not variadic: each instance gets
its own Python callback (:func:`fmi3_logger`).
"""
from __future__ import annotations

import collections
import ctypes
import itertools
import logging

from .errors import status_name

__all__ = ["LOGS", "new_env_id", "fmi2_callbacks", "fmi3_logger", "decode"]

_pylog = logging.getLogger("legcosim.fmu")

# componentEnvironment id -> the instance's log (a bounded deque)
LOGS: dict[int, collections.deque] = {}
_ENV_IDS = itertools.count(1)


def new_env_id() -> int:
    return next(_ENV_IDS)


def decode(b) -> str:
    if b is None:
        return ""
    return b.decode("utf-8", "replace") if isinstance(b, bytes) else str(b)


def _fmi2_log(env, instance_name, status, category, message):  # pragma: no cover - C callback
    try:
        rec = (int(status), decode(category), decode(message))
        q = LOGS.get(env or 0)
        if q is not None:
            q.append(rec)
        else:
            _pylog.log(logging.ERROR if rec[0] >= 3 else logging.INFO, "%s: [%s] %s",
                       decode(instance_name), status_name(rec[0]), rec[2])
    except Exception:  # never raise into C
        pass


_fmi2_callbacks_types = None


def fmi2_callbacks(env_id: int):
    """A fresh fmi2CallbackFunctions struct routing log messages to ``LOGS[env_id]``."""
    global _fmi2_callbacks_types
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    if _fmi2_callbacks_types is None:  # keep the C thunks alive for the process lifetime
        _fmi2_callbacks_types = (fmi2CallbackLoggerTYPE(_fmi2_log),
                                 fmi2CallbackAllocateMemoryTYPE(calloc),
                                 fmi2CallbackFreeMemoryTYPE(free))
    cb = fmi2CallbackFunctions()
    cb.logger, cb.allocateMemory, cb.freeMemory = _fmi2_callbacks_types
    cb.componentEnvironment = env_id
    try:
        from fmpy.logging import addLoggerProxy
        # formats the variadic message natively and (re)points the proxy at our dispatcher
        addLoggerProxy(ctypes.byref(cb))
    except Exception:  # no proxy on this platform: messages arrive unformatted
        pass
    return cb


def fmi3_logger(log: collections.deque):
    """An FMI 3.0 ``logMessage`` callback appending to ``log``."""
    def log_message(env, status, category, message, _log=log):
        try:
            _log.append((int(status), decode(category), decode(message)))
        except Exception:  # never raise into C
            pass
    return log_message
