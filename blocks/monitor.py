"""Monitors: sinks that judge a run.

``bound_monitor`` declares a run failed at the first sample (at or after ``t_start``) where a
signal leaves a band around a reference:

    fail  <=>  max_i |u_i - ref_i| > tol        (norm: "max")
               sqrt(sum_i (u_i - ref_i)^2) > tol (norm: "euclid")

With ``stop: true`` the run ends there (``StopSimulation``); otherwise it runs to the end and
is still reported failed at that time. Diagrams use it to state their failure criterion once.
"""
from __future__ import annotations

import math

from .base import Block, Param, Port, StopSimulation, nonnegative, positive
from .kernel import Kernel, KernelBlock

# the layout of p and s (BoundMonitor.pack)
TOL, T_START, EUCLID, STOP = range(4)
WORST, T_FIRST, D_FIRST = range(3)


def monitor_outputs(p, s, u, y, t):
    """From ``t >= t_start - 1e-12``: the deviation ``d`` of u (the first w = len(u)/2
    elements) from ref (the next w): ``|u - ref|`` for w = 1; else ``max_i |u_i - ref_i|``
    (norm max; NaN wins, as in numpy's max) or ``sqrt(sum_i (u_i - ref_i)^2)`` (euclid,
    summed left to right). ``worst = d`` when d is larger (or NaN); the first ``d > tol``
    (or NaN) records ``t_first = t``, ``d_first = d`` and, with ``stop``, raises
    StopSimulation."""
    if t >= p[T_START] - 1e-12:
        w = len(u) // 2
        if w == 1:
            d = abs(u[0] - u[1])
        elif p[EUCLID] == 0.0:
            d = abs(u[0] - u[w])
            for i in range(1, w):
                e = abs(u[i] - u[w + i])
                if e > d or e != e:
                    d = e
        else:
            d = (u[0] - u[w]) * (u[0] - u[w])
            for i in range(1, w):
                d = d + (u[i] - u[w + i]) * (u[i] - u[w + i])
            d = math.sqrt(d)
        if d > s[WORST] or d != d:
            s[WORST] = d
        if (d > p[TOL] or d != d) and s[T_FIRST] < 0.0:
            s[T_FIRST] = t
            s[D_FIRST] = d
            if p[STOP] != 0.0:
                raise StopSimulation


class BoundMonitor(KernelBlock, Block):
    """Fail the run when |u - ref| exceeds tol (after t_start)."""

    type_name = "bound_monitor"
    kind = "sink"
    in_ports = (Port("u", "*", "", "monitored signal"),
                Port("ref", "*", "", "reference (same width as u)"))
    out_ports = ()
    params = (
        Param("tol", 0.01, "", "allowed deviation |u - ref| (units of u)", check=positive),
        Param("t_start", 0.0, "s", "ignore samples before this time", check=nonnegative),
        Param("norm", "max", "", "'max' (largest element) or 'euclid' (2-norm)", kind="str",
              choices=("max", "euclid")),
        Param("stop", True, "", "end the run at the first violation", kind="bool"),
        Param("what", "", "", "name of the criterion, used in the failure message", kind="str"),
    )

    KERNEL = Kernel(outputs=monitor_outputs)

    def pack(self):
        """p: tol, t_start, euclid (1.0 for norm euclid), stop (1.0/0.0); s: worst = 0 and the
        time and deviation of the first violation (t_first = -1: none yet; d_first = 0)."""
        return ([self.tol, self.t_start, 1.0 if self.norm == "euclid" else 0.0,
                 1.0 if self.stop else 0.0], [0.0, -1.0, 0.0])

    @property
    def worst(self) -> float:
        """The largest deviation seen so far (NaN once one was NaN)."""
        return float(self.state[WORST])

    @property
    def first(self) -> tuple[float, str] | None:
        """(time, message) of the first violation, or None."""
        s = self.state
        if s[T_FIRST] < 0.0:
            return None
        t, d = float(s[T_FIRST]), float(s[D_FIRST])
        what = self.what or "deviation"
        p = next((p for p in range(4, 18) if f"{d:.{p}g}" != f"{self.tol:.{p}g}"), 17)
        return t, f"{what}: |u - ref| = {d:.{p}g} > {self.tol:g} at t = {t:.6g} s"

    def failure(self):
        return self.first

    def failure_sample(self) -> dict | None:
        """The first violation: its time, the deviation d there (the norm of the criterion:
        ``norm``), the limit it crossed (``tol``) and the criterion's name."""
        s = self.state
        if s[T_FIRST] < 0.0:
            return None
        return dict(t=float(s[T_FIRST]), value=float(s[D_FIRST]), limit=float(self.tol),
                    norm=self.norm, what=self.what or "deviation")
