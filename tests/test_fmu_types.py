"""FMI conformance of the ``fmu`` block (runner/fmu/) with the hand-written test FMUs
tests/fmu_src/types2 (FMI 2.0) and types3 (FMI 3.0): every variable type as ports and
parameters, an FMI 3.0 alias, an array sized by a structural parameter, a start value of an
exact output and the FMU's own request to stop -- each compared with ``fmpy.simulate_fmu``
at the same communication step."""
from __future__ import annotations

import json
from pathlib import Path

import fmpy
import numpy as np
import pytest

from legcosim.blocks.base import BlockError
from legcosim.runner.cli import commands as cli
from legcosim.runner.fmu import FMUBlock, FMUError
from legcosim.runner.fmu.make.own import build_from_description

from . import _fmusteps

SRC = Path(__file__).parent / "fmu_src"
DT = 0.1


def signals(names_types, n):
    """Piecewise-constant input tables (a value per communication point)."""
    k = np.arange(n)
    sig = np.zeros(n, dtype=[("time", float)] + list(names_types))
    sig["time"] = k * DT
    for name, t in names_types:
        if t == np.bool_:
            sig[name] = k % 3 == 0
        elif name == "u64":
            sig[name] = 2**52 + 7 * k  # beyond float32, within 2^53 (exact on the wire)
        elif name in ("e",):
            sig[name] = 1 + (k // 2) % 2
        elif np.issubdtype(t, np.floating):
            sig[name] = 0.25 * k - 1.0
        else:
            info = np.iinfo(t)
            sig[name] = np.clip((k % 7 - 3) * min(info.max // 5, 2**40), info.min, info.max)
    return sig


def close(a, b) -> bool:
    """Equal to 1e-12 (relative beyond 1): fmpy steps with h = (k+1) dt - k dt, which
    differs from dt by rounding (e.g. 0.30000000000000004 - 0.2), the block with dt itself."""
    return abs(float(a) - float(b)) <= 1e-12 * max(1.0, abs(float(b)))


def run_block(blk, sig, names, const=()):
    """Our block stepped with the table's inputs (after the constant wires ``const``);
    the rows of outputs and the stop request."""
    return _fmusteps.step_block(
        blk, lambda k: list(const) + [sig[nm][k].item() for nm in names], len(sig), DT,
        final_sample=False)


def test_fmi3_every_type_alias_array_and_stop_equal_fmpy(types_fmus):
    ints = [("i8", np.int8), ("u8", np.uint8), ("i16", np.int16), ("u16", np.uint16),
            ("i32", np.int32), ("u32", np.uint32), ("i64", np.int64), ("u64", np.uint64)]
    names_types = ints + [("b", np.bool_), ("e", np.int64), ("f", np.float32)]
    sig = signals(names_types, 30)
    start = {"u": [1.0, 2.0, 3.0], "mode": 2, "label": "hello", "blob": "010203",
             "h": 0.55, "gain": 0.75}
    ref = fmpy.simulate_fmu(types_fmus["types3"], step_size=DT, stop_time=3.0, output_interval=DT,
                            start_values=start, input=sig)
    # ours: the enumeration by its item name, the Binary as bytes, the array input by wire
    names = [n for n, _ in names_types]
    blk = FMUBlock("t", dt=DT, path=types_fmus["types3"], mode="sub", label="hello",
                   blob=b"\x01\x02\x03", h=0.55, gain=0.75,
                   inputs=["u"] + names,
                   outputs=["y", "total", "count", "nb", "e_out", "f_out", "h", "height",
                            "info"])
    assert [p.width for p in blk.in_ports] == [3] + [1] * len(names)
    assert blk.out_ports[6].unit == "m"
    rows, stop = run_block(blk, sig, names, const=[np.array([1.0, 2.0, 3.0])])
    # fmpy stops after the step in which h reaches 0 (no early return: at t = 0.6), as does
    # the block: same number of samples, the last one kept
    assert stop is not None and "asked to stop the simulation at t=0.6 " in str(stop)
    assert "h reached 0" in str(stop)
    assert len(rows) == len(ref) == 7
    for row, r in zip(rows, ref):
        np.testing.assert_allclose(row[0], r["y"], rtol=0, atol=1e-12)
        for i, name in enumerate(["total", "count", "nb", "e_out", "f_out", "h", "height",
                                  "info"], start=1):
            assert close(row[i], r[name]), (name, row[i], r[name])
    assert rows[-1][6] == 0.0 and rows[-1][7] == 0.0  # h and its alias at the crossing
    assert rows[-1][8] == 100 * len("hello") + 3       # String and Binary parameters read
    # integers beyond 2^24 and near 2^53 arrived exactly
    k = 3
    expect = sum(int(sig[n][k]) for n, _ in ints) + k + 1
    assert rows[k + 1][1] == float(expect) and expect > 2**52


def test_fmi2_every_type_and_discard_terminated_equal_fmpy(types_fmus):
    names_types = [("n", np.int32), ("b", np.bool_), ("e", np.int32), ("x", np.float64)]
    sig = signals(names_types, 30)
    start = {"mode": 2, "label": "hello", "h": 0.55, "k": 3}
    ref = fmpy.simulate_fmu(types_fmus["types2"], step_size=DT, stop_time=3.0, output_interval=DT,
                            start_values=start, input=sig)
    names = [n for n, _ in names_types]
    blk = FMUBlock("t", dt=DT, path=types_fmus["types2"], mode="sub", label="hello", h=0.55, k=3)
    assert [p.name for p in blk.out_ports] == ["acc", "count", "nb", "e_out", "info", "h"]
    rows, stop = run_block(blk, sig, names)
    assert stop is not None and "fmi2GetBooleanStatus(fmi2Terminated) is true" in str(stop)
    assert len(rows) == len(ref) == 7 and ref["time"][-1] == pytest.approx(0.55)
    for row, r in zip(rows, ref):
        for i, name in enumerate(["acc", "count", "nb", "e_out", "info", "h"]):
            assert close(row[i], r[name]), (name, row[i], r[name])


def test_enumerations_booleans_and_integers_are_checked(types_fmus):
    a = FMUBlock("t", dt=DT, path=types_fmus["types3"], mode="sub")
    b = FMUBlock("t", dt=DT, path=types_fmus["types3"], mode=2)
    assert a._param_plan == b._param_plan
    with pytest.raises(BlockError, match=r"items: add, sub; did you mean 'sub'"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], mode="subb")
    with pytest.raises(BlockError, match=r"items: add \(1\), sub \(2\)"):
        FMUBlock("t", dt=DT, path=types_fmus["types2"], mode=3)
    with pytest.raises(BlockError, match=r"'gain' \(Float32\) cannot be set to 'x'"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], gain="x")
    with pytest.raises(BlockError, match=r"'k' \(Integer\) cannot be set to 1.5 \(an "
                                         r"integer is needed\)"):
        FMUBlock("t", dt=DT, path=types_fmus["types2"], k=1.5)
    with pytest.raises(BlockError, match=r"'k' \(Integer\) cannot be set to 4294967296 "
                                         r"\(outside \[-2147483648, 2147483647\]\)"):
        FMUBlock("t", dt=DT, path=types_fmus["types2"], k=2**32)
    with pytest.raises(BlockError, match=r"'blob' \(Binary\) cannot be set to 'zz' \(bytes"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], blob="zz")
    assert FMUBlock("t", dt=DT, path=types_fmus["types3"],
                    blob="0a0b")._param_plan[0][3] == [b"\n\x0b"]
    blk = FMUBlock("t", dt=DT, path=types_fmus["types3"])
    blk.setup()
    names = [p.name for p in blk.in_ports]
    u = [np.zeros(3)] + [0.0] * (len(names) - 1)
    u[names.index("e")] = 1.0
    try:
        blk.outputs(0.0, *u)
        bad = list(u)
        bad[names.index("i8")] = 200.0
        with pytest.raises(FMUError, match=r"input 'i8' \(Int8\) at t=0.0: 200 is outside "
                                           r"the Int8 range \[-128, 127\]"):
            blk.update(0.0, *bad)
        bad = list(u)
        bad[names.index("b")] = 0.5
        with pytest.raises(FMUError, match=r"0.5 is not a boolean \(0 or 1\)"):
            blk.update(0.0, *bad)
        bad = list(u)
        bad[names.index("e")] = 3.0
        with pytest.raises(FMUError, match=r"3 is not an item of the enumeration"):
            blk.update(0.0, *bad)
        bad = list(u)
        bad[names.index("u64")] = 2.0**60  # total > 2^53: not exact on a float64 wire
        with pytest.raises(FMUError, match=r"total = \d+ cannot be carried exactly"):
            blk.update(0.0, *bad)
    finally:
        blk.close()


def test_string_outputs_and_not_settable_variables_say_why(types_fmus):
    with pytest.raises(BlockError, match=r"output 'msg' cannot be a port: it is a String "
                                         r"variable"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], outputs=["msg"])
    with pytest.raises(BlockError, match=r"'count' cannot be set: it has "
                                         r"initial=\"calculated\"; FMI 3.0"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], count=1)
    # an input's start value is set like a parameter, in Initialization Mode (as fmpy's
    # start_values); out of its type's range it is refused
    blk = FMUBlock("t", dt=DT, path=types_fmus["types3"], i8=-3)
    assert [(p[0], p[1], p[3]) for p in blk._param_plan] == [("initialization", "Int8", [-3])]
    with pytest.raises(BlockError, match=r"parameter 'i8' \(Int8\) cannot be set to 300 "
                                         r"\(outside \[-128, 127\]\)"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], i8=300)


def test_structural_parameter_sizes_the_arrays_in_configuration_mode(types_fmus):
    # n = 5 is accepted only in Configuration Mode by the FMU (like the Reference FMUs);
    # y[i] = gain * u[i] * t for constant u (mode add)
    blk = FMUBlock("t", dt=DT, path=types_fmus["types3"], n=5, drop=0.0,
                   inputs=["u"], outputs=["y", "height"])
    assert blk.in_ports[0].width == 5 and blk.out_ports[0].width == 5
    u = np.arange(1.0, 6.0)
    blk.setup()
    try:
        for k in range(10):
            y, height = blk.outputs(k * DT, u)
            np.testing.assert_allclose(y, 2.0 * u * k * DT, rtol=1e-13, atol=0)
            assert height == 1.0  # the alias reads h, which does not fall with drop = 0
            blk.update(k * DT, u)
    finally:
        blk.close()
    with pytest.raises(BlockError, match=r"parameter 'u'.*|'u' cannot be set: it is an input"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], u=[1.0, 2.0])
    with pytest.raises(BlockError, match=r"structural parameter 'n' must be an integer"):
        FMUBlock("t", dt=DT, path=types_fmus["types3"], n=2.5)


def test_a_stop_request_ends_the_run_cleanly(types_fmus, tmp_path, capsys):
    d = _ball_diagram(tmp_path, types_fmus["types2"], "h: 0.55")
    assert cli.main(["run", str(d), "--out", str(tmp_path / "r"), "--quiet"]) == 0
    meta, tr = _meta_and_traces(tmp_path / "r")
    assert meta["status"] == "terminated"
    assert meta["terminated_at"] == pytest.approx(0.6) and meta["terminated_by"] == "ball"
    assert "asked to stop the simulation at t=0.55" in meta["reason"]
    assert tr["time"].iloc[-1] == pytest.approx(0.6)    # the last sample is kept
    assert tr["ball.h"].iloc[-1] == 0.0
    assert tr["ball.acc"].iloc[-1] == pytest.approx(0.6)  # x = 1 integrated over 6 steps


def test_inspect_lists_every_variable_and_what_it_becomes(types_fmus, capsys):
    assert cli.main(["inspect", types_fmus["types3"]]) == 0
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln for ln in out.split("  becomes\n", 1)[1].splitlines()}
    assert "parameter; set in Configuration Mode" in lines["n"]
    assert "parameter; items add (1), sub (2)" in lines["mode"]
    assert "Float64[n]" in lines["u"] and "input port 'u' (width 3)" in lines["u"]
    assert "exact on the wire up to 2^53" in lines["u64"]
    assert "on the wire as 0/1" in lines["nb"]
    assert "its start value is settable" in lines["h"]
    assert "an alias of 'h'" in lines["height"]
    assert "output not offered: a String variable" in lines["msg"]
    assert "not settable: it is the independent variable" in lines["time"]
    assert len(lines) == 30  # every variable of the model description, aliases included
    assert cli.main(["inspect", types_fmus["types2"], "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["refused"] is None and info["fmi_version"] == "2.0"
    by = {r["name"]: r for r in info["variables"]}
    assert by["label"]["becomes"] == "parameter" and by["e"]["type"] == "Enumeration"
    assert by["msg"]["becomes"].startswith("output not offered")


def test_inspect_names_what_the_block_refuses(tmp_path, types_fmus, capsys):
    import zipfile
    src = zipfile.ZipFile(types_fmus["types2"])
    me = tmp_path / "me.fmu"
    with zipfile.ZipFile(me, "w") as zf:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'<CoSimulation modelIdentifier="types2" '
                                    b'canHandleVariableCommunicationStepSize="true"/>',
                                    b'<ModelExchange modelIdentifier="other"/>')
                assert b"<ModelExchange" in data
            zf.writestr(info, data)
    assert cli.main(["inspect", str(me)]) == 1
    out = capsys.readouterr().out
    assert "REFUSED by the fmu block:" in out
    # (a Model Exchange FMU runs, runner/fmu/me.py; this one names a binary it lacks)
    assert "has no binary for this platform" in out and "other" in out
    assert cli.main(["inspect", str(tmp_path / "nothing.fmu")]) == 2
    assert "not found" in capsys.readouterr().err


def _ball_diagram(tmp_path, fmu, extra, t_end=2.0):
    d = tmp_path / "d.yaml"
    d.write_text(f"""
simulation: {{t_end: {t_end}, step: {DT}}}
blocks:
  x: {{type: constant, value: 1.0}}
  z: {{type: constant, value: 0.0}}
  ball: {{type: fmu, path: {fmu}, {extra}}}
connections:
  - z.y -> ball.n
  - z.y -> ball.b
  - x.y -> ball.e
  - x.y -> ball.x
log: [ball.h, ball.acc]
""")
    return d


def _meta_and_traces(folder):
    import pandas as pd
    meta = json.loads((folder / "run.json").read_text())
    files = sorted(folder.glob("traces.*"))
    tr = pd.read_parquet(files[-1]) if files[-1].suffix == ".parquet" else pd.read_csv(files[-1])
    return meta, tr


@pytest.mark.parametrize("isolate", [False, True])
def test_a_stop_request_in_the_last_step_is_terminated_not_ok(types_fmus, tmp_path, isolate):
    # h = 1.95 falls to 0 in the last step (1.9 -> 2.0 = t_end): no later update raises the
    # request, the engine asks the block (stop_request) after the loop
    d = _ball_diagram(tmp_path, types_fmus["types2"], f"h: 1.95, isolate: {str(isolate).lower()}")
    rc = cli.main(["run", str(d), "--out", str(tmp_path / "r"), "--quiet"])
    assert rc == 0
    meta, tr = _meta_and_traces(tmp_path / "r")
    assert meta["status"] == "terminated" and meta["terminated_by"] == "ball"
    assert meta["terminated_at"] == pytest.approx(2.0)
    assert "asked to stop the simulation at t=1.95 " in meta["reason"]
    assert tr["time"].iloc[-1] == pytest.approx(2.0) and tr["ball.h"].iloc[-1] == 0.0
    assert len(tr) == 21  # every sample, the last one included


def test_a_discard_without_a_stop_request_fails_at_that_step(types_fmus, tmp_path):
    # FMI 2.0 fmi2DoStep: Discard = only a subinterval computed; "If possible, the master
    # should retry the simulation with a shorter communication step size" -- a fixed-step
    # master cannot, so the run fails at the step, saying so, with the traces before it
    d = _ball_diagram(tmp_path, types_fmus["types2"], "h: 0.55, ask_stop: false")
    rc = cli.main(["run", str(d), "--out", str(tmp_path / "r"), "--quiet"])
    assert rc == 1
    meta, tr = _meta_and_traces(tmp_path / "r")
    assert meta["status"] == "failed" and meta["failed_at"] == pytest.approx(0.5)
    r = meta["reason"]
    assert "fmi2DoStep returned Discard at t=0.5, dt=0.1 without asking to stop" in r
    assert "it computed up to t=0.55" in r and "fixed grid" in r
    assert tr["time"].iloc[-1] == pytest.approx(0.5)
    np.testing.assert_allclose(tr["ball.h"], 0.55 - np.arange(6) * DT,
                               atol=1e-12)


def _run3(types_fmus, on_zero, sig):
    names = [n for n in sig.dtype.names if n != "time"]
    blk = FMUBlock("t", dt=DT, path=types_fmus["types3"], h=0.55, on_zero=on_zero,
                   inputs=["u"] + names)
    return run_block(blk, sig, names, const=[np.array([1.0, 2.0, 3.0])])


def test_fmi3_discard_and_an_early_return_that_was_not_allowed_fail_clearly(types_fmus):
    ints = [("i8", np.int8), ("u8", np.uint8), ("i16", np.int16), ("u16", np.uint16),
            ("i32", np.int32), ("u32", np.uint32), ("i64", np.int64), ("u64", np.uint64)]
    sig = signals(ints + [("b", np.bool_), ("e", np.int64), ("f", np.float32)], 30)
    with pytest.raises(FMUError, match=r"fmi3DoStep returned Discard at t=0\.5, dt=0\.1 "
                       r"without asking to stop; it computed up to t=0\.55\b.*fixed grid"):
        _run3(types_fmus, 1, sig)
    with pytest.raises(FMUError, match=r"fmi3DoStep returned OK with earlyReturn = true at "
                       r"t=0\.5.*lastSuccessfulTime=0\.55.*earlyReturnAllowed = false"):
        _run3(types_fmus, 2, sig)
    rows, stop = _run3(types_fmus, 0, sig)  # the default: a request to stop, as before
    assert stop is not None and len(rows) == 7


def test_an_fmu_instantiable_once_per_process_gets_one_instance(tmp_path):
    # FMI 2.0 / 3.0 canBeInstantiatedOnlyOncePerProcess = true: a second live instance in
    # the same process is refused in one line; after close, or in a worker, it is fine
    import shutil
    src = tmp_path / "once2"
    shutil.copytree(SRC / "types2", src)
    md = src / "modelDescription.xml"
    md.write_text(md.read_text().replace('<CoSimulation modelIdentifier="types2"',
                                         '<CoSimulation modelIdentifier="types2" '
                                         'canBeInstantiatedOnlyOncePerProcess="true"'))
    fmu = str(build_from_description(src, tmp_path))
    a = FMUBlock("a", dt=DT, path=fmu)
    b = FMUBlock("b", dt=DT, path=fmu)
    c = FMUBlock("c", dt=DT, path=fmu, isolate=True)
    a.setup()
    try:
        with pytest.raises(FMUError, match=r"^FMU block 'b' \(once2\.fmu\): the FMU declares "
                           r"canBeInstantiatedOnlyOncePerProcess = true and block 'a' "
                           r"already has an instance.*isolate: true"):
            b.setup()
        c.setup()  # in its own process
        assert c.outputs(0.0, 0.0, 0.0, 1.0, 0.0)[0] == 0.0
        a.reset()  # the owner may start afresh
    finally:
        a.close()
        c.close()
    b.setup()  # the instance is free again
    b.close()
