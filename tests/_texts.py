"""Small diagrams shared by the CLI, search and sweep tests."""

# A first-order lag y' = 5 (u - y) driven by a step of height `u.after`, watched by a monitor
# that fails the run when y exceeds `mon.tol`: y(t) = A (1 - exp(-5 t)).
LAG_MONITOR = """\
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  u: {type: step, after: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
  zero: {type: constant, value: 0.0}
  mon: {type: bound_monitor, tol: %(tol)s}
connections: [u.y -> lag.u, lag.y -> mon.u, zero.y -> mon.ref]
"""


# The lag y' = 5 (u - y) driven by a unit step from t = 0, unwatched: y(t) = 1 - exp(-5 t).
LAG_BLOCKS = """\
blocks:
  u: {type: step, t0: 0.0, after: 1.0}
  lag: {type: state_space, A: [[-5.0]], B: [[5.0]], C: [[1.0]]}
connections: [u.y -> lag.u]
"""


def lag_step(t_end: float) -> str:
    """The text of a diagram: ``LAG_BLOCKS`` simulated for ``t_end`` s in 1 ms steps."""
    return f"simulation: {{t_end: {t_end}, step: 1.0e-3}}\n" + LAG_BLOCKS


def lag_file(folder, tol: float) -> str:
    """``LAG_MONITOR`` with the monitor's ``tol`` written to ``folder/lag.yaml``; its path."""
    p = folder / "lag.yaml"
    p.write_text(LAG_MONITOR % {"tol": tol})
    return str(p)
