"""The fixed-step master.

A :class:`System` holds named block instances and connections. ``compile()`` checks the
wiring (ports, drivers, widths, sample times, algebraic loops) and computes the schedule once
(a topological order of the direct-feedthrough dependencies). ``run`` lays the diagram out as
data (:class:`.loop.Plan`: one signal vector, index arrays, the blocks' parameter and state
arrays) and walks it tick by tick. Time is kept as integer ticks: ``t = k * step``.

Each tick ``k``: every block whose sample hits (``k % n == 0``, ``n`` = its sample period in
base steps) computes its outputs in schedule order (the others hold theirs), the logged
signals are copied into the trace array, then every block with state advances by its own
period with the inputs of this tick held (zero-order hold). FMUs are ordinary stateful blocks
to the master: it knows nothing about the models it runs. After the outputs, every output is
checked for NaN/inf every tick: a non-finite value fails the run naming block, port and time.

The walker is one compiled loop (:mod:`.nbloop`) that calls each block's kernel functions
compiled once per function (:mod:`.jit`, cached on disk), or with ``engine="python"`` the same
functions called by Python; blocks without a kernel are called back in Python from either.
The traces are bit-identical. The loop runs in chunks of ticks; ``KeyboardInterrupt`` (SIGINT,
or SIGTERM turned into one by the CLI) stops it when its chunk (2000 ticks, milliseconds)
returns; the run then ends ``interrupted`` with the traces so far.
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

from legcosim.blocks.base import Block, StopSimulation, TerminateSimulation

from . import jit, loop, tracebudget, wiring
from .wiring import BLOCK_NAME, shown_name  # noqa: E402
from .wiring import Endpoint, WiringError, parse_endpoint  # noqa: F401 - imported from here too

MAX_TRACE_BYTES = 4_000_000_000  # the trace arrays alive in this process, together
ENGINES = ("auto", "compiled", "best", "python")  # auto = best = compiled when numba is there


def _new_kernels(plan) -> int:
    """How many of the plan's kernel functions this process has not compiled or loaded."""
    fns = {id(f): f for k in plan.kernels if k is not None for f in (k.outputs, k.update)
           if f is not None}
    return sum(1 for f in fns.values() if not jit.known(f))


@dataclass
class RunResult:
    """The outcome of a run: traces (``table``, a float array whose columns are ``columns``,
    ``time`` first; as a DataFrame: ``traces``), status and timing."""

    table: np.ndarray
    columns: list[str]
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
    traceback: str | None = None       # its traceback
    failure_sample: dict | None = None  # the failing block's sample (Block.failure_sample)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def traces(self):
        """The traces as a pandas DataFrame (made on first use: a run that only writes its
        folder never imports pandas)."""
        df = self.__dict__.get("_traces")
        if df is None:
            import pandas as pd

            df = self.__dict__["_traces"] = pd.DataFrame(self.table, columns=self.columns,
                                                         copy=False)
        return df


def _trace_array(n_rows: int, n_cols: int, at_most: int | None) -> np.ndarray:
    """The trace array of a run (``at_most`` rows when it drains its rows chunk by chunk),
    counted against the process's trace memory cap."""
    if at_most is not None:
        n_rows = min(n_rows, at_most)
    try:
        return tracebudget.allocate(n_rows, n_cols, MAX_TRACE_BYTES)
    except tracebudget.TraceCapError as e:
        raise WiringError(str(e), ("sim", "log_step")) from None


@dataclass
class _Reached:
    """How far a run got and how it ended, kept current as it goes, so that an interrupt
    anywhere reports the tick and the rows reached."""

    k: int = 0        # the next tick
    j: int = 0        # rows of the trace array written
    given: int = 0    # rows handed to on_chunk (T[:given])
    handed: int = 0   # rows handed over and cleared (keep=False)
    status: str = "ok"
    failed_at: float | None = None
    failed_block: str | None = None
    failed_port: str | None = None
    reason: str | None = None
    interrupted: bool = False
    exc: BaseException | None = None
    tb: str | None = None
    compile_s: float = 0.0
    compiled_now: bool = False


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
        self._compiled = None

    # -- building ---------------------------------------------------------------------
    def add(self, name: str, block: Block, sample_time: float | None = None) -> Block:
        if name in self.blocks:
            raise WiringError(f"duplicate block name '{name}'", ("block", name))
        if not isinstance(name, str) or not BLOCK_NAME.fullmatch(name):
            raise WiringError(f"block name {shown_name(name)} must be an ASCII identifier "
                              "(letters A-Z a-z, digits, _ and -; no dots)", ("block", name))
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
            on_chunk: Callable[[np.ndarray, int, list[str]], None] | None = None,
            keep: bool = True) -> RunResult:
        """Run from t = 0 to ``t_end``; returns a RunResult (status ``failed`` when a block
        raised, a signal became NaN/Inf or a monitor stopped the run). ``KeyboardInterrupt``
        ends the run with ``interrupted=True`` and the traces so far.

        ``progress(k, n_ticks)`` is called between chunks of ticks. ``on_chunk(T, j,
        columns)`` once before the first tick (``j = 0``) and after each chunk that ended
        without a failure, by either loop: rows ``T[:j]`` of the trace array (columns
        ``columns``, ``time`` first) are final (the run folder streams them to disk, see
        :class:`runner.store.stream.Stream`); once more after the run when rows came after its last
        call (a chunk that failed or was interrupted). ``keep=False`` (with ``on_chunk``): the
        run keeps no rows, so its memory does not grow with its length: the trace array holds
        one chunk, ``T[:j]`` are the rows since the previous call (after each call the array
        is cleared for the next chunk), and the result's ``table`` is empty (``info["rows"]``
        counts the rows logged).

        ``engine``: ``"python"`` (the kernels called by Python), ``"auto"`` (default, or
        ``$LEGCOSIM_ENGINE``; ``"best"`` and ``"compiled"`` alike, but ``"compiled"`` refuses to
        run without numba): the compiled loop, each kernel function compiled once (cached on
        disk); a block without a kernel, or whose kernel numba cannot compile, is called in
        Python from it (``info["interpreted"]``: block -> why).
        ``notify(message)`` hears that kernel functions are being compiled (not cached yet).
        ``info`` of the result says which engine ran and the compile/load time.
        """
        t_end, n_ticks = self._ticks(t_end)
        h = self.step
        comp = self.compile()
        log = self.log if log is None else log
        log_every = self._log_every()
        cols = self._columns(log)
        colnames, colblock, slot = loop.layout(self, comp, cols)
        drain = on_chunk is not None and not keep
        # keep=False: one chunk's rows (a chunk logs at most chunk // log_every + 1)
        T = _trace_array(n_ticks // log_every + 1, len(colnames),
                         chunk // log_every + 1 if drain else None)
        order = comp["order"]
        wall0 = _time.perf_counter()
        r = _Reached()
        setup_s = None  # known once the loop starts
        lp = plan = None
        ready: list[str] = []
        try:
            self._setup_blocks(order, r, ready)
            mode = engine or self.engine or os.environ.get("LEGCOSIM_ENGINE") or "auto"
            if mode not in ENGINES:
                raise WiringError(f"unknown engine {mode!r}; known: {', '.join(ENGINES)}",
                                  ("sim", "engine"))
            if r.status == "ok":
                plan, lp = self._prepare(comp, cols, slot, log_every, mode, notify, r)
            t_loop = _time.perf_counter()  # wall_s: the loop's; setup_s: setup, cache load
            setup_s, wall0 = t_loop - wall0 - r.compile_s, t_loop
            if r.status == "ok" and on_chunk is not None:
                on_chunk(T, 0, colnames)  # the trace array, before the first tick
            self._chunks(lp, plan, order, r, T, n_ticks, chunk, colnames, on_chunk, drain,
                         progress)
            if r.status == "ok":  # a stop request in the last step: no later call raises it
                self._stop_requested(order, r)
        except KeyboardInterrupt:
            # the signal may land between a chunk's return (rows up to j written) and k's
            # advance: the time reached is at least that of the last row
            t_row = float(T[r.j - 1, 0]) if r.j > 0 else 0.0
            r.status, r.failed_at, r.reason, r.interrupted = (
                "failed", max(min(r.k, n_ticks) * h, t_row), "interrupted", True)
        finally:
            wall = _time.perf_counter() - wall0
            if setup_s is None:  # a signal during setup: the loop never started
                setup_s, wall = wall, 0.0
            for name in ready:
                try:
                    self.blocks[name].close()
                except Exception:  # noqa: BLE001 - close everything we can
                    pass
        if on_chunk is not None and r.j > r.given:
            on_chunk(T, r.j, colnames)  # the rows of the chunk that failed or was interrupted
        if r.status in ("ok", "terminated"):
            self._earliest_failure(order, r)
        sample = None
        if r.status == "failed" and r.failed_block in self.blocks:
            sample = getattr(self.blocks[r.failed_block], "failure_sample", lambda: None)()
        return RunResult(table=T[:0] if drain else T[:r.j], columns=list(colnames),
                         failure_sample=sample,
                         status=r.status, failed_at=r.failed_at,
                         failed_block=r.failed_block, reason=r.reason, wall_s=wall,
                         ticks=min(r.k, n_ticks), interrupted=r.interrupted,
                         info=dict(step=h, t_end=t_end, log_every=log_every,
                                   rows=r.handed + r.j,
                                   schedule=list(order),
                                   engine="compiled" if lp is not None and lp.compiled
                                   else "python",
                                   compile_s=r.compile_s, setup_s=setup_s,
                                   compiled_now=r.compiled_now,
                                   interpreted=dict(plan.interpreted) if plan else {}),
                         failed_port=r.failed_port, exception=r.exc, traceback=r.tb)

    def _ticks(self, t_end) -> tuple[float, int]:
        """The end time (``t_end`` or the system's) and its number of ticks, checked."""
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
        return t_end, n_ticks

    def _log_every(self) -> int:
        """Log a row every so many ticks (``log_step`` / ``step``, checked)."""
        if self.log_step is None:
            return 1
        h = self.step
        r = round(self.log_step / h)
        if r < 1 or abs(r * h - self.log_step) > 1e-9 * self.log_step:
            raise WiringError(f"log step {self.log_step:g} s is not an integer multiple of "
                              f"the step {h:g} s", ("sim", "log_step"))
        return r

    def _setup_blocks(self, order, r: _Reached, ready: list[str]) -> None:
        """``setup()`` of every block in schedule order (``ready``: those to close); the
        first that fails fails the run at t = 0."""
        for name in order:
            try:
                self.blocks[name].setup()
            except Exception as e:  # noqa: BLE001 - reported in the result
                r.status, r.failed_at, r.failed_block = "failed", 0.0, name
                r.reason = f"setup failed: {type(e).__name__}: {e}"
                r.exc, r.tb = e, "".join(_traceback.format_exception(e))
                ready.append(name)
                break
            ready.append(name)

    def _prepare(self, comp, cols, slot, log_every, mode, notify, r: _Reached):
        """The diagram as data and its loop: compiled (kernels compiled or loaded from the
        cache, ``r.compile_s``) unless ``mode`` is ``python`` or numba is missing."""
        plan = loop.Plan(self, comp, cols, slot)
        use = mode != "python" and jit.available()
        if mode == "compiled" and not use:
            raise WiringError("cannot compile the step loop: numba is not installed",
                              ("sim", "engine"))
        before = dict(jit.stats)
        if use and notify is not None:
            new = _new_kernels(plan)
            if new:
                notify(f"compiling {new} kernel function{'s' if new != 1 else ''} "
                       "(once, then cached)")
        t_c = _time.perf_counter()
        lp = loop.Loop(plan, log_every, compiled=use)
        while jit.notes:  # what the cache did (a corrupt entry rebuilt, refused)
            m = jit.notes.pop(0)
            if notify is not None:
                notify(m)
        # compiling or loading the kernels and the loop (numba's import included)
        r.compile_s = _time.perf_counter() - t_c if use else 0.0
        r.compiled_now = jit.stats["compiled"] > before["compiled"]
        return plan, lp

    def _chunks(self, lp, plan, order, r: _Reached, T, n_ticks, chunk, colnames, on_chunk,
                drain, progress) -> None:
        """The loop over chunks of ticks until the end or a failure; after each chunk the
        rows go to ``on_chunk`` and the ticks to ``progress``."""
        while r.status == "ok" and r.k <= n_ticks:
            k1 = min(r.k + chunk, n_ticks + 1)
            try:
                with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                    # (non-finite values fail the run below, with one line)
                    r.j = lp.chunk(r.k, k1, n_ticks, T, r.j)
            except loop.Fail as f:
                self._failed(f, plan, order, r)
            if r.status != "ok":
                break
            r.k = k1
            if on_chunk is not None:
                on_chunk(T, r.j, colnames)
                r.given = r.j
                if drain:  # the hook has the rows: the array takes the next chunk's
                    T[:r.j] = np.nan
                    r.handed, r.j, r.given = r.handed + r.j, 0, 0
            if progress is not None:
                progress(min(r.k, n_ticks), n_ticks)

    def _failed(self, f, plan, order, r: _Reached) -> None:
        """What a chunk that stopped (:class:`.loop.Fail`) says: the tick, the block (or the
        non-finite signal), the reason; a block's stop request ends it ``terminated``."""
        r.k, r.j = f.k, f.j
        r.failed_at = f.k * self.step
        r.status = "failed"
        if isinstance(f.exc, loop.NonFinite):
            where = plan.first_nonfinite()
            r.failed_block, r.failed_port = where if where else (None, None)
            r.reason = (f"non-finite value in '{r.failed_block}.{r.failed_port}'"
                        if where else "non-finite value")
            return
        r.failed_block = order[f.c] if 0 <= f.c < len(order) else None
        if isinstance(f.exc, KeyboardInterrupt):
            r.interrupted, r.reason = True, "interrupted"
        elif isinstance(f.exc, StopSimulation):
            # a kernel raises the bare class: the block states the reason
            why_stop = self.blocks[r.failed_block].failure() \
                if r.failed_block is not None else None
            r.reason = str(f.exc) or (why_stop[1] if why_stop else "stopped")
        else:
            r.reason = f"{type(f.exc).__name__}: {f.exc}"
            r.exc = f.exc
            r.tb = "".join(_traceback.format_exception(f.exc))
        if isinstance(f.exc, TerminateSimulation):
            r.status = "terminated"

    def _stop_requested(self, order, r: _Reached) -> None:
        """A block's request to stop in the last step ends the run ``terminated``."""
        for name in order:
            req = self.blocks[name].stop_request()
            if req is not None:
                r.status, r.failed_at, r.failed_block, r.reason = ("terminated", req[0], name,
                                                                   req[1])
                break

    def _earliest_failure(self, order, r: _Reached) -> None:
        """A failure a block reports itself (a monitor) before the run's end fails the run
        at its own time."""
        for name in order:
            f = self.blocks[name].failure()
            if f is not None and (r.failed_at is None or f[0] < r.failed_at):
                r.status, r.failed_at, r.failed_block, r.reason = "failed", f[0], name, f[1]
