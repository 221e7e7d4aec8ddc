"""The per-step calls of an FMU block: raw C function pointers with prebuilt arguments.

The hot calls (set inputs, doStep, get outputs) go through *unprototyped* ctypes function
pointers whose arguments are all prebuilt ctypes objects of exactly the C parameter types
(``c_void_p``, ``byref(array)``, ``c_size_t``, ``c_double``, ``c_int``/``c_bool``): ctypes then
passes them without any per-call conversion or type check, which is ~30 % cheaper per step
than prototypes (and much cheaper than fmpy's POINTER argtypes). Only the communication point
needs a fresh ``c_double`` per step. ``bench/fmu_muscle.py`` measures the cost.

:class:`NativeCalls` is also the accessor for code that calls the FMU from elsewhere (the
compiled kernel, :mod:`.compiled`): ``addresses()`` gives the C function addresses, the
instance pointer and the addresses of the value references, the buffers and the out-flags.
"""
from __future__ import annotations

import ctypes

import numpy as np

__all__ = ["NativeCalls"]

_P, _D, _Z = ctypes.c_void_p, ctypes.c_double, ctypes.c_size_t


class NativeCalls:
    """Raw calls of one instantiated FMU (an fmpy ``FMU2Slave``/``FMU3Slave``).

    ``in_vr`` / ``out_vr`` are the value references of the Float64 inputs / outputs in port
    order; their ``n_in`` / ``n_out`` values (more than value references when FMI 3.0 array
    variables are among them) live in ``in_buf`` / ``out_buf`` (``c_double`` arrays, with
    numpy views ``in_np`` / ``out_np``). ``set_args`` / ``get_args`` / ``step_tail`` are the
    prebuilt argument tuples of ``f_set(*set_args)``, ``f_get(*get_args)`` and
    ``f_step(cp, c_double(t), dt_c, *step_tail)``; ``names`` are the FMI names of the three.
    For FMI 3.0, ``flags`` are the doStep out-flags (eventHandlingNeeded,
    terminateSimulation, earlyReturn, lastSuccessfulTime), read after each step; the three
    booleans are views of the one word ``flag_word`` (non-zero when any is set).
    """

    def __init__(self, slave, fmi_version: int, in_vr: list[int], out_vr: list[int],
                 dt: float, n_in: int | None = None, n_out: int | None = None):
        self.fmi_version = v = fmi_version
        comp = slave.component
        self.comp = comp.value if isinstance(comp, ctypes.c_void_p) else comp
        self.nvr_in, self.nvr_out = len(in_vr), len(out_vr)
        self.nin = len(in_vr) if n_in is None else n_in     # values
        self.nout = len(out_vr) if n_out is None else n_out
        if fmi_version == 2 and (self.nin, self.nout) != (self.nvr_in, self.nvr_out):
            raise ValueError("FMI 2.0 has no array variables")
        self.in_vr = (ctypes.c_uint * max(1, self.nvr_in))(*in_vr)
        self.in_buf = (ctypes.c_double * max(1, self.nin))()
        self.out_vr = (ctypes.c_uint * max(1, self.nvr_out))(*out_vr)
        self.out_buf = (ctypes.c_double * max(1, self.nout))()
        self.out_np = np.ctypeslib.as_array(self.out_buf)
        self.in_np = np.ctypeslib.as_array(self.in_buf)
        # the outputs as Python floats without a copy: sum() over it is the cheapest
        # per-step test for a NaN/Inf output (~0.1 us)
        self.out_mv = memoryview(self.out_buf).cast("B").cast("d")
        self._dll = dll = slave.dll
        self._funcptr = dll._FuncPtr
        self.cp = cp = _P(self.comp)
        self.dt_c = _D(dt)
        set_tail = (_Z(self.nin),) if v == 3 else ()
        get_tail = (_Z(self.nout),) if v == 3 else ()
        self.set_args = (cp, ctypes.byref(self.in_vr), _Z(self.nvr_in),
                         ctypes.byref(self.in_buf)) + set_tail
        self.get_args = (cp, ctypes.byref(self.out_vr), _Z(self.nvr_out),
                         ctypes.byref(self.out_buf)) + get_tail
        if v == 2:
            self.names = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
            self.step_tail = (ctypes.c_int(1),)  # noSetFMUStatePriorToCurrentPoint
            self.flags = None
            self.term = self.flag_word = None
        else:
            self.names = ("fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64")
            # eventHandlingNeeded, terminateSimulation, earlyReturn, lastSuccessfulTime
            # the three booleans share one 4-byte word: a single read of ``flag_word``
            # tells whether any is set (the per-step test stays one attribute read)
            self.flag_word = w = ctypes.c_uint32(0)
            self.flags = (ctypes.c_bool.from_buffer(w, 0), ctypes.c_bool.from_buffer(w, 1),
                          ctypes.c_bool.from_buffer(w, 2),
                          ctypes.c_double(0.0))  # kept alive with this object
            self.term = self.flags[1]
            self.step_tail = (ctypes.c_bool(True),) + tuple(ctypes.byref(x) for x in self.flags)
        self.f_set, self.f_step, self.f_get = (self.raw(n) for n in self.names)

    def raw(self, name: str):
        """The FMI function ``name`` as an unprototyped pointer returning ``int``."""
        f = self._funcptr(ctypes.cast(getattr(self._dll, name), _P).value)
        f.restype = ctypes.c_int
        f.argtypes = None
        return f

    def address(self, name: str) -> int:
        """The C address of the FMI function ``name`` in the loaded library."""
        return ctypes.cast(getattr(self._dll, name), _P).value

    def addresses(self) -> dict[str, int]:
        """What a caller outside Python needs (the compiled kernel, :mod:`.compiled`): the
        addresses of the set/doStep/get functions, the instance pointer, the value-reference
        arrays, the buffers and (FMI 3.0) the doStep out-flags, by the names of
        :data:`.compiled.P_NAMES`."""
        a = {"set": self.address(self.names[0]), "step": self.address(self.names[1]),
             "get": self.address(self.names[2]), "instance": self.comp,
             "in_vr": ctypes.addressof(self.in_vr), "out_vr": ctypes.addressof(self.out_vr),
             "in_buf": ctypes.addressof(self.in_buf),
             "out_buf": ctypes.addressof(self.out_buf)}
        if self.flags is not None:
            for k, f in zip(("ev", "term", "early", "last"), self.flags):
                a[k] = ctypes.addressof(f)
        return {k: int(v) for k, v in a.items()}

    def set_some(self, vrs: list[int], values) -> int:
        """Set the Float64 variables ``vrs`` to ``values`` alone (status returned)."""
        vr = (ctypes.c_uint * len(vrs))(*vrs)
        val = (ctypes.c_double * max(1, len(values)))(*values)
        tail = (_Z(len(values)),) if self.fmi_version == 3 else ()
        return self.f_set(self.cp, ctypes.byref(vr), _Z(len(vrs)), ctypes.byref(val), *tail)
