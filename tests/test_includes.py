"""Diagrams anywhere: includes by relative or absolute path or by shipped name, run by name,
``legcosim diagrams``, a user's own Python blocks, and the include protections."""
from __future__ import annotations

import os
import textwrap

import numpy as np
import pytest

from legcosim.runner.loader import diagram, includes
from legcosim.runner.store import folder as store
from legcosim.runner.cli.commands import main
from legcosim.runner.core.errors import DiagramError

OWN_BLOCK = '''\
import math

from legcosim.blocks import Block, Param, Port


class Lever(Block):
    """A massless lever: the force at its tip for a torque at its pivot, F = tau / r."""

    type_name = "lever"
    kind = "function"
    in_ports = (Port("tau", 1, "N m", "torque at the pivot"),)
    out_ports = (Port("F", 1, "N", "force at the tip"),)
    params = (Param("r", 0.1, "m", "lever length"),)

    def outputs(self, t, tau):
        return (tau / self.r,)
'''


def test_diagram_in_an_empty_folder_includes_a_shipped_diagram_and_its_own_block(
        tmp_path, monkeypatch):
    work = tmp_path / "elsewhere"
    work.mkdir()
    (work / "my_blocks.py").write_text(OWN_BLOCK)
    (work / "leg.yaml").write_text(textwrap.dedent("""\
        include: [legcosim:case1_muscle.yaml]
        python: [my_blocks.py]      # runs this file: it defines the block type `lever`
        simulation: {t_end: 0.05}
        blocks:
          lev: {type: lever, r: 5 cm}
        connections: ["id_st.tau[1] -> lev.tau"]
        """))
    monkeypatch.chdir(work)
    assert main(["validate", "leg.yaml"]) == 0
    assert main(["run", "leg.yaml", "--out", "r", "-q"]) == 0
    df, meta = store.read_run("r")
    assert meta["parameters"]["lev"] == {"type": "lever", "r": 0.05}
    assert meta["units"]["lev.F"] == "N"
    np.testing.assert_array_equal(df["lev.F"], df["id_st.tau[1]"] / 0.05)
    assert df["time"].iloc[-1] == pytest.approx(0.05)


def test_relative_absolute_and_search_path_includes(tmp_path, monkeypatch):
    (tmp_path / "lib").mkdir()
    (tmp_path / "proj").mkdir()
    (tmp_path / "lib" / "sim.yaml").write_text("simulation: {t_end: 1, step: 0.5}\n")
    (tmp_path / "lib" / "gain.yaml").write_text("blocks: {g: {type: gain, K: 3}}\n")
    main_ = tmp_path / "proj" / "d.yaml"
    main_.write_text(f"include: [../lib/sim.yaml, {tmp_path / 'lib' / 'gain.yaml'}]\n"
                     "blocks: {c: {type: clock}}\nconnections: [c.t -> g.u]\n")
    ld = diagram.load(str(main_))
    assert ld.step == 0.5 and ld.params["g"]["K"] == 3
    main_.write_text("include: [sim.yaml, gain.yaml]\nblocks: {c: {type: clock}}\n"
                     "connections: [c.t -> g.u]\n")
    with pytest.raises(DiagramError, match="include 'sim.yaml': no such file"):
        diagram.load(str(main_))
    monkeypatch.setenv("LEGCOSIM_PATH", str(tmp_path / "lib"))
    assert diagram.load(str(main_)).params["g"]["K"] == 3


def test_shipped_parts_by_name_and_run_by_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "conv.yaml").write_text(
        "include: [legcosim:parts/legs.yaml, legcosim:parts/conventional_stance.yaml,\n"
        "          legcosim:parts/conventional_swing.yaml]\nparams: {case: 1}\n")
    a = diagram.load("conv.yaml")
    b = diagram.load("case1_conventional")
    assert a.params == b.params and b.path == os.path.join(includes.shipped_root(),
                                                           "case1_conventional.yaml")
    assert main(["validate", "case1_muscle"]) == 0
    n = len(diagram.load("case1_muscle").system.blocks)
    assert f"case1_muscle: ok ({n} blocks" in capsys.readouterr().out
    assert main(["validate", "case1_muscel"]) == 2
    assert capsys.readouterr().err.startswith(
        "case1_muscel: no such file, nor a shipped diagram; did you mean 'case1_muscle'?")
    # an error inside a shipped file is named by its shipped name
    (tmp_path / "c7.yaml").write_text("include: [legcosim:case1_muscle.yaml]\n"
                                      "params: {case: 7}\n")
    with pytest.raises(DiagramError, match=r"^legcosim:parts/legs.yaml:\d+: block 'ref'"):
        diagram.load("c7.yaml")
    with pytest.raises(DiagramError, match="outside the shipped diagrams"):
        diagram.load("legcosim:../runner/cli/commands.py")


def test_diagrams_lists_and_copies(tmp_path, capsys):
    assert main(["diagrams"]) == 0
    out = capsys.readouterr().out
    for name, _, _ in includes.shipped():
        assert name in out
    assert "case1_muscle " in out and "muscle actuation" in out
    dest = str(tmp_path / "mine")
    assert main(["diagrams", "--copy", dest]) == 0
    copied = capsys.readouterr().out.split()
    assert os.path.join(dest, "parts", "legs.yaml") in copied
    assert main(["validate", os.path.join(dest, "case2_muscle.yaml")]) == 0
    assert main(["diagrams", "--copy", dest]) == 2
    assert "use --force to overwrite" in capsys.readouterr().err
    assert main(["diagrams", "--copy", dest, "--force"]) == 0


@pytest.mark.parametrize("code, message", [
    ("raise ValueError('no thanks')\n", "python 'b.py' (line 1): ValueError: no thanks"),
    ("x = 1\n", "python 'b.py' defines no Block subclass with a type_name"),
    ("from legcosim.blocks import Block\nclass G(Block):\n    type_name = 'gain'\n",
     "block type 'gain' (legcosim_user_"),
    ("def f(:\n", "python 'b.py' (line 1): SyntaxError"),
])
def test_bad_python_block_files_are_one_line(tmp_path, code, message, capsys):
    (tmp_path / "b.py").write_text(code)
    d = tmp_path / "d.yaml"
    d.write_text("python: [b.py]\nsimulation: {t_end: 1, step: 0.5}\nblocks: {c: {type: clock}}\n")
    assert main(["validate", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{d}:1: ") and message in err, err
