"""Freeing an instance and unloading its FMU binary, with pythonfmu's exit-time bug avoided.

fmpy's ``freeInstance`` is ``fmi2FreeInstance`` / ``fmi3FreeInstance`` followed by ``dlclose``.
The binary of a pythonfmu FMU (the one ``legcosim export-fmu`` writes; pythonfmu 0.7) cannot be
unloaded: it holds ``STB_GNU_UNIQUE`` symbols, so ``dlclose`` leaves it mapped, and its two
clean-ups run at process exit instead, in this order: the destructor of its global
``std::shared_ptr<PyState>`` (which frees the shared state) and then its
``__attribute__((destructor))``, which assigns ``nullptr`` to that already destroyed pointer and
so releases the freed block a second time. That write into freed heap memory is what sometimes
aborted a process after its run had finished ("corrupted double-linked list", SIGABRT; valgrind
shows it every time as an invalid read in ``finalizePythonInterpreter`` called from
``_dl_fini``). The binary exports that function (``finalizePythonInterpreter``: reset the global
pointer): calling it while the library is loaded, after the instance is freed, empties the
pointer, and both exit-time clean-ups then have nothing to free. Instances still alive in the
same binary keep their own reference to the shared state, so the call is safe at any time; the
next instantiation makes a new one. Other binaries do not export the name and are unaffected.
"""
from __future__ import annotations

__all__ = ["free_instance", "free_library", "release_pythonfmu_state"]

_PYTHONFMU_RELEASE = "finalizePythonInterpreter"


def release_pythonfmu_state(slave) -> None:
    """Empty a pythonfmu binary's global state pointer (nothing for other binaries). An
    instance still alive keeps the state until it is freed."""
    try:
        f = getattr(slave.dll, _PYTHONFMU_RELEASE)
    except AttributeError:  # not a pythonfmu binary
        return
    f.argtypes, f.restype = [], None
    f()


def free_library(slave) -> None:
    """Unload the binary of ``slave`` (no instance made)."""
    try:
        release_pythonfmu_state(slave)
    finally:
        slave.freeLibrary()


def free_instance(slave) -> None:
    """fmpy's ``slave.freeInstance()`` (free the instance, unload the binary), the pythonfmu
    state released first."""
    try:
        release_pythonfmu_state(slave)
    finally:
        slave.freeInstance()
