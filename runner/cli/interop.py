"""The thin command line of ``export-fmu`` and ``export-ssp`` (entry point group
``legcosim.commands``): parses arguments, calls :mod:`runner.fmu.export.writer` /
:mod:`runner.fmu.export.ssp`, prints one line. Exit status 0 ok, 2 invalid input."""
from __future__ import annotations

import sys

EXIT_OK, EXIT_INVALID = 0, 2


def _width(v):
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(v)
    return v


def _export_fmu(a) -> int:
    from legcosim.runner.fmu.export.writer import ExportError, export_fmu, parse_pairs

    try:
        values = parse_pairs(a.set, "--set")
        widths = parse_pairs(a.width, "--width", _width)
        path = export_fmu(a.block_type, a.output, values, widths, fmi=a.fmi, dt=a.dt)
    except ExportError as e:
        print(f"export-fmu: {e}", file=sys.stderr)
        return EXIT_INVALID
    print(path)
    return EXIT_OK


def _export_ssp(a) -> int:
    from legcosim.runner.core.errors import DiagramError
    from legcosim.runner.fmu.export.writer import ExportError
    from legcosim.runner.fmu.export.ssp import export_ssp

    try:
        info = export_ssp(a.diagram, a.output, overrides=a.set or (), t_end=a.t_end)
    except ExportError as e:
        print(f"export-ssp: {e}", file=sys.stderr)
        return EXIT_INVALID
    except DiagramError as e:
        print(str(e), file=sys.stderr)
        return EXIT_INVALID
    print(f"{a.output}: {info['components']} components ({info['fmus']} FMU files); "
          f"fmpy.ssp.simulate_ssp with step_size={info['master_step']!r} "
          f"(= {info['step']:g} s / {info['substeps']} substeps), stop_time={info['t_end']:g}")
    return EXIT_OK


def register_export_fmu(sub) -> None:
    from legcosim.runner.fmu.export.writer import DEFAULT_STEP

    p = sub.add_parser("export-fmu", help="export one block type as an FMI 2.0 or 3.0 "
                       "co-simulation FMU (needs legcosim at run time)",
                       epilog="examples:\n  legcosim export-fmu dc_motor -o m.fmu\n"
                       "  legcosim export-fmu allocation --set config=mono_bi -o a.fmu\n"
                       "  legcosim export-fmu gain --width u=3 --set K=2 -o g.fmu\n"
                       "  legcosim export-fmu my_blocks.py:lever --fmi 3 -o lever.fmu\n")
    p.add_argument("block_type", help="a block type (see `legcosim blocks`), or FILE.py:TYPE "
                   "for a block type of your own (the file travels in the FMU)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="a parameter value fixed as the FMU's default (a unit converts, as "
                   "in a diagram: 'L=0.08 mH'); repeatable")
    p.add_argument("--width", action="append", metavar="INPUT=N",
                   help="width of an input whose width the block inherits ('*'; default 1)")
    p.add_argument("--dt", type=float, default=DEFAULT_STEP, metavar="SECONDS",
                   help="default step [s] (the FMU's DefaultExperiment)")
    p.add_argument("--fmi", type=int, default=2, choices=(2, 3),
                   help="FMI version: 2 (pythonfmu) or 3 (pythonfmu3)")
    p.add_argument("-o", "--output", required=True, metavar="FMU", help="the .fmu file to write")
    p.set_defaults(fn=_export_fmu)


def register_export_ssp(sub) -> None:
    from .args import DIAGRAM, SET

    p = sub.add_parser("export-ssp", help="export a diagram as an SSP package (FMI 2.0 "
                       "components; runs in fmpy.ssp.simulate_ssp)",
                       epilog="examples:\n  legcosim export-ssp case1_conventional -o c1.ssp\n"
                       "  legcosim run c1.ssp --t-end 0.02 --out runs/c1_ssp\n")
    p.add_argument("diagram", help=DIAGRAM)
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE", help=SET)
    p.add_argument("--t-end", type=float, metavar="SECONDS",
                   help="stop time [s] of the default experiment (default: the diagram's)")
    p.add_argument("-o", "--output", required=True, metavar="SSP", help="the .ssp file to write")
    p.set_defaults(fn=_export_ssp)
