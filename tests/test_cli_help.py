"""The command line explains itself: every option and argument of every command has a help
text, defaults are shown once, every example a command's help shows is a valid command
line, and ``legcosim blocks`` prints whole sentences and aligned tables."""
from __future__ import annotations

import argparse
import re
import shlex

import pytest

from legcosim.blocks import registry
from legcosim.blocks.base import summary
from legcosim.runner.cli.commands import build_parser, main


def _commands():
    p = build_parser()
    sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return p, sub.choices


@pytest.mark.parametrize("name", sorted(_commands()[1]))
def test_every_option_and_argument_is_explained(name):
    cmd = _commands()[1][name]
    bare = [a.option_strings[0] if a.option_strings else a.dest for a in cmd._actions
            if not a.help and not isinstance(a, argparse._HelpAction)]
    assert bare == [], f"legcosim {name}: no help for {bare}"
    text = cmd.format_help()
    assert not re.search(r"\(default:? [^)]*\)\s*\(default", text), text  # shown once


def test_every_example_in_the_help_is_a_valid_command_line():
    p, cmds = _commands()
    examples = []
    for parser in [p, *cmds.values()]:
        for line in (parser.epilog or "").splitlines():
            if line.strip().startswith("legcosim "):
                examples.append(shlex.split(line.strip(), comments=True)[1:])
    assert len(examples) >= 20, examples
    for argv in examples:
        ns = p.parse_args(argv)  # an unknown option or a missing argument exits 2
        assert ns.cmd == argv[0]


def test_bare_legcosim_shows_how_to_start(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "legcosim run case1_muscle" in err and "legcosim blocks dc_motor" in err


def test_block_summaries_are_whole_sentences():
    reg = registry()
    # the first paragraph of dc_motor's docstring runs over two lines: both are kept
    assert reg["dc_motor"].describe()["summary"] == (
        "DC motor with transmission, position PD + disturbance observer, current loop and "
        "voltage/current limits.")
    for t, cls in reg.items():
        s = cls.describe()["summary"]
        first = " ".join(cls.describe()["doc"].split("\n\n")[0].split())
        assert s and first.startswith(s), t  # a prefix of the first paragraph ...
        assert s == first or s.endswith("."), (t, s)  # ... cut only after a sentence
    assert summary("A. B c d. E" + " x" * 60) == "A. B c d."
    assert summary("Ends with ... dots. More" + " y" * 60) == "Ends with ... dots."


def test_describing_a_block_prints_aligned_tables_then_the_dedented_doc(capsys):
    assert main(["blocks", "dc_motor"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("dc_motor (stateful): DC motor with transmission")
    start = out.index("parameters:")
    rows = out[start + 1:out.index("", start)]
    names = [r.split()[0] for r in rows]
    assert names[:3] == ["J", "b", "Kt"] and "gear_eff" in names
    # the '=' of every default and the '[' of every unit stand in one column
    assert len({r.index("=") for r in rows}) == 1
    unit_col = {m.start(1) for r in rows if (m := re.match(r"^  \S+\s+= \S+\s+(\[)", r))}
    assert len(unit_col) == 1 and sum("[" in r for r in rows) >= 15
    assert "  J         = 1.34e-05" in rows[0]
    assert "**Plant** (Eq. 3.47 with the external torque of Eq. B.1), motor side::" in out


def test_the_block_list_points_to_one_block(capsys):
    assert main(["blocks"]) == 0
    out = capsys.readouterr().out.splitlines()
    motor = next(line for line in out if line.startswith("dc_motor "))
    assert motor.endswith("current loop and voltage/current limits.")
    assert out[-1].startswith("`legcosim blocks TYPE` describes one")
