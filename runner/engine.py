"""The fixed-step master.

A :class:`System` holds named block instances and connections. ``compile()`` checks the
wiring (ports, drivers, widths, sample times, algebraic loops), computes the schedule once
(a topological order of the direct-feedthrough dependencies) and generates the step loop as
Python source, so that the hot loop is straight-line code over a preallocated value list and
a preallocated trace array. Time is kept as integer ticks: ``t = k * step``.

Each tick ``k``: every block whose sample hits (``k % n == 0``, ``n`` = its sample period in
base steps) computes its outputs in schedule order (the others hold theirs), the logged
signals are copied into the trace array, then every block with state advances by its own
period with the inputs of this tick held (zero-order hold). FMUs are ordinary stateful blocks
to the master: it knows nothing about the models it runs. After the outputs, every output is
checked for NaN/inf every tick (logged signals from the trace rows, at their exact
tick): a non-finite value fails the run naming block, port and time.

Two loops run the same schedule: the generated Python loop (:mod:`.codegen`; named after the
blocks and registered with ``linecache``, so a block's exception keeps a readable traceback on
the :class:`RunResult`), and, when every block describes itself by a kernel, one numba-compiled
loop (:mod:`.compiled`, cached on disk) giving bit-identical traces. The loop runs in chunks of
ticks; ``KeyboardInterrupt`` (SIGINT, or SIGTERM turned into one by the CLI) raised inside a
chunk of the Python loop stops it at that tick, the compiled loop when its chunk (2000 ticks,
milliseconds) returns; the run then ends ``interrupted`` with the traces so far.
"""
from __future__ import annotations

import math
import os
import re
import traceback as _traceback
import time as _time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pandas as pd

from legcosim.blocks.base import Block, StopSimulation, TerminateSimulation

from . import codegen, compiled, compiled_run, tracebudget, wiring
from .wiring import Endpoint, WiringError, parse_endpoint  # noqa: F401 - imported from here too

MAX_TRACE_BYTES = 4_000_000_000  # the trace arrays alive in this process, together
# engine "auto" (the default) runs the compiled loop of a diagram whose blocks all have
# kernels once blocks x ticks reaches these (the interpreted loop: 1-3 us per block and
# tick). A cached loop loads in hundredths of a second (a new process adds ~0.5 s of numba
# import). Compiling takes seconds to half a minute (a leg diagram), once: the cache serves
# every later run of the structure (any parameter values, Case1 and Case2). So a 1 s leg
# run (37 blocks x 10 001 ticks) compiles, a short test run does not (AUTO_COMPILE_WORK >=
# AUTO_CACHED_WORK). It says so through ``notify``; engine "python" never compiles.
AUTO_CACHED_WORK = 300_000
AUTO_COMPILE_WORK = 300_000


@dataclass
class RunResult:
    """The outcome of a run: traces (a DataFrame, ``time`` first), status and timing."""

    traces: pd.DataFrame
    status: str = "ok"                 # "ok", "failed" or "terminated" (a block's model
    #                                    asked to stop: a clean end, not a failure)
    failed_at: float | None = None     # simulated time of the failure (or termination)
    failed_block: str | None = None
    reason: str | None = None
    wall_s: float = 0.0
    ticks: int = 0
    interrupted: bool = False
    info: dict = field(default_factory=dict)
    failed_port: str | None = None     # "port" or "port[i]" of a non-finite output
    exception: BaseException | None = None  # what the failing block raised
    traceback: str | None = None       # its traceback, through the generated loop
    source: str | None = None          # the generated step loop (also in linecache)

    @property
    def ok(self) -> bool:
        return self.status == "ok"


class System:
    """A block diagram: blocks, connections, a base step.

    >>> s = System(step=1e-3)
    >>> s.add("src", Constant(value=1.0)); s.add("lag", StateSpace(A=[[-1]], B=[[1]], C=[[1]]))
    >>> s.connect("src.y", "lag.u"); res = s.run(t_end=1.0)
    """

    def __init__(self, step: float, t_end: float | None = None, log_step: float | None = None):
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0):
            raise WiringError(f"step must be a positive number, got {step!r}", ("sim", "step"))
        self.step = float(step)
        self.t_end = t_end
        self.log_step = log_step
        self.blocks: dict[str, Block] = {}
        self.sample_times: dict[str, float | None] = {}
        self.connections: list[tuple[Endpoint, Endpoint]] = []
        self.log: list[str] | None = None  # None: every output port
        self.label: str | None = None  # names the generated loop (the diagram's file)
        self.engine: str | None = None  # "python", "compiled" or "auto" (see run)
        self.source: str | None = None  # the last generated step loop
        self._compiled = None

    # -- building ---------------------------------------------------------------------
    def add(self, name: str, block: Block, sample_time: float | None = None) -> Block:
        if name in self.blocks:
            raise WiringError(f"duplicate block name '{name}'", ("block", name))
        if not re.match(r"^[A-Za-z_][\w-]*$", name):
            raise WiringError(f"block name '{name}' must be an identifier (letters, digits, _ "
                              "and -; no dots)", ("block", name))
        block.name = name
        self.blocks[name] = block
        self.sample_times[name] = sample_time
        self._compiled = None
        return block

    def connect(self, src: str, dst: str) -> None:
        idx = len(self.connections)
        try:
            s, d = parse_endpoint(src), parse_endpoint(dst)
        except ValueError as e:
            raise WiringError(str(e), ("conn", idx)) from None
        if d.sel is not None:
            raise WiringError(f"'{dst}': a connection's target cannot be indexed; use a mux "
                              "block to assemble a vector", ("conn", idx))
        self.connections.append((s, d))
        self._compiled = None

    # -- checking and scheduling --------------------------------------------------------
    def _port_index(self, ep: Endpoint, outputs: bool, idx: int) -> int:
        return wiring.port_index(self, ep, outputs, idx)

    def compile(self):
        """The checked wiring and schedule (:func:`.wiring.check`), kept until the diagram
        changes."""
        if self._compiled is None:
            self._compiled = wiring.check(self)
        return self._compiled

    def schedule(self) -> list[dict]:
        """The execution order: one dict per block (``name``, ``type``, ``kind``, ``period``
        in steps, ``sample_time`` in s, ``update``: whether it has state to advance,
        ``kernel``: whether it can run in the compiled loop; known once setup ran)."""
        comp = self.compile()
        rows = []
        for n in comp["order"]:
            blk = self.blocks[n]
            rows.append(dict(name=n, type=type(blk).type_name or type(blk).__name__,
                             kind=blk.kind, period=comp["period"][n],
                             sample_time=comp["period"][n] * self.step,
                             update=type(blk).has_update(),
                             kernel=hasattr(blk, "kernel") and blk.kernel() is not None))
        return rows

    # -- running ----------------------------------------------------------------------
    def _columns(self, log):
        """(block, port index, column names) for the logged output ports."""
        cols = []
        if log is None:
            for n in self.compile()["order"]:
                blk = self.blocks[n]
                for pi, p in enumerate(blk.out_ports):
                    cols.append((n, pi))
        else:
            for li, item in enumerate(log):
                try:
                    ep = parse_endpoint(item)
                except ValueError as e:
                    raise WiringError(str(e), ("log", li)) from None
                if ep.sel is not None:
                    raise WiringError(f"'{item}': log whole ports, not elements", ("log", li))
                try:
                    pi = self._port_index(ep, True, li)
                except WiringError as e:
                    raise WiringError(f"log: {e.message}", ("log", li)) from None
                if (ep.block, pi) not in cols:
                    cols.append((ep.block, pi))
        return cols

    def run(self, t_end: float | None = None, log: list[str] | None = None,
            progress: Callable[[int, int], None] | None = None, chunk: int = 2000,
            engine: str | None = None,
            notify: Callable[[str], None] | None = None,
            on_chunk: Callable[[np.ndarray, int, list[str]], None] | None = None
            ) -> RunResult:
        """Run from t = 0 to ``t_end``; returns a RunResult (status ``failed`` when a block
        raised, a signal became NaN/Inf or a monitor stopped the run). ``KeyboardInterrupt``
        ends the run with ``interrupted=True`` and the traces so far.

        ``progress(k, n_ticks)`` is called between chunks of ticks. ``on_chunk(T, j,
        columns)`` once before the first tick (``j = 0``) and after each chunk that ended
        without a failure, by either loop: rows ``T[:j]`` of the trace array (columns
        ``columns``, ``time`` first) are final (the run folder streams them to disk, see
        :class:`runner.stream.Stream`).

        ``engine``: ``"python"`` (the generated Python loop), ``"compiled"`` (one numba loop;
        every block needs a kernel, else WiringError) or ``"auto"`` (default, or
        ``$LEGCOSIM_ENGINE``: the compiled loop when every block has a kernel, numba is
        installed and the run is long enough: from ``AUTO_CACHED_WORK`` blocks x ticks when
        the loop is cached, and from ``AUTO_COMPILE_WORK`` it compiles it first; a loop
        that fails to compile falls back to the interpreted one) or ``"best"`` (as auto for
        any run length: compiled, compiling it first if needed, whenever every block can be).
        ``notify(message)`` hears that the compiled loop is being compiled (not cached yet).
        ``info`` of the result says which engine ran and the compile/load time.
        """
        t_end = self.t_end if t_end is None else t_end
        if t_end is None:
            raise WiringError("no end time given", ("sim", "t_end"))
        h = self.step
        if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
            raise WiringError(f"end time must be a positive number, got {t_end!r}",
                              ("sim", "t_end"))
        n_ticks = round(t_end / h)
        if abs(n_ticks * h - t_end) > 1e-9 * max(t_end, h):
            raise WiringError(f"end time {t_end:g} s is not an integer multiple of the step "
                              f"{h:g} s", ("sim", "t_end"))
        comp = self.compile()
        log = self.log if log is None else log
        log_every = 1
        if self.log_step is not None:
            r = round(self.log_step / h)
            if r < 1 or abs(r * h - self.log_step) > 1e-9 * self.log_step:
                raise WiringError(f"log step {self.log_step:g} s is not an integer multiple of "
                                  f"the step {h:g} s", ("sim", "log_step"))
            log_every = r
        cols = self._columns(log)
        colnames, colblock, slot = codegen.layout(self, comp, cols)
        n_rows = n_ticks // log_every + 1
        try:
            T = tracebudget.allocate(n_rows, len(colnames), MAX_TRACE_BYTES)
        except tracebudget.TraceCapError as e:
            raise WiringError(str(e), ("sim", "log_step")) from None
        # every slot starts as a zero of its port's width: a stateful block's outputs call
        # at t = 0 may see (and must ignore) inputs that are computed later in the tick
        v: list[Any] = []
        for name in comp["order"]:
            blk = self.blocks[name]
            v += [0.0 if w == 1 else np.zeros(w) for w in blk.out_widths]
        order = comp["order"]
        wall0 = _time.perf_counter()
        k, j = 0, 0
        status, failed_at, failed_block, reason, interrupted = "ok", None, None, None, False
        failed_port = exc = tb = None
        prep = None
        setup_s = src = None  # known once the loop starts
        ready: list[str] = []
        try:
            for name in order:
                try:
                    self.blocks[name].setup()
                except Exception as e:  # noqa: BLE001 - reported in the result
                    status, failed_at, failed_block = "failed", 0.0, name
                    reason = f"setup failed: {type(e).__name__}: {e}"
                    exc, tb = e, "".join(_traceback.format_exception(e))
                    ready.append(name)
                    break
                ready.append(name)
            mode = engine or self.engine or os.environ.get("LEGCOSIM_ENGINE") or "auto"
            # the loop, now that setup fixed each block's kernel
            try:
                fn, colnames, colblock, slot, src, _ = codegen.generate(
                    self, comp, cols, self.label or "diagram", (colnames, colblock, slot))
            except Exception:  # noqa: BLE001 - after a failed setup the loop is not needed
                if status == "ok":
                    raise
                fn = src = None
            self.source = src
            if status == "ok" and mode != "python":
                why = compiled.why_not(self, order) if compiled.available() else \
                    "numba is not installed"
                if why is None:
                    # auto: the cached loop, or compile it, when the run is long enough
                    work = (n_ticks + 1) * len(order)
                    worth = mode != "auto" or work >= AUTO_CACHED_WORK
                    hear = notify
                    if mode == "auto" and notify is not None:
                        def hear(m):
                            notify(f"{m}; engine python skips it")
                    try:
                        prep = None if not worth else compiled.prepare(
                            self, comp, cols, slot, self.label or "diagram", hear,
                            only_if_cached=mode == "auto" and work < AUTO_COMPILE_WORK)
                    except Exception as e:  # noqa: BLE001 - no cache folder, a numba error
                        if mode == "compiled":
                            raise WiringError(f"cannot compile the step loop: "
                                              f"{type(e).__name__}: {e}", ("sim", "engine"))
                        prep = None  # auto: the interpreted loop runs the same kernels
                    if prep is not None:
                        fn = compiled_run.step_function(self, prep, log_every, replay=fn)
                elif mode == "compiled":
                    raise WiringError(f"cannot compile the step loop: {why}", ("sim", "engine"))
            t_loop = _time.perf_counter()  # wall_s: the loop's; setup_s: setup, cache load
            setup_s, wall0 = t_loop - wall0 - (prep.compile_s if prep else 0.0), t_loop
            if status == "ok" and on_chunk is not None:
                on_chunk(T, 0, colnames)  # the trace array, before the first tick
            while status == "ok" and k <= n_ticks:
                k1 = min(k + chunk, n_ticks + 1)
                j0 = j
                try:
                    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                        # (non-finite values fail the run below, with one line)
                        j = fn(k, k1, n_ticks, v, T, j)
                except codegen.Fail as f:
                    k, j = f.k, f.j
                    failed_at = f.k * h
                    status = "failed"
                    if isinstance(f.exc, codegen.NonFinite):
                        where = codegen.first_nonfinite(self, order, slot, v)
                        failed_block, failed_port = where if where else (None, None)
                        reason = (f"non-finite value in '{failed_block}.{failed_port}'"
                                  if where else "non-finite value")
                    else:
                        failed_block = order[f.c] if 0 <= f.c < len(order) else None
                        if isinstance(f.exc, KeyboardInterrupt):
                            interrupted, reason = True, "interrupted"
                        elif isinstance(f.exc, StopSimulation):
                            # a kernel raises the bare class: the block states the reason
                            why_stop = self.blocks[failed_block].failure() \
                                if failed_block is not None else None
                            reason = str(f.exc) or (why_stop[1] if why_stop else "stopped")
                        else:
                            reason = f"{type(f.exc).__name__}: {f.exc}"
                            exc = f.exc
                            tb = "".join(_traceback.format_exception(f.exc))
                        if isinstance(f.exc, TerminateSimulation):
                            status = "terminated"
                    j0 = min(j0, j)
                # a logged value that went non-finite before the loop noticed (a vector port
                # logged every tick is checked only here): the first one, in schedule order
                bad = ~np.isfinite(T[j0:j])
                if bad.any():
                    rows, cs = np.nonzero(bad)
                    row = int(rows.min())
                    c = int(cs[rows == row].min())
                    t_bad = float(T[j0 + row, 0])
                    if failed_at is None or t_bad < failed_at or (
                            t_bad == failed_at and failed_port is not None):
                        name = colnames[c]
                        status, failed_block, failed_at = "failed", colblock[c], t_bad
                        failed_port = name[len(colblock[c]) + 1:]
                        reason = f"non-finite value in '{name}'"
                        interrupted, exc, tb = False, None, None
                        j = j0 + row + 1
                        k = int(round(failed_at / h))
                if status != "ok":
                    break
                k = k1
                if on_chunk is not None:
                    on_chunk(T, j, colnames)
                if progress is not None:
                    progress(min(k, n_ticks), n_ticks)
            if status == "ok":  # a stop request in the last step: no later call raises it
                for name in order:
                    req = self.blocks[name].stop_request()
                    if req is not None:
                        status, failed_at, failed_block, reason = ("terminated", req[0], name,
                                                                   req[1])
                        break
        except KeyboardInterrupt:
            # the signal may land between a chunk's return (rows up to j written) and k's
            # advance: the time reached is at least that of the last row
            t_row = float(T[j - 1, 0]) if j > 0 else 0.0
            status, failed_at, reason, interrupted = "failed", max(min(k, n_ticks) * h,
                                                                   t_row), "interrupted", True
        finally:
            wall = _time.perf_counter() - wall0
            if setup_s is None:  # a signal during setup: the loop never started
                setup_s, wall = wall, 0.0
            if prep is not None:
                compiled_run.write_back(self, prep)
            for name in ready:
                try:
                    self.blocks[name].close()
                except Exception:  # noqa: BLE001 - close everything we can
                    pass
        if status in ("ok", "terminated"):
            for name in order:
                f = self.blocks[name].failure()
                if f is not None and (failed_at is None or f[0] < failed_at):
                    status, failed_at, failed_block, reason = "failed", f[0], name, f[1]
        df = pd.DataFrame(T[:j], columns=colnames, copy=False)  # T lives as long as df
        return RunResult(traces=df, status=status, failed_at=failed_at,
                         failed_block=failed_block, reason=reason, wall_s=wall,
                         ticks=min(k, n_ticks), interrupted=interrupted,
                         info=dict(step=h, t_end=t_end, log_every=log_every,
                                   schedule=list(order),
                                   engine="compiled" if prep is not None else "python",
                                   compile_s=prep.compile_s if prep is not None else 0.0,
                                   setup_s=setup_s,
                                   compiled_now=bool(prep is not None and prep.compiled)),
                         failed_port=failed_port, exception=exc, traceback=tb, source=src)
