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

import numpy as np

from .base import Block, Param, Port, StopSimulation, nonnegative, positive


class BoundMonitor(Block):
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

    def setup(self) -> None:
        self.first: tuple[float, str] | None = None
        self.worst = 0.0

    def outputs(self, t, u, ref):
        if t < self.t_start - 1e-12:
            return ()
        if isinstance(u, float):
            d = abs(u - ref)
        elif self.norm == "max":
            d = float(np.max(np.abs(u - ref)))
        else:
            d = float(np.sqrt(np.sum((u - ref) ** 2)))
        if d > self.worst or math.isnan(d):
            self.worst = d
        if (d > self.tol or math.isnan(d)) and self.first is None:
            what = self.what or "deviation"
            p = next((p for p in range(4, 18) if f"{d:.{p}g}" != f"{self.tol:.{p}g}"), 17)
            msg = f"{what}: |u - ref| = {d:.{p}g} > {self.tol:g} at t = {t:.6g} s"
            self.first = (t, msg)
            if self.stop:
                raise StopSimulation(msg)
        return ()

    def failure(self):
        return self.first
