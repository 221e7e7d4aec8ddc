"""The ``legcosim`` argument parser: every command, option, help text and example.

The commands themselves are in :mod:`runner.cli.commands` (``cmds``: the module whose ``_cmd_*``
functions the parsers call); commands of other packages register through the entry-point
group ``legcosim.commands``. Help texts give units and the defaults; a command's epilog
shows examples (lines ``  legcosim ...``; tests/test_cli_help.py parses each one).
"""
from __future__ import annotations

import argparse
import sys

EXIT_INVALID = 2

DIAGRAM = ("a diagram file, or the name of a shipped diagram (`legcosim diagrams` lists them: "
           "case1_muscle, ...)")
STRICT = ("refuse FMUs with any defect fmpy's validation finds, also those fmpy's simulation "
          "tolerates (as 'strict: true' on every fmu block)")
SET = ("BLOCK.PARAM=VALUE sets a block parameter, GROUP.KEY=VALUE a named value of the "
       "diagram's params:; VALUE is read like YAML and may carry a unit, which is converted "
       "to the parameter's (`legcosim blocks TYPE` shows it): force.F=60, 'm.L=0.08 mH'; "
       "repeatable")
INCOMPLETE = ("also read run folders that are incomplete or do not match their run.json "
              "(refused by default)")
ENGINE = ("step loop of the runs: compiled (the kernels compiled by numba, each once, then "
          "from the cache), python (the same kernel functions run as Python), auto and best "
          "(compiled when numba is installed) (default: $LEGCOSIM_ENGINE, else auto)")


class Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        sys.stderr.write(f"{self.prog}: {message}\n")
        raise SystemExit(EXIT_INVALID)


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows defaults, but not the noise "(default: None)" / "(default: False)"; a text
    with line breaks (an epilog of examples) is kept as written."""

    def _get_help_string(self, action):
        if action.default in (None, False, argparse.SUPPRESS) or not action.help:
            return action.help
        return super()._get_help_string(action)

    def _fill_text(self, text, width, indent):
        if "\n" in text:
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def _runs_engine(p) -> None:
    """``--engine`` of the commands that make many runs (threshold, sweep)."""
    p.add_argument("--engine", choices=("auto", "python", "compiled", "best"), default=None,
                   help=ENGINE)


def examples(*lines: str) -> str:
    """An epilog: ``examples:`` and one command per line."""
    return "examples:\n" + "".join(f"  {line}\n" for line in lines)


def _timeout(text: str) -> float:
    import argparse
    import math

    try:
        v = float(text)
    except ValueError:
        v = float("nan")
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, not {text!r}")
    return v


def _main_parser(version: str) -> Parser:
    """The top-level ``legcosim`` parser: description, examples, exit status, ``--version``."""
    p = Parser(prog="legcosim", formatter_class=Formatter,
               description="Block-diagram co-simulation of a biped leg (Python blocks and "
               "FMI 2.0/3.0 FMUs on a fixed-step master).",
               epilog=examples(
                   "legcosim diagrams                           # the shipped diagrams",
                   "legcosim run case1_muscle --out runs/c1m    # traces.parquet, run.json",
                   "legcosim plot runs/c1m --signals ref.x,hip.x -o hip.png",
                   "legcosim blocks dc_motor                    # one block: ports, "
                   "parameters, equations")
               + "\nexit status: 0 ok, 1 run failed or runs differ, 2 invalid input, 130 "
               "interrupted.\n`legcosim COMMAND --help` describes one command.\n")
    p.add_argument("--version", action="version", version=f"legcosim {version}")
    return p


def _subparsers(p: argparse.ArgumentParser):
    """The ``COMMAND`` sub-parsers of ``p``; ``add_parser`` defaults formatter, description."""
    sub = p.add_subparsers(dest="cmd", metavar="COMMAND", parser_class=Parser)
    _add = sub.add_parser

    def add_parser(name, **kw):
        kw.setdefault("formatter_class", Formatter)
        kw.setdefault("description", kw.get("help"))
        return _add(name, **kw)

    sub.add_parser = add_parser
    return sub


def _add_run(sub, cmds) -> None:
    """Add ``run``: run a diagram and store its traces."""
    r = sub.add_parser("run", help="run a diagram and store its traces", epilog=examples(
        "legcosim run case1_muscle --out runs/c1m",
        "legcosim run case1_muscle --set force.F=60 --t-end 0.5 --out runs/f60",
        "legcosim run my.yaml --set 'm.L=0.08 mH' --engine python --out runs/mine --force",
        "legcosim run case1_muscle --t-end 60 --log-step 0.01 --csv --out runs/long"))
    r.add_argument("diagram", help=DIAGRAM + ", or an SSP package (.ssp)")
    r.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    r.add_argument("--t-end", type=float, metavar="SECONDS",
                   help="end time [s] (default: the diagram's simulation.t_end)")
    r.add_argument("--step", type=float, metavar="SECONDS", help="base step [s]; the end "
                   "time must be an integer multiple of it (default: the diagram's "
                   "simulation.step)")
    r.add_argument("--log-step", type=float, metavar="SECONDS", help="log a row of traces "
                   "every so many seconds, an integer multiple of the step (default: the "
                   "diagram's simulation.log_step, else every step)")
    r.add_argument("--out", metavar="DIR", help="run folder for traces.parquet and run.json "
                   "(default: a new folder runs/DIAGRAM-DATE-TIME); a folder holding another "
                   "run is refused without --force")
    r.add_argument("--csv", action="store_true", help="also write traces.csv (every number "
                   "round-trip exact; `legcosim export RUN --csv` makes it later)")
    r.add_argument("--force", action="store_true", help="replace the run already in --out")
    r.add_argument("--isolate-fmus", action="store_true", help="run every FMU in a worker "
                   "process: a crash, exit() or hang inside one fails the run (like "
                   "'isolate: true' on each fmu block)")
    r.add_argument("--strict", action="store_true", help=STRICT)
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar and no 'ok' "
                   "line: prints only the run folder, for scripts (problems are still "
                   "reported on stderr)")
    r.add_argument("--engine", choices=("auto", "python", "compiled"), default=None,
                   help="step loop: compiled (the kernels compiled by numba, each once, then "
                   "from the cache), python (the same kernel functions run as Python: "
                   "breakpoints, tracebacks), auto (compiled when numba is installed) "
                   "(default: $LEGCOSIM_ENGINE, else auto)")
    r.add_argument("--debug", action="store_true",
                   help="on failure, print the failing block's traceback (with --engine "
                   "python, down to the kernel function's line)")
    r.set_defaults(fn=cmds._cmd_run)


def _add_validate(sub, cmds) -> None:
    """Add ``validate``: check a diagram without running it."""
    v = sub.add_parser("validate", help="check a diagram without running it",
                       epilog=examples("legcosim validate my.yaml",
                                       "legcosim validate case1_muscle --schedule"))
    v.add_argument("diagram", help=DIAGRAM)
    v.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    v.add_argument("--strict", action="store_true", help=STRICT)
    v.add_argument("--schedule", action="store_true",
                   help="print the execution order and each block's rate")
    v.set_defaults(fn=cmds._cmd_validate)


def _add_show(sub, cmds) -> None:
    """Add ``show``: the merged diagram as text."""
    sh = sub.add_parser("show", help="the merged diagram as text: blocks (type, sample time, "
                        "file:line), connections, execution order",
                        epilog=examples("legcosim show case1_muscle"))
    sh.add_argument("diagram", help=DIAGRAM)
    sh.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    sh.set_defaults(fn=cmds._cmd_show)


def _add_draw(sub, cmds) -> None:
    """Add ``draw``: a picture of the diagram."""
    dr = sub.add_parser("draw", help="a picture of the diagram: blocks with their ports, "
                        "connections, one band per file",
                        epilog=examples("legcosim draw case1_muscle -o case1_muscle.png",
                                        "legcosim draw my.yaml -o my.svg --title 'my motor'"))
    dr.add_argument("diagram", help=DIAGRAM)
    dr.add_argument("-o", "--output", required=True, metavar="FILE",
                    help="picture file: .png, .svg, .pdf, or .dot (Graphviz source)")
    dr.add_argument("--engine", choices=("auto", "dot", "matplotlib"), default="auto",
                    help="auto: Graphviz' dot when it is installed, else matplotlib")
    dr.add_argument("--title", help="the picture's title (default: the diagram's name, its "
                    "block and connection counts)")
    dr.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    dr.set_defaults(fn=cmds._cmd_draw)


def _add_diagrams(sub, cmds) -> None:
    """Add ``diagrams``: list the shipped diagrams, or copy them."""
    dg = sub.add_parser("diagrams", help="list the shipped diagrams, or copy them to a folder",
                        epilog=examples("legcosim diagrams", "legcosim diagrams --copy mine/"))
    dg.add_argument("--copy", metavar="DIR", help="copy every shipped diagram, part and "
                    "parameter file into DIR (keeping their folders, so includes still work)")
    dg.add_argument("--force", action="store_true", help="overwrite files already in DIR")
    dg.set_defaults(fn=cmds._cmd_diagrams)


def _add_blocks(sub, cmds) -> None:
    """Add ``blocks``: list block types, or describe one."""
    b = sub.add_parser("blocks", help="list block types, or describe one",
                       epilog=examples("legcosim blocks", "legcosim blocks dc_motor"))
    b.add_argument("type", nargs="?", help="a block type: its inputs, outputs and parameters "
                   "with units and defaults, then its equations")
    b.set_defaults(fn=cmds._cmd_blocks)


def _add_compare(sub, cmds) -> None:
    """Add ``compare``: compare two runs signal by signal."""
    c = sub.add_parser("compare", help="compare two runs signal by signal: by default a "
                       "summary of at most 15 lines (each run's status, the first time the "
                       "runs part, the signals that differ most)", epilog=examples(
                           "legcosim compare runs/a runs/b",
                           "legcosim compare runs/a runs/b --all --only-failed",
                           "legcosim compare runs/a runs/b --signals hip.x hip.z --atol 1e-6 "
                           "--plot diff.png"))
    c.add_argument("run_a", help="run folder A (or a traces.csv / traces.parquet)")
    c.add_argument("run_b", help="run folder B, the reference of the relative tolerance")
    c.add_argument("--signals", nargs="+", metavar="SIGNAL",
                   help="signals to compare: block.port (all its elements) or block.port[i], "
                   "separated by spaces or commas (default: all)")
    c.add_argument("--rtol", type=float, default=1e-6, help="relative tolerance: a sample "
                   "passes when |A - B| <= atol + rtol |B|")
    c.add_argument("--atol", type=float, default=1e-9,
                   help="absolute tolerance, in each signal's own unit")
    c.add_argument("--interpolate", action="store_true",
                   help="compare runs on different time grids (steps): B interpolated onto "
                   "A's samples over the span both cover (runs of different length on the "
                   "same grid are compared over the time both cover without it)")
    c.add_argument("--allow-failed", action="store_true",
                   help="compare the traces of runs that did not finish")
    c.add_argument("--all", action="store_true",
                   help="a table of every signal (pass/fail, max |A - B|, unit, max relative, "
                   "when, RMS, first time beyond the tolerance) instead of the summary")
    c.add_argument("--only-failed", action="store_true",
                   help="with --all or --json: list only failing signals")
    c.add_argument("--plot", metavar="FILE", help="|A - B| against the tolerance band "
                   "(.png, .pdf or .svg)")
    c.add_argument("--json", action="store_true", help="print the result as JSON")
    c.add_argument("--incomplete", action="store_true", help=INCOMPLETE)
    c.set_defaults(fn=cmds._cmd_compare)


def _add_plot(sub, cmds) -> None:
    """Add ``plot``: plot signals, or expressions over them, of runs."""
    pl = sub.add_parser("plot", help="plot signals, or expressions over them, of one or more "
                        "runs", epilog=examples(
                            "legcosim plot runs/c1m --signals ref.x,hip.x ref.z,hip.z -o hip.png",
                            "legcosim plot runs/c1m --signals 'hip.x - ref.x' --unit mm -o e.png",
                            "legcosim plot runs/a runs/b --signals m.i -o current.pdf "
                            "--title 'motor current'",
                            "legcosim plot runs/c1m --signals hip.z --xlim 0.3 0.5 --show"))
    pl.add_argument("runs", nargs="+", metavar="RUN",
                    help="run folders (or trace files); each run gets its own line style, and "
                    "a run that failed is marked where it failed, on every panel")
    pl.add_argument("--signals", nargs="+", required=True, metavar="SIGNAL",
                    help="one panel per entry; a,b overlays a and b; a vector port (hip.p) "
                    "draws every element; an entry may be an expression over signals: "
                    "'hip.x - ref.x', '1e3 * hypot(hip.p[0] - ref.p[0], hip.p[1] - ref.p[1])' "
                    "(numbers, + - * / **, sqrt, abs, hypot, sin, cos, atan2, min, max, ...)")
    pl.add_argument("--unit", nargs="+", metavar="UNIT",
                    help="convert to this unit (through pint; the axis says it): one for every "
                    "panel, or one per --signals entry, '-' keeping a panel's own: --unit mm, "
                    "--unit mm deg")
    pl.add_argument("--xlim", nargs=2, type=float, metavar=("T0", "T1"),
                    help="the time window to show [s]")
    pl.add_argument("-o", "--output", metavar="FILE",
                    help="figure file; the format follows the extension (.png, .pdf, .svg); "
                    "required unless --show")
    pl.add_argument("--show", action="store_true",
                    help="open the figure in a window (matplotlib's interactive backend)")
    pl.add_argument("--title", help="the figure's title (default: none)")
    pl.add_argument("--incomplete", action="store_true", help=INCOMPLETE)
    pl.set_defaults(fn=cmds._cmd_plot)


def _add_export(sub, cmds) -> None:
    """Add ``export``: write a run's traces in another format."""
    ex = sub.add_parser("export", help="write a run's traces in another format",
                        epilog=examples("legcosim export runs/c1m --csv",
                                        "legcosim export runs/c1m --csv -o c1m.csv"))
    ex.add_argument("run", metavar="RUN", help="a run folder (or a traces.parquet)")
    fmt = ex.add_mutually_exclusive_group(required=True)
    fmt.add_argument("--csv", action="store_true", help="as CSV (every number round-trip "
                     "exact): RUN/traces.csv, listed in run.json, or -o FILE")
    ex.add_argument("-o", "--output", metavar="FILE", help="the file to write (default: the "
                    "run folder's traces.csv)")
    ex.add_argument("--incomplete", action="store_true", help="also export a run that did "
                    "not finish writing (its rows up to the last flush; needs -o)")
    ex.set_defaults(fn=cmds._cmd_export)


def _add_threshold(sub, cmds) -> None:
    """Add ``threshold``: the largest parameter value for which a run passes."""
    th = sub.add_parser("threshold", help="largest parameter value for which a run passes",
                        epilog=examples("legcosim threshold case1_conventional --param force.F "
                                        "--lo 0 --hi 200 --tol 0.1"))
    th.add_argument("diagram", help=DIAGRAM)
    th.add_argument("--param", required=True, metavar="BLOCK.PARAM",
                    help="the number to search (BLOCK.PARAM or GROUP.KEY, as for --set)")
    th.add_argument("--lo", type=float, required=True, help="lower end of the search, in the "
                    "parameter's unit (`legcosim blocks TYPE` shows it)")
    th.add_argument("--hi", type=float, required=True,
                    help="upper end of the search, in the parameter's unit")
    th.add_argument("--tol", type=float, default=0.5,
                    help="stop when the bracket is this narrow (parameter's unit)")
    th.add_argument("--workers", type=int, default=None, help="parallel runs (default: cores)")
    th.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    th.add_argument("--json", action="store_true", help="print the result as one JSON object")
    _runs_engine(th)
    th.set_defaults(fn=cmds._cmd_threshold)


def _add_sweep(sub, cmds) -> None:
    """Add ``sweep``: run diagrams over a grid or list of parameter sets."""
    sw = sub.add_parser("sweep", help="run diagrams over a grid or list of parameter sets",
                        epilog="a sweep file (YAML):\n"
                        "  diagrams: [case1_conventional, case1_muscle]  # files, or names "
                        "of shipped diagrams\n"
                        "  set: [\"ref.T=1.0\"]              # for every run (optional)\n"
                        "  grid: {force.F: [40, 50, 60]}   # and/or  runs: [{force.F: 75}]\n"
                        "  metrics: {error: {hip: [hip.p, ref.p]}, peak: [m_e4.i]}\n\n"
                        + examples("legcosim sweep sweep.yaml --workers 2 --out sweep/"))
    sw.add_argument("sweep", help="the sweep file (YAML; see below)")
    sw.add_argument("--workers", type=int, default=None,
                    help="parallel runs on this machine (default: cores)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="a Dask distributed scheduler, "
                    "tcp://HOST:8786 (instead of local workers)")
    sw.add_argument("--timeout", type=_timeout, metavar="SECONDS", default=None,
                    help="seconds one run may take: a run still going then is killed and "
                    "is an error row (each run gets a process of its own; local workers)")
    _runs_engine(sw)
    sw.add_argument("--out", metavar="DIR", help="folder for results.parquet and results.csv")
    sw.add_argument("--force", action="store_true", help="replace the results already in --out")
    sw.set_defaults(fn=cmds._cmd_sweep)


def _add_reference(sub, cmds) -> None:
    """Add ``reference``: the diagram reference (Markdown)."""
    rf = sub.add_parser("reference", help="the diagram reference: every key of a diagram "
                        "file and every block type's ports and parameters (Markdown)",
                        epilog=examples("legcosim reference -o REFERENCE.md"))
    rf.add_argument("-o", "--output", metavar="FILE", help="write it to FILE (default: print)")
    rf.set_defaults(fn=cmds._cmd_reference)


def _add_build_fmus(sub, cmds) -> None:
    """Add ``build-fmus``: compile the C FMUs for this platform."""
    bf = sub.add_parser("build-fmus", help="compile the C FMUs (DC motor variants, leg plant; "
                        "FMI 2.0 and 3.0) for this platform")
    bf.add_argument("--out", default=None, metavar="DIR", help="output folder (default: "
                    "fmus/build of a source checkout, where the shipped diagrams look for "
                    "them; after a non-editable install the user cache, "
                    "~/.cache/legcosim/fmus, where the shipped diagrams find them)")
    bf.set_defaults(fn=cmds._cmd_build_fmus)


def _add_plugins(sub) -> None:
    """Add the commands of other packages (entry-point group ``legcosim.commands``)."""
    # commands contributed by other packages (entry point group "legcosim.commands"): each
    # entry point is a function register(subparsers) that adds its parser and sets `fn`
    from importlib.metadata import entry_points

    for ep in sorted(entry_points(group="legcosim.commands"), key=lambda e: e.name):
        ep.load()(sub)


def build_parser(cmds, version: str) -> argparse.ArgumentParser:
    """The ``legcosim`` parser: each command's sub-parser (``fn``: ``cmds._cmd_*``) in order."""
    p = _main_parser(version)
    sub = _subparsers(p)
    _add_run(sub, cmds)
    _add_validate(sub, cmds)
    _add_show(sub, cmds)
    _add_draw(sub, cmds)
    _add_diagrams(sub, cmds)
    _add_blocks(sub, cmds)
    _add_compare(sub, cmds)
    _add_plot(sub, cmds)
    _add_export(sub, cmds)
    _add_threshold(sub, cmds)
    _add_sweep(sub, cmds)
    _add_reference(sub, cmds)
    _add_build_fmus(sub, cmds)
    _add_plugins(sub)
    return p
