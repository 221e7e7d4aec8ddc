"""The keys a diagram file may hold, with what each means: the one list the loader checks
(:mod:`runner.loader.merge`, :mod:`runner.loader.diagram`) and the reference page is generated from
(:mod:`runner.loader.reference`, ``legcosim reference``), so the two cannot disagree."""
from __future__ import annotations

#: top-level keys of a diagram file (and of the files it includes)
TOP = {
    "include": "fragments merged first, in order: a path relative to this file, an absolute "
               "path, or `legcosim:NAME` for a file shipped with legcosim "
               "(`legcosim:case1_muscle.yaml`, `legcosim:parts/legs.yaml`); a relative name "
               "not found beside the file is looked up in the folders of `LEGCOSIM_PATH`",
    "python": "Python files (relative to this file) whose Block subclasses become block "
              "types; **this runs the code in those files**; their ports' and parameters' "
              "units are checked when they are loaded (`FILE:LINE` of the declaration)",
    "params": "named values, in groups (`motor: {R: 0.316, i_max: 5.0}`): `\"$motor.R\"` "
              "refers to one, `\"= 2/3 * gear.N_conv\"` computes one (numbers, + - * / **, "
              "`pi`, `deg`, sqrt, sin, cos, ...); a value may carry a unit (`i_max: 6 A`), "
              "converted where it is written to the unit of the parameter of that name in the "
              "blocks that take the group with `from:`",
    "simulation": "the run's times (below)",
    "blocks": "`NAME: {type: TYPE, PARAM: value, ...}` (below); a block defined again "
              "replaces the earlier definition",
    "connections": "`\"src.port -> dst.port\"`; the source may be indexed (`\"ik.q[0] -> "
                   "m.ref\"`) or sliced (`[0:2]`); `\"a.y -> b.u, c.u\"` fans out; also "
                   "`{from: src.port, to: [dst.port, ...]}`; connections of all files "
                   "accumulate",
    "log": "the output ports to record, `[block.port, ...]` (default: every output port)",
    "description": "free text about the diagram (the first line is what `legcosim "
                   "diagrams` lists)",
}

#: keys of ``simulation:``
SIMULATION = {
    "t_end": "end time [s] (or with a unit: `500 ms`); an integer multiple of `step`",
    "step": "the base step [s]: time is counted in integer ticks of it",
    "log_step": "record every this many seconds (an integer multiple of `step`; default: "
                "every step)",
    "sample_times": "`{block: seconds}`: run blocks slower than the base step (integer "
                    "multiples of it)",
}

#: keys of a block's definition besides its parameters
BLOCK = {
    "type": "the block type (`legcosim blocks` lists them; below)",
    "from": "a params group (or a list of them) whose entries named like the block's "
            "parameters become its parameters (keys written on the block win)",
    "sample_time": "run the block every this many seconds (an integer multiple of `step`)",
    "description": "free text about the block",
}

TOP_KEYS = tuple(TOP)
SIM_KEYS = tuple(SIMULATION)
BLOCK_META = tuple(BLOCK)
