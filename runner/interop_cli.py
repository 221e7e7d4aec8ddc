"""The thin command line of ``export-fmu`` and ``export-ssp`` (entry point group
``legcosim.commands``): parses arguments, calls :mod:`runner.export_fmu` /
:mod:`runner.ssp_export`, prints one line. Exit status 0 ok, 2 invalid input."""
from __future__ import annotations

import sys

EXIT_OK, EXIT_INVALID = 0, 2


def _width(v):
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise ValueError(v)
    return v


def _export_fmu(a) -> int:
    from .export_fmu import ExportError, export_fmu, parse_pairs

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
    from .errors import DiagramError
    from .export_fmu import ExportError
    from .ssp_export import export_ssp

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
    from .export_fmu import DEFAULT_STEP

    p = sub.add_parser("export-fmu", help="export one block type as an FMI 2.0 "
                       "co-simulation FMU (needs legcosim at run time)")
    p.add_argument("block_type", help="a block type (see `legcosim blocks`)")
    p.add_argument("--set", action="append", metavar="PARAM=VALUE",
                   help="a parameter value fixed as the FMU's default; repeatable")
    p.add_argument("--width", action="append", metavar="INPUT=N",
                   help="width of an input whose width the block inherits ('*'; default 1)")
    p.add_argument("--dt", type=float, default=DEFAULT_STEP,
                   help=f"default step [s] (DefaultExperiment; default {DEFAULT_STEP:g})")
    p.add_argument("--fmi", type=int, default=2, choices=(2, 3), help="FMI version (2)")
    p.add_argument("-o", "--output", required=True, metavar="FMU")
    p.set_defaults(fn=_export_fmu)


def register_export_ssp(sub) -> None:
    p = sub.add_parser("export-ssp", help="export a diagram as an SSP package (FMI 2.0 "
                       "components; runs in fmpy.ssp.simulate_ssp)")
    p.add_argument("diagram")
    p.add_argument("--set", action="append", metavar="BLOCK.PARAM=VALUE")
    p.add_argument("--t-end", type=float, help="stop time of the default experiment")
    p.add_argument("-o", "--output", required=True, metavar="SSP")
    p.set_defaults(fn=_export_ssp)
