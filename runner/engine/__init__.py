"""The fixed-step master and its loop: the diagram as data, stepped in integer ticks.

- ``master``: :class:`System` (blocks, connections, ``compile``, ``run``) and
  :class:`RunResult`;
- ``wiring``: endpoints, drivers, port widths, sample periods and the schedule;
- ``loop``: the diagram as data (:class:`loop.Plan`) and the Python walker;
- ``nbloop``: the one compiled loop every diagram runs in;
- ``jit``: each kernel function compiled once with numba and cached on disk;
- ``tracebudget``: the per-process memory cap of the trace arrays;
- ``isolate``: a block in a worker process (a crash or hang in native code fails the run).

May import: ``core``. It knows no file format, no FMU and no leg block: blocks reach it as
instances.
"""
