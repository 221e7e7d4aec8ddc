"""Monitors: sinks that judge a run.

``bound_monitor`` declares a run failed at the first sample (at or after ``t_start``) where a
signal leaves a band around a reference:

    fail  <=>  max_i |u_i - ref_i| > tol        (norm: "max")
               sqrt(sum_i (u_i - ref_i)^2) > tol (norm: "euclid")

With ``stop: true`` the run ends there (``StopSimulation``); otherwise it runs to the end and
is still reported failed at that time. Diagrams use it to state their failure criterion once.
"""
from __future__ import annotations

from .base import Block, Param, Port, nonnegative, positive
from .kernel import Kernel, KernelBlock, port_names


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

    def setup(self) -> None:
        self.worst = 0.0
        self._t_first = -1.0     # time and deviation of the first violation (-1: none yet)
        self._d_first = 0.0

    def _kernel(self):
        w = self.port_widths()[0][0]  # the wired width; called directly, the declared one
        u, r = port_names("u", 0, w), port_names("u", 1, w)
        if w == 1:
            ln = ["d = abs(u0 - u1)"]
        elif self.norm == "max":   # the largest |u_i - ref_i|; NaN wins, as in numpy's max
            ln = [f"d = abs({u[0]} - {r[0]})"]
            for a, b in zip(u[1:], r[1:]):
                ln += [f"e = abs({a} - {b})", "if e > d or e != e:", "    d = e"]
        else:
            ln = ["d = " + " + ".join(f"({a} - {b}) * ({a} - {b})" for a, b in zip(u, r)),
                  "d = math.sqrt(d)"]
        ln += ["if d > self.worst or d != d:", "    self.worst = d",
               "if (d > self.tol or d != d) and self._t_first < 0.0:",
               "    self._t_first = t", "    self._d_first = d"]
        if self.stop:
            ln += ["    raise StopSimulation"]
        body = "\n".join("    " + x for x in ln)
        return Kernel(outputs=f"if t >= self.t_start - 1e-12:\n{body}",
                      state=("worst", "_t_first", "_d_first"))

    @property
    def first(self) -> tuple[float, str] | None:
        """(time, message) of the first violation, or None."""
        if self._t_first < 0.0:
            return None
        t, d = self._t_first, self._d_first
        what = self.what or "deviation"
        p = next((p for p in range(4, 18) if f"{d:.{p}g}" != f"{self.tol:.{p}g}"), 17)
        return t, f"{what}: |u - ref| = {d:.{p}g} > {self.tol:g} at t = {t:.6g} s"

    def failure(self):
        return self.first
