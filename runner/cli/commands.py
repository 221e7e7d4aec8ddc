"""``legcosim`` command line: parses arguments and calls library functions.

Exit status: 0 ok, 1 run failed (or compare found differences, or a sweep had failed or
invalid runs), 2 invalid input (also: the run folder is locked or cannot be written),
130 interrupted by SIGINT (Ctrl-C), 143 stopped by SIGTERM.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import time

from legcosim.runner.core.errors import DiagramError, one_line

EXIT_OK, EXIT_FAILED, EXIT_INVALID, EXIT_INTERRUPTED = 0, 1, 2, 130


class _Progress:
    """A tqdm bar that appears only when a run has taken more than ~2 s and stderr is a
    terminal."""

    def __init__(self, enabled: bool):
        self.enabled = enabled and sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.bar = None

    def __call__(self, k: int, n: int) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            if time.perf_counter() - self.t0 < 2.0:
                return
            from tqdm import tqdm

            self.bar = tqdm(total=n, unit="tick", unit_scale=True, leave=False)
        self.bar.update(k - self.bar.n)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _default_out(diagram: str) -> str:
    """``runs/STEM-YYYYmmdd-HHMMSS`` (``-2``, ``-3``, ... if taken)."""
    stem = os.path.splitext(os.path.basename(diagram.split(":")[-1]))[0] or "run"
    base = os.path.join("runs", f"{stem}-{time.strftime('%Y%m%d-%H%M%S')}")
    out, k = base, 1
    while os.path.exists(out):
        k += 1
        out = f"{base}-{k}"
    return out


@contextlib.contextmanager
def native_stdout_to_stderr():
    """While blocks run, file descriptor 1 is legcosim's stderr: native code that prints (an
    FMU's printf) cannot mix into legcosim's own output (``--json``, tables)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    os.dup2(2, 1)
    try:
        yield
    finally:
        try:
            import ctypes

            ctypes.CDLL(None).fflush(None)  # C stdio buffers go to stderr, not later to stdout
        except (OSError, AttributeError):
            pass
        os.dup2(saved, 1)
        os.close(saved)


def _cmd_run(a) -> int:
    from . import guard as cli_exit

    if a.out is None:
        a.out = _default_out(a.diagram)
    # the `legcosim` command runs in a child it observes: native code that ends the process
    # (_exit(), a crash) is reported as a failed run with its folder marked incomplete
    return cli_exit.observed(lambda: _run(a), a.out, a.diagram,
                             enabled=getattr(a, "observe", False))


def _run(a) -> int:
    from legcosim.runner.api import library as api

    prog = _Progress(not a.quiet)
    import faulthandler

    if not faulthandler.is_enabled():  # a segfault in native code (an FMU) says where
        faulthandler.enable()
    from . import guard as cli_exit

    cli_exit.install()  # exit() in native code during the run: a failed run, exit 1
    try:
        with native_stdout_to_stderr(), cli_exit.watch_signals():
            loaded, res = api.run(a.diagram, overrides=a.set or (), t_end=a.t_end,
                                  step=a.step, out=a.out, force=a.force, progress=prog,
                                  engine=a.engine, notify=lambda m: _notice(m, a.quiet),
                                  isolate=a.isolate_fmus, log_step=a.log_step, csv=a.csv,
                                  keep=False, strict=a.strict)
    finally:
        prog.close()
    rt = loaded.t_end / res.wall_s if res.wall_s > 0 else float("inf")
    where = f" -> {one_line(a.out)}" if a.out else ""
    slow = res.info.get("interpreted") if res.info.get("engine") == "compiled" else None
    if slow and not a.quiet:
        print("note: ran in Python inside the compiled loop: " + "; ".join(
            f"block '{n}' ({why})" for n, why in slow.items()), file=sys.stderr)
    from legcosim.runner.core import signals

    if res.interrupted:
        what = "stopped by SIGTERM" if signals.received() == signal.SIGTERM else "interrupted"
        print(f"{what} at t = {res.failed_at:.6g} s; partial traces kept{where}",
              file=sys.stderr)
        return signals.exit_status(EXIT_INTERRUPTED)
    if signals.received() is not None:  # the run had finished: the signal came while writing
        print(f"interrupted after the run; its folder was written completely{where}",
              file=sys.stderr)
        return signals.exit_status(EXIT_INTERRUPTED)
    if res.status == "terminated":  # the model asked to stop: a clean end
        if a.quiet:
            print(a.out)  # -q: only where the run is, for scripts
        else:
            print(f"terminated at t = {res.failed_at:.6g} s by block '{res.failed_block}': "
                  f"{res.reason}{where}")
        return EXIT_OK
    if res.status != "ok":
        blk = f"block '{res.failed_block}'" if res.failed_block else "the run"
        print(f"{one_line(a.diagram)}: run failed at t = {res.failed_at:.6g} s in {blk}: "
              f"{one_line(str(res.reason))}"
              f"{where}", file=sys.stderr)
        if a.debug and res.traceback:
            print(res.traceback, end="", file=sys.stderr)
        return EXIT_FAILED
    if a.quiet:
        print(a.out)  # -q: only where the run is, for scripts
    else:
        how = ""
        if res.info.get("engine") == "compiled":
            how = (f"; compiled, kernels compiled now in {res.info['compile_s']:.1f} s"
                   if res.info.get("compiled_now") else
                   f"; compiled, kernels from the cache in {res.info['compile_s']:.2f} s")
        speed = f"{rt:.1f}" if rt >= 1 else f"{rt:.2g}"  # 0.018x, not 0.0x
        print(f"ok: {loaded.t_end:g} s simulated in {res.wall_s:.3f} s ({speed}x real time"
              f"{how}; setup {res.info.get('setup_s', 0.0):.2f} s){where}")
    return EXIT_OK


def _notice(message: str, quiet: bool) -> None:
    """What the engine says while it prepares a run, on stderr: that kernels are being
    compiled (not with ``-q``), and what the cache did (always)."""
    if not (quiet and message.startswith("compiling ")):
        print(message, file=sys.stderr)


def _cmd_validate(a) -> int:
    from legcosim.runner.loader import diagram
    from legcosim.runner.fmu.description import strict_fmus

    with strict_fmus(a.strict):
        loaded = diagram.load(a.diagram, overrides=a.set or ())
    n = len(loaded.system.blocks)
    print(f"{one_line(a.diagram)}: ok ({n} blocks, {len(loaded.system.connections)} connections)")
    if a.schedule:
        print("execution order (outputs each tick in this order, then the state updates):")
        for i, r in enumerate(loaded.system.schedule()):
            rate = "every step" if r["period"] == 1 else f"every {r['period']} steps"
            print(f"  {i + 1:>3}. {r['name']:<16} {r['type']:<18} {r['kind']:<9} "
                  f"{rate} ({r['sample_time']:g} s){', updates' if r['update'] else ''}"
                  f"{', kernel' if r['kernel'] else ''}")
        rows = loaded.system.schedule()
        python = [r["name"] for r in rows if not r["kernel"]]
        print("compiled loop: every block has a kernel" if not python else
              f"compiled loop: {len(python)} block(s) without a kernel run in Python: "
              f"{', '.join(python)}")
    return EXIT_OK


def _cmd_blocks(a) -> int:
    from legcosim.blocks import BlockError, registry  # not the loader: starts faster

    try:
        reg = registry()
    except BlockError as e:
        raise DiagramError(str(e), "<installed blocks>") from None
    if not a.type:
        width = max(len(t) for t in reg)
        for t, cls in reg.items():
            print(f"{t:<{width}}  {cls.kind:<8}  {cls.describe()['summary']}")
        print("\n`legcosim blocks TYPE` describes one: ports, parameters (units, defaults), "
              "equations")
        return EXIT_OK
    if a.type not in reg:
        from legcosim.blocks.base import did_you_mean

        raise DiagramError(f"unknown block type '{a.type}'{did_you_mean(a.type, reg)}",
                           "<command line>")
    d = reg[a.type].describe()
    print(f"{d['type']} ({d['kind']}): {d['summary']}\n")

    def table(title, rows):
        print(f"{title}:")
        if not rows:
            print("  (none)")
        w = [max([0] + [len(r[i]) for r in rows]) for i in range(3)]
        for r in rows:
            print(f"  {r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]}".rstrip())

    def default(v):
        return f"{v:.6g}" if isinstance(v, float) else repr(v)

    for title in ("inputs", "outputs"):
        table(title, [(n, f"width {w}", f"[{u}]" if u else "", doc) for n, w, u, doc in d[title]]
              if d[title] or a.type != "fmu" else [(f"the FMU's {title}", "", "", "")])
    table("parameters", [(n, f"= {default(v)}", f"[{u}]" if u else "", doc)
                         for n, v, u, doc in d["params"]])
    first, _, rest = d["doc"].partition("\n\n")
    if " ".join(first.split()) != d["summary"]:  # the header cut the first paragraph short
        rest = first + ("\n\n" + rest if rest.strip() else "")
    if rest.strip():
        print("\n" + rest)
    return EXIT_OK


def _cmd_show(a) -> int:
    from legcosim.runner.loader import diagram
    from legcosim.runner.view import show as view

    print(view.show(diagram.load(a.diagram, overrides=a.set or ())))
    return EXIT_OK


def _cmd_draw(a) -> int:
    from legcosim.runner.loader import diagram
    from legcosim.runner.view import show as view

    loaded = diagram.load(a.diagram, overrides=a.set or ())
    engine = view.draw(loaded, a.output, engine=a.engine, title=a.title)
    print(f"{a.output} ({engine})")
    return EXIT_OK


def _cmd_diagrams(a) -> int:
    from legcosim.runner.loader import includes

    if a.copy is None:
        items = includes.shipped()
        width = max(len(n) for n, _, _ in items)
        for name, _, desc in items:
            print(f"{name:<{width}}  {desc}")
        print(f"\nrun one by name (`legcosim run {items[0][0]}`), include one or a part as "
              f"`{includes.PREFIX}parts/legs.yaml`, or copy them all to edit: "
              "`legcosim diagrams --copy DIR`")
        return EXIT_OK
    for p in includes.copy_shipped(a.copy, force=a.force):
        print(p)
    return EXIT_OK


def _flag_incomplete(run: str, df, meta: dict) -> bool:
    """A note on stderr when ``run`` (read with --incomplete) is not a complete run."""
    if os.path.isdir(run) and (not meta or meta.get("status") == "incomplete"):
        t = f", up to t = {df['time'].iloc[-1]:.6g} s" if len(df) else ""
        print(f"note: {run}: an incomplete run ({len(df)} rows{t})", file=sys.stderr)
        return True
    return False


def _columns(runs: list[str], entries) -> list:
    """Per run, the trace columns that ``entries`` (signals, ports, expressions) read (None:
    all of them; see :func:`runner.store.runs.columns_needed`)."""
    from legcosim.runner.store import runs as _runs
    from legcosim.runner.store import folder as store

    if not entries:
        return [None] * len(runs)
    return _runs.columns_needed([store.columns_of(r) for r in runs], entries)


def _cmd_compare(a) -> int:
    from legcosim.runner.view import compare, plot
    from legcosim.runner.store import folder as store

    if a.signals:  # "hip.x,hip.z" as plot takes it, or "hip.x hip.z"
        a.signals = [e.strip() for s in a.signals for e in s.split(",") if e.strip()]
    ca, cb = _columns([a.run_a, a.run_b], a.signals)
    da, ma = store.read_run(a.run_a, allow_incomplete=a.incomplete, columns=ca)
    db, mb = store.read_run(a.run_b, allow_incomplete=a.incomplete, columns=cb)
    units = {**(mb or {}).get("units", {}), **(ma or {}).get("units", {})}
    _flag_incomplete(a.run_a, da, ma)
    _flag_incomplete(a.run_b, db, mb)
    if a.plot:
        from legcosim.runner.view.plot import check_output

        check_output(a.plot)
    cmp = compare.compare(da, db, ma, mb, signals=a.signals, rtol=a.rtol, atol=a.atol,
                          interpolate=a.interpolate, allow_failed=a.allow_failed)
    table = cmp.table
    if a.only_failed:
        table = table[~table["passed"]]
    if a.json:
        rec = compare.to_records(cmp)
        if a.only_failed:
            rec["signals"] = [r for r in rec["signals"] if not r["passed"]]
        print(json.dumps(rec, allow_nan=False))
    elif not a.all:  # what matters, in at most 15 lines
        print("\n".join(compare.summary(cmp, (a.run_a, a.run_b), units)))
    else:
        import pandas as pd

        from legcosim.runner.loader.portunits import column_unit

        for line in cmp.problems:
            print(f"FAIL: {line}")
        for line in cmp.notes:
            print(f"note: {line}")
        if len(table):
            table = table.copy()
            table.insert(table.columns.get_loc("max_abs") + 1, "unit",
                         [column_unit(units, c) or "-" for c in table["signal"]])
            t6 = lambda x: "-" if x != x else f"{x:.6g}"  # noqa: E731
            with pd.option_context("display.max_rows", None, "display.width", 200):
                print(table.to_string(index=False, na_rep="-", formatters={
                    "max_abs": "{:.3e}".format, "max_rel": "{:.3e}".format,
                    "rms": "{:.3e}".format, "t_max": t6, "t_first": t6}))
        bad = int((~cmp.table["passed"]).sum())
        verdict = "differ" if not cmp.passed else "match"
        print(f"{len(cmp.table) - bad} passed, {bad} failed (rtol={a.rtol:g}, atol={a.atol:g})"
              f": the runs {verdict}")
    if a.plot:
        plot.plot_differences(cmp, a.plot, rtol=a.rtol, atol=a.atol,
                              names=(a.run_a, a.run_b), units=units)
        if not a.json:
            print(f"difference plot: {a.plot}")
    return EXIT_OK if cmp.passed else EXIT_FAILED


def _cmd_plot(a) -> int:
    from legcosim.runner.view import plot
    from legcosim.runner.store import folder as store

    if a.output is None and not a.show:
        raise DiagramError("give -o FILE (.png, .pdf, .svg), --show, or both", "<command line>")
    if a.output is not None:
        plot.check_output(a.output)
    if a.show:
        plot.pyplot(window=True)  # no window possible: said before the runs are read
    runs = []
    for r, cols in zip(a.runs, _columns(a.runs, plot.needed(a.signals))):
        df, meta = store.read_run(r, allow_incomplete=a.incomplete, columns=cols)
        name = os.path.basename(os.path.normpath(r))
        if _flag_incomplete(r, df, meta):
            name += " (incomplete)"
        runs.append((name, df, meta))
    kw = dict(title=a.title, unit=a.unit, xlim=a.xlim)
    if a.output is not None:
        plot.plot(runs, a.signals, a.output, **kw)
        print(a.output)
    if a.show:
        plot.show(runs, a.signals, **kw)
    return EXIT_OK


def _cmd_export(a) -> int:
    from legcosim.runner.store import folder as store

    if a.incomplete and a.output is None:
        raise DiagramError("--incomplete: name the CSV to write with -o FILE", a.run)
    print(store.export_csv(a.run, a.output, allow_incomplete=a.incomplete))
    return EXIT_OK


def _cmd_threshold(a) -> int:
    from legcosim.runner.loader import diagram
    from legcosim.runner.study import bracket

    probe = f"{a.param}={a.lo!r}"
    try:  # check first; a mistyped --param is named as such, not as the --set it becomes
        diagram.load(a.diagram, overrides=(a.set or []) + [probe])
    except DiagramError as e:
        if e.file == f"--set {probe}":
            e.file = f"--param {a.param}"
        raise
    bar = None
    if sys.stderr.isatty():  # progress on a terminal only: pipes and --json stay clean
        from tqdm import tqdm

        bar = tqdm(unit="run", leave=False, desc=f"{a.param}")

    def progress(runs, width):
        if bar is not None:
            bar.update(runs - bar.n)
            if width is not None:
                bar.set_postfix_str(f"bracket {width:.3g}")
    try:
        with native_stdout_to_stderr():
            r = bracket.threshold(a.diagram, a.param, a.lo, a.hi, tol=a.tol,
                                 workers=a.workers, overrides=a.set or (), progress=progress,
                                 engine=a.engine)
    finally:
        if bar is not None:
            bar.close()
    if a.json:
        print(json.dumps(r.as_dict()))
        return EXIT_FAILED if r.errors else EXIT_OK
    if r.errors:
        for e in r.errors:
            print(f"error in the run with {a.param}={e['value']!r}: {e['error']}")
        print(f"no threshold: {len(r.errors)} of {r.runs} runs ended in an error")
        return EXIT_FAILED
    if r.threshold is None:
        print(f"fails already at {a.param} = {a.lo:g} ({r.runs} runs, {r.wall_s:.1f} s)")
    elif r.lowest_failure is None:
        print(f"passes up to {a.param} = {a.hi:g}: no failure in range ({r.runs} runs, "
              f"{r.wall_s:.1f} s)")
    else:
        print(f"threshold {a.param} = {r.threshold:.6g} (passes), fails at "
              f"{r.lowest_failure:.6g} ({r.runs} runs, {r.wall_s:.1f} s)")
    return EXIT_OK


def _cmd_sweep(a) -> int:
    from legcosim.runner.store import folder as store
    from legcosim.runner.study import sweep

    jobs, _ = sweep.load_sweep(a.sweep)  # invalid sweep files fail before any run
    folder = store.RunFolder(a.out, a.force, store.TABLE_FILES) if a.out else None
    try:
        bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            bar = tqdm(total=len(jobs), unit="run", leave=False)
        try:
            with native_stdout_to_stderr():
                if a.timeout is not None and a.scheduler:
                    raise DiagramError("--timeout: only with local workers (not with "
                                       "--scheduler)", "<command line>")
                df = sweep.run_sweep(a.sweep, workers=a.workers, scheduler=a.scheduler,
                                     engine=a.engine, timeout=a.timeout,
                                     progress=bar.update if bar else None)
        finally:
            if bar:
                bar.close()
        if folder is not None:
            store.write_table(a.out, "results", df, folder=folder)
    finally:
        if folder is not None:
            folder.close()
    import pandas as pd

    with pd.option_context("display.max_rows", 200, "display.width", 200):
        cols = [c for c in df.columns if c not in ("reason", "error", "failed_block")]
        print(df[cols].to_string(index=False))
    n_err = int((df["status"] == "error").sum())
    n_bad = int((df["status"] != "ok").sum())
    if n_err:
        for i, row in df[df["status"] == "error"].iterrows():
            params = ", ".join(f"{k}={v}" for k, v in jobs[i][2].items())
            print(f"error in run {i} ({params}): {row.get('error', '')}")
    print(f"{len(df)} runs: {len(df) - n_bad} ok, {n_bad - n_err} failed, {n_err} errors"
          + (f" -> {a.out}" if a.out else ""))
    stopped = df.attrs.get("stopped")
    if stopped:  # every finished run is in the table; the others are error rows
        print(f"stopped by {signal.Signals(stopped).name}: the finished runs are kept"
              + (f" in {a.out}" if a.out else ""), file=sys.stderr)
        return 128 + int(stopped)
    return EXIT_FAILED if n_err else EXIT_OK


def _cmd_reference(a) -> int:
    from legcosim.runner.loader import reference

    text = reference.text()
    if a.output is None:
        print(text, end="")
        return EXIT_OK
    from legcosim.runner.core.files import atomic_write

    def write(p):
        with open(p, "w", encoding="utf-8") as f:
            f.write(text)
    try:
        atomic_write(a.output, write)
    except OSError as e:
        raise DiagramError(f"cannot write: {e.strerror or e}", a.output) from None
    print(a.output)
    return EXIT_OK


def _cmd_build_fmus(a) -> int:
    from legcosim.runner.fmu.make import build as fmubuild

    try:
        paths = fmubuild.build_all(a.out)
    except fmubuild.FMUBuildError as e:
        print(f"build-fmus: {str(e).splitlines()[0]}", file=sys.stderr)
        return EXIT_FAILED
    for p in paths:
        print(p)
    return EXIT_OK


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("legcosim")
    except metadata.PackageNotFoundError:
        return "unknown"


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command (:mod:`runner.cli.args`), calling this module's
    ``_cmd_*``."""
    from . import args as cli_args

    return cli_args.build_parser(sys.modules[__name__], _version())


def _one_line_warnings() -> None:
    """legcosim's own warnings (an FMU's tolerated defect) as one line ``warning: ...`` on
    stderr; any other warning as Python shows it."""
    import warnings

    from legcosim.runner.fmu.errors import FMUNote, FMUWarning

    shown = warnings.showwarning
    if getattr(shown, "legcosim", False):
        return

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, FMUWarning):
            what = "note" if issubclass(category, FMUNote) else "warning"
            print(f"{what}: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    show.legcosim = True
    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    from . import guard as cli_exit

    status = 1  # what Python exits with on an uncaught exception (a bug: its traceback)
    try:
        status = _main(argv)
    except SystemExit as e:
        status = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        raise
    finally:
        cli_exit.report(status)  # in the observed child of `legcosim run`: an end it chose
    return status


def _main(argv: list[str] | None) -> int:
    from legcosim.runner.core import signals

    parser = build_parser()
    a = parser.parse_args(argv)
    a.observe = argv is None  # the `legcosim` command itself (not main([...]) in a program)
    if a.cmd is None:  # bare `legcosim`: the usage with the list of commands
        parser.print_help(sys.stderr)
        return EXIT_INVALID
    signals.install()  # SIGINT -> 130, SIGTERM -> 143, both stop a run at a tick boundary
    _one_line_warnings()
    try:
        return a.fn(a)
    except DiagramError as e:
        print(str(e), file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        term = signals.received() == signal.SIGTERM
        print("stopped by SIGTERM" if term else "interrupted", file=sys.stderr)
        return signals.exit_status(EXIT_INTERRUPTED)
    except BrokenPipeError:
        return EXIT_OK
    finally:
        signals.uninstall()
