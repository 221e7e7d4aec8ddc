"""Checking a diagram's wiring and scheduling it: connection endpoints (``blk.port[0:2]``),
ports, drivers, widths (fixed-point propagation), sample periods and the topological order of
the direct-feedthrough dependencies (an algebraic loop names every block on it). Used by
:meth:`legcosim.runner.engine.master.System.compile`, which keeps the result until the diagram
changes."""
from __future__ import annotations

import heapq
import math
import re
from dataclasses import dataclass

from legcosim.blocks.base import BlockError, did_you_mean

from legcosim.runner.core.errors import DiagramError, one_line

_CONN_RE = re.compile(r"[ \t]*([^.\s][^.]*?)\.(.+?)[ \t]*(?:\[[ \t]*(-?\d+)?[ \t]*(:)?[ \t]*"
                      r"(-?\d+)?[ \t]*\])?[ \t]*\Z")  # (blanks around: spaces and tabs only)
# A block's name: ASCII, so that no two names that differ for YAML are one for anything else
# (Unicode's NFKC folds "ｍotor" onto "motor"), and no newline hides at its end ("$" would).
BLOCK_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*")


def shown_name(name) -> str:
    """A name as an error message quotes it: on one line, control characters escaped."""
    return "'" + one_line(str(name)) + "'"


class WiringError(DiagramError):
    """A wiring problem found by :meth:`System.compile`. ``ref`` says what it is about:
    ``("block", name)``, ``("param", name, param)``, ``("conn", index)`` or ``("sim", key)``."""

    def __init__(self, message: str, ref: tuple = ()):
        super().__init__(message)
        self.ref = ref


@dataclass
class Endpoint:
    block: str
    port: str
    sel: slice | int | None = None

    def __str__(self) -> str:
        s = f"{self.block}.{self.port}"
        if isinstance(self.sel, int):
            s += f"[{self.sel}]"
        elif isinstance(self.sel, slice):
            s += f"[{'' if self.sel.start is None else self.sel.start}:" \
                 f"{'' if self.sel.stop is None else self.sel.stop}]"
        return s


def parse_endpoint(text: str) -> Endpoint:
    """``"blk.port"``, ``"blk.port[2]"`` or ``"blk.port[0:2]"``."""
    m = _CONN_RE.match(text)
    if not m:
        raise ValueError(f"'{text}' is not of the form block.port, block.port[i] or "
                         "block.port[a:b]")
    blk, port, a, colon, b = m.groups()
    sel: slice | int | None = None
    if colon:
        sel = slice(int(a) if a is not None else None, int(b) if b is not None else None)
    elif a is not None:
        sel = int(a)
    elif text.rstrip().endswith("]"):
        raise ValueError(f"'{text}': empty index")
    return Endpoint(blk, port, sel)  # as written: a port is the name its block declares


def topological_order(names: list[str], deps: dict[str, list[str]]) -> list[str]:
    """Depth-first post-order over the feedthrough dependencies, with an explicit stack (no
    recursion limit): each block after the blocks it reads at the same instant. Raises on a
    cycle, naming every block on it."""
    order: list[str] = []
    state = {n: 0 for n in names}  # 0 new, 1 on the stack, 2 done
    for root in names:
        if state[root]:
            continue
        stack, pos = [root], [0]
        state[root] = 1
        while stack:
            n = stack[-1]
            i = pos[-1]
            if i < len(deps[n]):
                pos[-1] = i + 1
                d = deps[n][i]
                if state[d] == 1:
                    cyc = stack[stack.index(d):] + [d]
                    e = WiringError("algebraic loop: " + " -> ".join(reversed(cyc)) +
                                    " (every block on the cycle has direct feedthrough; "
                                    "insert a stateful block such as unit_delay)",
                                    ("block", d))
                    e.cycle = list(reversed(cyc))
                    raise e
                if state[d] == 0:
                    state[d] = 1
                    stack.append(d)
                    pos.append(0)
            else:
                stack.pop()
                pos.pop()
                state[n] = 2
                order.append(n)
    return order


def port_index(system, ep: Endpoint, outputs: bool, idx: int) -> int:
    """The index of ``ep``'s port among its block's outputs (``outputs``) or inputs;
    WiringError (about connection ``idx``) for an unknown block or port."""
    if ep.block not in system.blocks:
        raise WiringError(f"unknown block '{ep.block}'{did_you_mean(ep.block, system.blocks)}",
                          ("conn", idx))
    blk = system.blocks[ep.block]
    ports = blk.out_ports if outputs else blk.in_ports
    names = [p.name for p in ports]
    if ep.port not in names:
        what = "output" if outputs else "input"
        known = ", ".join(names) if names else "none"
        raise WiringError(f"block '{ep.block}': unknown {what} port '{ep.port}'"
                          f"{did_you_mean(ep.port, names)} (known: {known})", ("conn", idx))
    return names.index(ep.port)


def check(system) -> dict:
    """Check the wiring of ``system`` (a :class:`~legcosim.runner.engine.master.System`) and schedule
    it: sample periods in ticks, one driver per input, port widths (set on the blocks, with
    each block's ``dt``), no algebraic loop. Returns ``dict(order=, driver=, period=)``:
    the schedule (a topological order of the direct-feedthrough dependencies), each input's
    ``(connection index, source endpoint, source port index)`` and each block's period;
    raises :class:`WiringError` naming what is wrong."""
    h = system.step
    names = list(system.blocks)
    period = _periods(system, names)
    _drop_unconnected(system, names)
    driver = _drivers(system, names)
    inw, outw = _widths(system, names, driver)
    _set_widths(system, names, driver, inw, outw)
    order = _schedule(system, names, driver)
    for n in names:
        system.blocks[n].dt = period[n] * h
    return dict(order=order, driver=driver, period=period)


def _periods(system, names) -> dict[str, int]:
    """Each block's sample period in ticks of the base step (1 without a sample time)."""
    h = system.step
    period: dict[str, int] = {}
    for n in names:
        st = system.sample_times[n]
        if st is None:
            period[n] = 1
            continue
        if not (isinstance(st, (int, float)) and math.isfinite(st) and st > 0):
            raise WiringError(f"block '{n}': sample time must be a positive number, got "
                              f"{st!r}", ("sample", n))
        r = round(st / h)
        if r < 1 or abs(r * h - st) > 1e-9 * st:
            raise WiringError(f"block '{n}': sample time {st:g} s is not an integer multiple "
                              f"of the step {h:g} s", ("sample", n))
        period[n] = r
    return period


def _drop_unconnected(system, names) -> None:
    """A block that can run with inputs no connection drives (an FMU's inputs keep their
    start values) drops them first."""
    connected = {(d.block, d.port) for _s, d in system.connections}
    for n in names:
        blk = system.blocks[n]
        drop = getattr(blk, "unconnected_inputs", None)
        missing = [p.name for p in blk.in_ports if (n, p.name) not in connected]
        if drop is not None and missing:
            try:
                drop(missing)
            except BlockError as e:
                raise WiringError(f"block '{n}': {e}", ("block", n)) from None


def _drivers(system, names) -> dict[tuple[str, int], tuple[int, Endpoint, int]]:
    """The one driver of each input: ``(block, input index) -> (connection index, source
    endpoint, source port index)``."""
    driver: dict[tuple[str, int], tuple[int, Endpoint, int]] = {}
    for ci, (s, d) in enumerate(system.connections):
        si = port_index(system, s, True, ci)
        di = port_index(system, d, False, ci)
        key = (d.block, di)
        if key in driver:
            first = driver[key][0]
            raise WiringError(f"input '{d}' has two drivers: '{system.connections[first][0]}' "
                              f"and '{s}'", ("conn", ci))
        driver[key] = (ci, s, si)
    for n in names:
        for pi, p in enumerate(system.blocks[n].in_ports):
            if (n, pi) not in driver:
                raise WiringError(f"block '{n}': input '{p.name}' is not connected",
                                  ("block", n))
    return driver


def _sel_width(w, sel, ci, ep):
    """The width of ``ep``'s selection ``sel`` (an index or a slice) of a width-``w`` port."""
    if w is None or sel is None:
        return w
    if isinstance(sel, int):
        if not -w <= sel < w:
            raise WiringError(f"'{ep}': index {sel} out of range for width {w}",
                              ("conn", ci))
        return 1
    k = len(range(*sel.indices(w)))
    if k < 1:
        raise WiringError(f"'{ep}': empty slice of a width-{w} port", ("conn", ci))
    return k


def _widths(system, names, driver) -> tuple[dict, dict]:
    """Every port's width, by fixed-point propagation through the blocks' ``widths``:
    ``(input widths, output widths)`` per block (None where still unknown).

    Passes in declaration order, as a sweep over every block would do, but each pass visits
    only the blocks whose drivers changed (a long chain listed in reverse order needs one
    pass per link, each of them short)."""
    outw: dict[str, list[int | None]] = {n: [None] * len(system.blocks[n].out_ports)
                                          for n in names}
    inw: dict[str, list[int | None]] = {}
    index = {n: i for i, n in enumerate(names)}
    consumers: dict[str, set[int]] = {n: set() for n in names}
    for (dn, _pi), (_ci, s, _si) in driver.items():
        consumers[s.block].add(index[dn])
    todo = list(range(len(names)))
    for _ in range(len(names) + 2):
        if not todo:
            break
        heapq.heapify(todo)
        later: set[int] = set()
        queued = set(todo)
        while todo:
            i = heapq.heappop(todo)
            queued.discard(i)
            n = names[i]
            blk = system.blocks[n]
            ins = []
            for pi in range(len(blk.in_ports)):
                ci, s, si = driver[(n, pi)]
                ins.append(_sel_width(outw[s.block][si], s.sel, ci, s))
            try:
                iw, ow = blk.widths(ins)
            except BlockError as e:
                raise WiringError(f"block '{n}': {e}", ("block", n)) from None
            for pi, (a, b) in enumerate(zip(ins, iw)):
                if a is not None and b is not None and a != b:
                    ci, s, _ = driver[(n, pi)]
                    raise WiringError(f"width mismatch: '{s}' gives {a} but '{n}."
                                      f"{blk.in_ports[pi].name}' takes {b}", ("conn", ci))
            if list(ow) != outw[n]:
                outw[n] = list(ow)
                for c in consumers[n]:
                    if c > i:
                        if c not in queued:
                            heapq.heappush(todo, c)
                            queued.add(c)
                    else:
                        later.add(c)
            inw[n] = list(iw)
        todo = sorted(later)
    return inw, outw


def _set_widths(system, names, driver, inw, outw) -> None:
    """Every width known (or an error naming the port), set on the blocks."""
    for n in names:
        blk = system.blocks[n]
        for pi, w in enumerate(inw[n]):
            if w is None:
                raise WiringError(f"block '{n}': cannot determine the width of input "
                                  f"'{blk.in_ports[pi].name}'", ("block", n))
        for pi, w in enumerate(outw[n]):
            if w is None or w < 1:
                raise WiringError(f"block '{n}': cannot determine the width of output "
                                  f"'{blk.out_ports[pi].name}'", ("block", n))
        # indexing a scalar port
        for pi in range(len(blk.in_ports)):
            ci, s, si = driver[(n, pi)]
            if s.sel is not None and outw[s.block][si] == 1:
                raise WiringError(f"'{s}': cannot index a scalar port", ("conn", ci))
        blk.in_widths = [int(w) for w in inw[n]]
        blk.out_widths = [int(w) for w in outw[n]]


def _schedule(system, names, driver) -> list[str]:
    """The schedule: a topological order over the direct-feedthrough edges.

    A loop closed by feedthrough a block only assumes (an FMU's outputs that declare no
    dependencies) is broken there with a one-step delay, as co-simulation masters do (the
    block says so); any other loop is an error."""
    def feedthrough_of(n):
        blk = system.blocks[n]
        out = []
        for pi, port in enumerate(blk.in_ports):
            if blk.kind in ("function", "sink") or port.feedthrough:
                src = driver[(n, pi)][1].block
                if src not in out:
                    out.append(src)
        return out

    deps: dict[str, list[str]] = {n: feedthrough_of(n) for n in names}
    while True:
        try:
            return topological_order(names, deps)
        except WiringError as e:
            cyc = getattr(e, "cycle", [])
            text = " -> ".join(cyc)
            broken = next((n for n in cyc[:-1] if getattr(
                system.blocks[n], "break_assumed_feedthrough", lambda _t: False)(text)), None)
            if broken is None:
                raise
            deps[broken] = feedthrough_of(broken)
