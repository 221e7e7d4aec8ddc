"""Several threshold searches at once, sharing one pool of worker processes.

Each search keeps a bracket ``[a, b]``: ``a`` the largest value that passed (below every
failure), ``b`` the smallest that failed. A free worker gets the next value of the search
with the most work left, so the cores stay busy while one search waits for a long run; each
search mostly bisects (one probe at a time halves its bracket, the most a run can do), and
gets a second probe in parallel when no other search needs the worker, or when its runs one
after the other would take longer than all the work left spread over the workers (its mean
run time counts: a search of slow runs is the critical path).

Before a bracket exists a search probes ``lo`` and ``hi``, or, with a ``guess``, the values
``guess -/+ spread`` and then ever farther (``spread`` doubling) until one passes and one
fails; ``known`` results (runs done already with the same diagram and overrides, e.g. a
figure's) count as probes. With ``passes_above`` the roles of the two sides swap (the
search runs on -value). Every bound of the final bracket is a run's result, so a guess
only changes how many runs the search takes, never what it may conclude. A search may wait
for an earlier one (``after``): it starts once that one is done, its guess ``guess_scale``
times that search's result (a variant of a diagram, around the diagram's own threshold).
"""
from __future__ import annotations

import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from typing import Any, Callable

from legcosim.runner.core.errors import DiagramError


@dataclass
class Spec:
    """One search: the largest ``param`` in ``[lo, hi]`` for which ``path`` passes."""

    path: str
    param: str
    lo: float
    hi: float
    tol: float = 0.5
    overrides: tuple = ()
    guess: float | None = None      # a value believed near the threshold
    spread: float | None = None     # first half-width around the guess (default 2 tol)
    known: tuple = ()               # ((value, passed), ...) from earlier runs
    passes_above: bool = False      # runs pass above the threshold and fail below it
    engine: str | None = None       # as for search.probe ("best": compiled when it can be)
    after: int | None = None        # index of an earlier search this one waits for: its
    guess_scale: float = 1.0        # guess is then guess_scale x that search's threshold


class _State:
    def __init__(self, spec: Spec, max_pending: int):
        s = spec
        if not (math.isfinite(s.lo) and math.isfinite(s.hi) and s.lo < s.hi):
            raise DiagramError(f"--lo {s.lo} and --hi {s.hi} must be finite with lo < hi",
                               "<command line>")
        if not s.tol > 0:
            raise DiagramError("--tol must be > 0", "<command line>")
        self.sign = -1.0 if s.passes_above else 1.0
        if s.passes_above:  # internally the search is on x = -value
            s = replace(s, lo=-s.hi, hi=-s.lo, guess=None if s.guess is None else -s.guess,
                        known=tuple((-v, p) for v, p in s.known), passes_above=False)
        self.spec = s
        self.waiting = s.after is not None
        self.ok = [float(v) for v, p in s.known if p and s.lo <= v <= s.hi]
        self.bad = [float(v) for v, p in s.known if not p and s.lo <= v <= s.hi]
        self.reused = len(self.ok) + len(self.bad)
        self.probes: list[dict] = []
        self.errors: list[dict] = []
        self.pending: dict[float, str] = {}   # value -> "down" | "up" | "mid"
        self.max_pending = max(1, max_pending)
        self.set_guess(s.guess)
        sp = s.spread if s.spread is not None else 2.0 * s.tol
        self.step = {"down": sp, "up": sp}
        self.t0 = time.perf_counter()
        self.wall = 0.0
        self.finished = False

    def set_guess(self, g) -> None:
        s = self.spec
        self.guess = None if g is None or not math.isfinite(g) else min(max(g, s.lo), s.hi)

    def start_after(self, other: "_State") -> None:
        """``other`` (the search this one waits for) is done: start, around its result."""
        self.waiting = False
        self.t0 = time.perf_counter()
        if other.errors:
            return
        a, b = (None if x is None else other.sign * x for x in other.bracket())
        v = a if b is None else b if a is None else 0.5 * (a + b)
        if v is not None:
            self.set_guess(self.sign * self.spec.guess_scale * v)

    def bracket(self):
        b = min(self.bad, default=None)
        a = max((v for v in self.ok if b is None or v < b), default=None)
        return a, b

    def done(self) -> bool:
        if self.errors:
            return True
        s = self.spec
        a, b = self.bracket()
        if b is not None and b <= s.lo:
            return True          # lo fails
        if b is None and a is not None and a >= s.hi:
            return True          # hi passes
        if a is None or b is None:
            return False
        return b - a <= s.tol or not a < a + (b - a) / 2 < b

    def remaining(self) -> float:
        """Runs left, roughly: bisection of the bracket (of the range while unbracketed)."""
        a, b = self.bracket()
        s = self.spec
        if a is None or b is None:
            return 1.0 + math.log2(max(1.0, (s.hi - s.lo) / s.tol))
        return math.log2(max(1.0, (b - a) / s.tol))

    def run_s(self, default: float) -> float:
        """Mean wall time of this search's runs so far."""
        w = [p["wall_s"] for p in self.probes if p.get("wall_s") is not None]
        return sum(w) / len(w) if w else default

    def bisecting(self) -> bool:
        a, b = self.bracket()
        return a is not None and b is not None

    def next_value(self, k: int = 1) -> tuple[float, str] | None:
        """The next value worth probing now, or None; ``k``: how many probes this search
        gets now (with none out, the first of ``k`` equally spaced ones: the others follow as
        midpoints of the largest gaps)."""
        if self.waiting or self.done() or len(self.pending) >= self.max_pending:
            return None
        s = self.spec
        a, b = self.bracket()
        if a is None or b is None:
            dirs = self.pending.values()
            for d, need in (("down", a is None), ("up", b is None)):
                if not need or d in dirs:
                    continue
                g = self.guess
                if d == "down":
                    v = s.lo if g is None else \
                        max(s.lo, (g if b is None else min(b, g)) - self.step[d])
                    if b is not None and not v < b:
                        continue
                else:
                    v = s.hi if g is None else \
                        min(s.hi, (g if a is None else max(a, g)) + self.step[d])
                    if a is not None and not v > a:
                        continue
                if v in self.pending or v in self.ok or v in self.bad:
                    continue
                return v, d
            return None
        pts = sorted({a, b} | {v for v in self.pending if a < v < b})
        w, i = max((pts[k + 1] - pts[k], k) for k in range(len(pts) - 1))
        if w <= s.tol and self.pending:
            return None          # the pending probe will do
        v = pts[i] + w / (k + 1 if len(pts) == 2 else 2)
        if not pts[i] < v < pts[i + 1]:
            return None
        return v, "mid"

    def record(self, v: float, how: str, row: dict) -> None:
        self.pending.pop(v, None)
        self.probes.append(row)
        v0 = self.sign * v + 0.0
        if row["status"] == "error":
            if not row.get("crashed"):
                raise DiagramError(f"run with {self.spec.param}={v0!r} is invalid: "
                                   f"{row['error']}", self.spec.path)
            self.errors.append(row)
        elif row["status"] == "ok":
            self.ok.append(v)
        else:
            self.bad.append(v)
        if how in self.step:
            self.step[how] *= 2.0
        if not self.finished and self.done():
            self.finished = True
            self.wall = time.perf_counter() - self.t0


def _probe_job(args):
    from .probe import probe

    path, param, value, extra, engine = args
    r = probe(path, list(extra) + [f"{param}={value!r}"], engine=engine)
    r["value"] = value
    return r


def run(specs: list[Spec], workers: int = 1, executor=None,
        progress: Callable[[int, list], None] | None = None,
        on_done: Callable[[int, Any], None] | None = None) -> list:
    """Run the searches; returns one :class:`Threshold` per spec.

    ``executor``: a process pool to use (else one of ``workers`` processes is made, or, with
    one worker, the runs are made in this process). ``progress(runs_done, states)`` after
    each run; ``on_done(i, threshold)`` as soon as search ``i`` is done (while the others
    go on). A run that kills its worker ends that search with ``errors``; the others go on
    in a fresh pool.
    """
    n = max(1, workers)
    for i, s in enumerate(specs):
        if s.after is not None and not 0 <= s.after < i:
            raise ValueError(f"search {i} waits for search {s.after}: only for an earlier one")
    sr = _Searches(specs, n, progress, on_done)
    sr.tell()
    if executor is None and n == 1:
        sr.here()
    else:
        sr.pooled(executor)
    return [_result(st) for st in sr.states]


class _Searches:
    """The searches of one :func:`run`: which probe goes next to a free worker
    (:meth:`pick`), and the runs made here (:meth:`here`) or in a pool (:meth:`pooled`)."""

    def __init__(self, specs, n, progress, on_done):
        self.specs, self.n, self.progress, self.on_done = specs, n, progress, on_done
        self.states = [_State(s, n) for s in specs]
        self.done_runs = 0
        self.told: set = set()

    @staticmethod
    def crash_row(st, v, why):
        return dict(status="error", error=why, crashed=True, value=st.sign * v + 0.0)

    @staticmethod
    def job(st, v):
        s = st.spec
        return (s.path, s.param, st.sign * v + 0.0, tuple(s.overrides), s.engine)

    def pick(self, free: int):
        """``(search, (value, how))`` of the next probe for ``free`` free workers, or None."""
        states, n = self.states, self.n
        for st, sp in zip(states, self.specs):  # a search waiting for one that is done starts
            if st.waiting and states[sp.after].done():
                st.start_after(states[sp.after])
        # a search whose runs one after the other would take longer than all the work left
        # spread over the workers is the critical path: it gets probes in parallel
        done = [p["wall_s"] for st in states for p in st.probes if p.get("wall_s")]
        mean = sum(done) / len(done) if done else 1.0
        chain = {st: st.remaining() * st.run_s(mean) for st in states
                 if not st.done() and not st.waiting}
        live = sorted(chain, key=lambda st: -chain[st])
        wait = [st for st in states if st.waiting]  # their work is left too
        share = (sum(chain.values()) + sum(st.remaining() * st.run_s(mean) for st in wait)) / n
        waiting = len(wait)
        eager = [st for st in live
                 if not (st.pending and st.bisecting()) or chain[st] > share]
        for spec_only in (True, False):
            for st in live:
                if spec_only and st not in eager:
                    continue     # bisecting, one probe out: others first
                # slots no other search wants go to this one: its first probe makes room
                # (a search that waits counts as one that wants a worker: it soon will)
                k = max(1, free - (len(eager) + waiting - 1)) if st in eager else 1
                nv = st.next_value(k)
                if nv is not None:
                    return st, nv
        return None

    def tell(self):
        for i, st in enumerate(self.states):
            if self.on_done is not None and i not in self.told and st.done() and \
                    not st.pending:
                self.told.add(i)
                self.on_done(i, _result(st))

    def finish_one(self, st, v, how, row):
        st.record(v, how, row)
        self.done_runs += 1
        if self.progress is not None:
            self.progress(self.done_runs, self.states)
        self.tell()

    def here(self) -> None:
        """Every probe in this process, one after the other."""
        while (nxt := self.pick(1)) is not None:
            st, (v, how) = nxt
            st.pending[v] = how
            try:
                row = _probe_job(self.job(st, v))
            except Exception as e:  # noqa: BLE001 - a row, not a crash
                row = self.crash_row(st, v, f"{type(e).__name__}: {e}")
            self.finish_one(st, v, how, row)

    def pooled(self, executor) -> None:
        """The probes in a process pool (``executor``, or pools of our own: a fresh one after
        a run kills its worker)."""
        from .probe import quiet_worker, run_alone

        n = self.n
        made: list = []

        def fresh():
            p = ProcessPoolExecutor(max_workers=n, initializer=quiet_worker, initargs=(n,))
            made.append(p)
            return p

        ex = fresh() if executor is None else executor
        futs: dict[Any, tuple] = {}
        try:
            while True:
                while len(futs) < n and (nxt := self.pick(n - len(futs))) is not None:
                    st, (v, how) = nxt
                    st.pending[v] = how
                    futs[ex.submit(_probe_job, self.job(st, v))] = (st, v, how)
                if not futs:
                    break
                ready, _ = wait(list(futs), return_when=FIRST_COMPLETED)
                broken = []
                for f in ready:
                    st, v, how = futs.pop(f)
                    try:
                        row = f.result()
                    except BrokenProcessPool:
                        broken.append((st, v, how))
                        continue
                    except Exception as e:  # noqa: BLE001 - a row, not a crash
                        row = self.crash_row(st, v, f"{type(e).__name__}: {e}")
                    self.finish_one(st, v, how, row)
                if broken:
                    # the pool is dead and does not say whose run killed it: every run that
                    # was in it again, each alone, then a fresh pool for the rest
                    broken += [futs.pop(f) for f in list(futs)]
                    for st, v, how in broken:
                        res, why = run_alone(_probe_job, self.job(st, v))
                        self.finish_one(st, v, how,
                                        res if why is None else self.crash_row(st, v, why))
                    ex = fresh()
        finally:
            for p in made:
                p.shutdown(wait=True, cancel_futures=True)


def _result(st: _State):
    if not st.finished:
        st.wall = time.perf_counter() - st.t0
    if st.errors:
        return Threshold(None, None, len(st.probes), st.wall, st.probes, errors=st.errors,
                         reused=st.reused)
    a, b = (None if x is None else st.sign * x + 0.0 for x in st.bracket())
    return Threshold(a, b, len(st.probes), st.wall, st.probes, reused=st.reused)


@dataclass
class Threshold:
    """Result of :func:`threshold`: the largest passing value found, and the bracket."""

    threshold: float | None   # largest value that passed (None: even ``lo`` failed)
    lowest_failure: float | None  # smallest value that failed (None: even ``hi`` passed)
    runs: int
    wall_s: float
    probes: list[dict] = field(default_factory=list)
    errors: list[dict] = field(default_factory=list)  # probes whose process died
    reused: int = 0           # earlier runs (``known``) the search started from

    def as_dict(self) -> dict:
        d = dict(threshold=self.threshold, lowest_failure=self.lowest_failure,
                 runs=self.runs, wall_s=round(self.wall_s, 3))
        if self.reused:
            d["reused_runs"] = self.reused
        if self.errors:
            d["errors"] = [dict(value=e["value"], error=e["error"]) for e in self.errors]
        return d


def threshold(path: str, param: str, lo: float, hi: float, tol: float = 0.5,
              workers: int | None = None, overrides: list[str] | tuple = (),
              executor=None, progress: Callable | None = None, guess: float | None = None,
              spread: float | None = None, known=(), engine: str | None = None) -> Threshold:
    """The largest value of ``param`` (``block.param``) in ``[lo, hi]`` for which the run
    does not fail, assuming runs pass below and fail above a single threshold.

    ``lo`` and ``hi`` are probed first (or, with a ``guess``, values around it, farther
    and farther until one passes and one fails; ``known``: ``(value, passed)`` pairs of
    earlier runs with the same diagram and overrides). Then the bracket between the highest
    passing and the lowest failing value is bisected until it is at most ``tol`` wide (or
    no float is left inside), ``workers`` runs at a time (see :func:`run`).
    ``progress(runs, bracket_width)`` is called after each run; ``engine`` as for
    :func:`probe`.

    A probe whose process dies (a segfault or ``exit()`` in an FMU) ends the search: the
    result then has ``errors`` (rows with the value and why) and no threshold.
    """
    spec = Spec(path, param, lo, hi, tol, tuple(overrides), guess, spread,
                        tuple(known), engine=engine)
    cb = None
    if progress is not None:
        def cb(runs, states):
            a, b = states[0].bracket()
            progress(runs, None if a is None or b is None else b - a)
    workers = max(1, workers or os.cpu_count() or 1)
    return run([spec], workers, executor, cb)[0]
