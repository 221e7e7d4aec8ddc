"""Sinks: the logger."""
from __future__ import annotations

from ..base import Block, BlockError, Param, Port, at_least
from ..kernel import Kernel, KernelBlock


class Logger(KernelBlock, Block):
    """Sink that names signals to log. It records nothing itself (the master records traces);
    inputs ``u1 .. un`` of inherited width, n from ``signals`` (labels) or ``n``.

    Its kernel is empty (no functions, no p, no state): the loop has nothing to call.
    """

    type_name = "logger"
    kind = "sink"
    in_ports = (Port("u1", "*"),)
    params = (
        Param("n", 1, doc="number of inputs (when signals is omitted)", kind="int",
              check=at_least(1)),
        Param("signals", None, doc="labels of the inputs u1..un, e.g. [hip.x, hip.z]",
              kind="any"),
    )

    KERNEL = Kernel()

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.signals is not None:
            s = self.signals
            if isinstance(s, str):
                s = [s]
            if not isinstance(s, (list, tuple)) or not s or not all(isinstance(x, str)
                                                                      for x in s):
                raise BlockError(f"parameter 'signals' must be a non-empty list of names, got "
                                 f"{self.signals!r}", "signals")
            if "n" in values and values["n"] != len(s):
                raise BlockError(f"n = {values['n']} disagrees with {len(s)} signals", "n")
            self.signals = list(s)
            self.n = len(s)
        self.in_ports = tuple(
            Port(f"u{i + 1}", "*", doc=self.signals[i] if self.signals else "")
            for i in range(self.n))

    def widths(self, in_widths):
        return list(in_widths), []

