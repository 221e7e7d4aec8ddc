"""Long runs (issue #26): a run that keeps no rows in memory hands each row to its trace file
once, the file is the in-memory table bit for bit (and byte for byte whatever the run's
speed), a CSV reads back to the same doubles as the Parquet file, ``--log-step`` and
``export``, and readers that read only the columns they need. Memory flatness is measured by
bench/longrun.py (bench/README.md), not here."""
from __future__ import annotations

import csv
import json
import os
import subprocess

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.csv as pcsv
import pyarrow.parquet as pq
import pytest

from legcosim.runner.api import library as api
from legcosim.runner.engine import jit
from legcosim.runner.store import folder as store, tracewriter
from legcosim.runner.cli.commands import main

from ._cli import EXE, one_line
from ._loops import lag_system
from ._texts import lag_file, lag_step

ENGINES = ["python"] + (["compiled"] if jit.available() else [])


def bits(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float).view(np.int64)


def drained(system, chunk, **kw):
    """A run with ``keep=False``: the rows handed over, the largest trace array seen, the
    result."""
    got, cap = [], [0]

    def on_chunk(T, j, columns):
        cap[0] = max(cap[0], len(T))
        got.append(T[:j].copy())

    res = system.run(chunk=chunk, on_chunk=on_chunk, keep=False, **kw)
    return np.concatenate(got), cap[0], res


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("log_step", [None, 3e-3])
def test_a_run_that_keeps_no_rows_hands_each_row_over_once(engine, log_step):
    s = lag_system()
    s.log_step = log_step
    full = s.run(t_end=1.0, engine=engine).table
    s2 = lag_system()
    s2.log_step = log_step
    rows, cap, res = drained(s2, 97, t_end=1.0, engine=engine)
    le = 1 if log_step is None else 3
    assert res.ok and len(res.table) == 0 and res.info["rows"] == len(full) == 1000 // le + 1
    assert np.array_equal(bits(rows), bits(full))  # every row once, in order, the same bits
    assert cap <= 97 // le + 1  # the trace array holds one chunk, however long the run


def test_a_failing_run_hands_over_the_rows_of_its_last_chunk(tmp_path):
    from legcosim.runner.loader import diagram

    path = lag_file(tmp_path, 0.5)  # fails when 1 - exp(-5 t) > 0.5: t > ln(2) / 5
    full = diagram.load(path).system.run(engine="python")
    rows, _, res = drained(diagram.load(path).system, 50, engine="python")
    assert res.status == full.status == "failed" and res.failed_block == "mon"
    assert len(rows) == res.info["rows"] == len(full.table) == round(np.log(2) / 5 / 1e-3)
    assert np.array_equal(bits(rows), bits(full.table))


def test_the_trace_file_is_the_in_memory_table_whatever_the_run_s_speed(tmp_path, monkeypatch):
    d = tmp_path / "lag.yaml"
    d.write_text(lag_step(70.0))  # 70 001 rows of 3 columns: two row groups
    _, mem = api.run(str(d), engine="python")
    shas = set()
    for interval in ("0", "inf"):  # a part after every chunk, or none
        monkeypatch.setenv("LEGCOSIM_STREAM_INTERVAL", interval)
        out = tmp_path / f"r{interval}"
        _, res = api.run(str(d), out=str(out), engine="python", keep=False)
        assert res.ok and len(res.table) == 0
        f = pq.ParquetFile(out / "traces.parquet")
        sizes = [f.metadata.row_group(g).num_rows for g in range(f.metadata.num_row_groups)]
        assert sizes == [tracewriter.group_rows(3), 70_001 - tracewriter.group_rows(3)]
        df, meta = store.read_run(str(out))
        assert meta["rows"] == len(df) == 70_001 and list(df.columns) == mem.columns
        assert np.array_equal(bits(df.to_numpy()), bits(mem.table))
        shas.add(meta["files"][0]["sha256"])
        assert sorted(os.listdir(out)) == ["run.json", "traces.parquet"]
    tracewriter.write_table(str(tmp_path / "whole.parquet"), mem.columns, mem.table)
    assert shas == {store._sha256(str(tmp_path / "whole.parquet"))}


def test_a_csv_reads_back_to_the_doubles_of_the_parquet_file(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["run", "case1_muscle", "--t-end", "0.05", "--engine", "python", "--csv",
                 "--out", str(out), "-q"]) in (0, 1)
    table = pq.read_table(out / "traces.parquet")
    assert table.num_columns > 200 and table.num_rows == 51
    text = (out / "traces.csv").read_text()
    lines = text.splitlines()
    assert next(csv.reader([lines[0]])) == table.column_names
    # read as doubles (a column of whole numbers would be read as integers: -0.0 as 0) by
    # pyarrow's reader, pandas' and Python's float()
    floats = {c: pa.float64() for c in table.column_names}
    back = pcsv.read_csv(out / "traces.csv",
                         convert_options=pcsv.ConvertOptions(column_types=floats))
    frame = pd.read_csv(out / "traces.csv", dtype=float)
    values = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
    negzero = 0
    for i, name in enumerate(table.column_names):  # every column, every value, bit for bit
        want = bits(table.column(name).to_numpy())
        assert np.array_equal(bits(back.column(name).to_numpy()), want), name
        assert np.array_equal(bits(frame[name].to_numpy()), want), name
        assert np.array_equal(bits(values[:, i]), want), name
        negzero += int((want == np.int64(-2**63)).sum())
    assert negzero > 0  # (signed zeros among them)
    meta = json.loads((out / "run.json").read_text())
    assert {f["name"] for f in meta["files"]} == {"traces.csv", "traces.parquet"}
    # export makes the same bytes, to a file or into a run folder (listed in its run.json)
    assert main(["export", str(out), "--csv", "-o", str(tmp_path / "x.csv")]) == 0
    assert (tmp_path / "x.csv").read_text() == text
    (out / "traces.csv").unlink()
    meta["files"] = [f for f in meta["files"] if f["name"] != "traces.csv"]
    (out / "run.json").write_text(json.dumps(meta))
    capsys.readouterr()
    assert main(["export", str(out), "--csv"]) == 0
    assert capsys.readouterr().out == f"{out / 'traces.csv'}\n"
    assert (out / "traces.csv").read_text() == text
    files = {f["name"]: f for f in json.loads((out / "run.json").read_text())["files"]}
    assert files["traces.csv"] == dict(name="traces.csv", rows=51, bytes=len(text.encode()),
                                       sha256=store._sha256(str(out / "traces.csv")))


INF = """\
simulation: {t_end: 1.0, step: 1.0e-3}
blocks:
  u: {type: step, t0: 0.0, after: 1.0}
  x: {type: state_space, A: [[1000.0]], B: [[1.0]], C: [[1.0]]}
  neg: {type: gain, K: -1.0}
  d: {type: sum, signs: "+-"}
connections: [u.y -> x.u, x.y -> neg.u, x.y -> d.u1, x.y -> d.u2]
"""


def test_signed_zeros_and_non_finite_values_round_trip_through_the_csv(tmp_path):
    # x grows by e per 1 ms step and overflows at t = 0.717 s: the row of that tick is
    # logged (inf, -inf, inf - inf = nan), then the run fails naming x.y
    d = tmp_path / "inf.yaml"
    d.write_text(INF)
    out = tmp_path / "r"
    r = subprocess.run([EXE, "run", str(d), "--out", str(out), "--csv"], capture_output=True,
                       text=True)
    assert r.returncode == 1 and "non-finite value in 'x.y'" in r.stderr
    lines = (out / "traces.csv").read_text().splitlines()
    assert lines[:2] == ["time,u.y,x.y,neg.y,d.y", "0,1,0,-0,0"] and len(lines) == 1 + 718
    assert lines[-1] == "0.717,1,inf,-inf,nan"
    want = pq.read_table(out / "traces.parquet").to_pandas().to_numpy()
    back = pcsv.read_csv(out / "traces.csv").to_pandas().to_numpy()
    nan = np.isnan(want)
    assert nan.sum() == 1 and np.array_equal(np.isnan(back), nan)  # NaN reads back as NaN
    assert np.array_equal(bits(back[~nan]), bits(want[~nan]))  # -0.0 and inf with their sign


def test_log_step_sets_the_logging_rate_and_run_json_says_it(tmp_path, capsys):
    d = tmp_path / "lag.yaml"
    d.write_text(lag_step(1.0))
    out = tmp_path / "r"
    assert main(["run", str(d), "--log-step", "0.01", "--out", str(out), "-q"]) == 0
    df, meta = store.read_run(str(out))
    assert meta["log_step"] == 0.01 and meta["log_every"] == 10 and meta["step"] == 1e-3
    assert len(df) == meta["rows"] == 101
    assert np.array_equal(df["time"].to_numpy(), np.arange(101) * 10 * 1e-3)  # t = k h
    np.testing.assert_allclose(df["lag.y"], 1 - np.exp(-5 * df["time"]), rtol=0, atol=1e-9)
    for bad, said in (("0", "--log-step must be a positive number of seconds, got 0.0"),
                      ("-1", "--log-step must be a positive number of seconds, got -1.0"),
                      ("nan", "--log-step must be a positive number of seconds, got nan"),
                      ("0.0015", "--log-step 0.0015 s is not an integer multiple of the step "
                                 "0.001 s")):
        assert main(["run", str(d), "--log-step", bad, "--out", str(tmp_path / "x")]) == 2
        assert one_line(capsys) == f"<command line>: {said}"
        assert not (tmp_path / "x").exists()
    with pytest.raises(SystemExit) as e:
        main(["run", str(d), "--log-step", "abc"])
    assert e.value.code == 2 and "--log-step: invalid float value: 'abc'" in one_line(capsys)


def test_export_refuses_what_it_cannot_export_in_one_line(tmp_path, capsys):
    d = tmp_path / "lag.yaml"
    d.write_text(lag_step(0.1))
    out = tmp_path / "r"
    assert main(["run", str(d), "--out", str(out), "-q"]) == 0
    assert main(["export", str(tmp_path / "none"), "--csv"]) == 2
    assert one_line(capsys) == f"{tmp_path / 'none'}: no such run folder or file"
    with pytest.raises(SystemExit) as e:
        main(["export", str(out)])
    assert e.value.code == 2 and "one of the arguments --csv is required" in one_line(capsys)
    assert main(["export", str(out), "--csv", "-o", str(tmp_path)]) == 2
    assert one_line(capsys) == f"{tmp_path}: is a folder; name the CSV file to write"
    assert main(["export", str(out / "traces.parquet"), "--csv"]) == 2
    assert "a traces file: name the CSV to write with -o FILE" in one_line(capsys)
    with store.RunFolder(str(out), force=True):  # another process writing the folder
        assert main(["export", str(out), "--csv"]) == 2
        assert one_line(capsys) == (f"<command line>: export into {out}: another legcosim "
                                    f"process (pid {os.getpid()}) is writing this run folder")
    meta = json.loads((out / "run.json").read_text())
    (out / "run.json").write_text(json.dumps(dict(meta, status="incomplete")))
    assert main(["export", str(out), "--csv"]) == 2
    assert "an incomplete run" in one_line(capsys)
    assert main(["export", str(out), "--csv", "--incomplete"]) == 2
    assert "--incomplete: name the CSV to write with -o FILE" in one_line(capsys)
    assert main(["export", str(out), "--csv", "--incomplete", "-o",
                 str(tmp_path / "x.csv")]) == 0
    assert len((tmp_path / "x.csv").read_text().splitlines()) == 1 + 101
    assert not (out / "traces.csv").exists()


def test_compare_and_plot_read_only_the_columns_they_need(tmp_path, capsys, monkeypatch):
    d = lag_file(tmp_path, 2.0)  # columns time, u.y, lag.y, zero.y
    out = tmp_path / "r"
    assert main(["run", d, "--out", str(out), "-q"]) == 0
    asked = []
    read = store.read_run

    def spy(run, allow_incomplete=False, columns=None):
        asked.append(columns)
        return read(run, allow_incomplete, columns)

    monkeypatch.setattr(store, "read_run", spy)
    assert main(["compare", str(out), str(out), "--signals", "lag.y"]) == 0
    assert asked == [["time", "lag.y"]] * 2
    asked.clear()
    assert main(["plot", str(out), "--signals", "u.y,lag.y", "-o", str(tmp_path / "p.png")]) == 0
    assert asked == [["time", "u.y", "lag.y"]]
    asked.clear()  # an expression reads the signals it names
    assert main(["plot", str(out), "--signals", "1e3 * max(lag.y - u.y, zero.y)", "-o",
                 str(tmp_path / "p.png")]) == 0
    assert asked == [["time", "lag.y", "u.y", "zero.y"]]
    asked.clear()  # a signal no run has: every column read, and the plot names it
    assert main(["plot", str(out), "--signals", "lag.y - nope.y", "-o",
                 str(tmp_path / "p.png")]) == 2
    assert asked == [None] and "nope.y" in one_line(capsys)
    asked.clear()
    import legcosim

    r = legcosim.read(str(out), signals=["lag.y"])  # the Python API, likewise
    assert asked == [["time", "lag.y"]] and list(r.traces.columns) == ["lag.y"]
    assert main(["compare", str(out), str(out)]) == 0  # every signal: every column
    capsys.readouterr()
    assert main(["compare", str(out), str(out), "--signals", "lag.yy"]) == 2
    assert one_line(capsys) == "<command line>: unknown signal 'lag.yy'; did you mean 'lag.y'?"
    df, _ = read(str(out), columns=["zero.y"])
    assert list(df.columns) == ["time", "zero.y"] and len(df) == 1001


def test_a_trace_file_that_cannot_be_written_is_one_line(tmp_path, capsys, monkeypatch):
    d = tmp_path / "lag.yaml"
    d.write_text(lag_step(3.0))

    def full(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(tracewriter, "_table", full)
    out = tmp_path / "r"
    assert main(["run", str(d), "--out", str(out), "-q"]) == 2
    assert one_line(capsys) == (f"<command line>: --out {out}: no space left on the device "
                                f"writing {out}/traces.parquet; it is unchanged")
    assert not out.exists() and [f for f in os.listdir(tmp_path) if f.startswith(".")] == []
