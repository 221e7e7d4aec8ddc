"""Faulty FMUs stop a run cleanly, and nothing is lost (runner/fmu/, the ``fmu`` block).

Every case goes end to end through a YAML diagram and the CLI (``legcosim run D --out DIR``):

* run-time faults (the test FMUs of tests/fmu_src/faulty_*: a doStep that returns Error at
  t = 0.5 s, an output that turns NaN/Inf; a binary that does not load): exit 1, one line
  naming the block and the time, ``run.json`` ``failed`` with ``failed_at`` /
  ``failed_block`` / ``reason``, the traces up to the failure on disk (and equal to the
  analytic solution), the instance instantiated and freed exactly once, the block closed
  exactly once, the extraction folder removed, the working directory unchanged;
* faults of the file (no binary for this platform, a zip entry outside the extraction
  folder, a malformed modelDescription.xml): the diagram is refused at load with one line
  ``FILE:LINE: message`` pointing at the block's ``path:`` and exit 2, before anything is
  extracted or instantiated.

Temporary folders are redirected to a per-test folder (``tempfile.tempdir``) that must be
empty after every run; FMI calls are counted by wrapping fmpy's slave classes.
"""
from __future__ import annotations

import json
import os
import re
import shutil
import sys
import tempfile
import textwrap
import zipfile

import fmpy
import numpy as np
import pandas as pd
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import legcosim.runner.fmu.archive as fmu_archive
from legcosim.blocks.base import BlockError
from legcosim.runner.loader import diagram
from legcosim.runner.cli.commands import main
from legcosim.runner.fmu import FMUBlock, FMUError

VERSIONS = (2, 3)
PLATFORM = {2: fmpy.platform, 3: fmpy.platform_tuple}  # binaries/<this platform>/
EXT = fmpy.sharedLibraryExtension
OTHER = ({2: ("win64", ".dll"), 3: ("x86_64-windows", ".dll")} if EXT != ".dll" else
         {2: ("linux64", ".so"), 3: ("x86_64-linux", ".so")})
LINUX = sys.platform.startswith("linux")  # the dynamic loader's messages below are glibc's
PATH_LINE = 6  # the line of 'path:' in the diagrams written by ``diagram_file``


# ---- fixtures and helpers -----------------------------------------------------------------

@pytest.fixture
def calls(monkeypatch):
    """Counts of the FMI life-cycle calls, and of the FMUBlock.close calls that had
    something to release (an instance or an extraction folder; close is idempotent, and
    setup and __del__ call it too)."""
    n: dict[str, int] = {}

    def wrap(cls, meth, key, effective=lambda self: True):
        orig = getattr(cls, meth)

        def counted(self, *a, **k):
            if effective(self):
                n[key] = n.get(key, 0) + 1
            return orig(self, *a, **k)

        monkeypatch.setattr(cls, meth, counted)

    for cls in (FMU2Slave, FMU3Slave):
        for meth in ("instantiate", "terminate", "freeInstance"):
            wrap(cls, meth, meth)
    wrap(FMUBlock, "close", "close", lambda self: self.__dict__.get("_slave") is not None
         or bool(self.__dict__.get("_unzipdir")))
    return n


def rewrite(src, dst, fn):
    """Copy the archive ``src`` to ``dst``; ``fn(name, data)`` returns a list of
    ``(name, data)`` entries to write instead (``[]`` drops the entry)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            for name, data in fn(item.filename, zin.read(item.filename)):
                zout.writestr(zipfile.ZipInfo(name), data)
    return dst


def edit_md(src, dst, edit):
    """Copy ``src`` with ``edit(text) -> text`` applied to modelDescription.xml."""
    def fn(name, data):
        if name == "modelDescription.xml":
            new = edit(data.decode())
            assert new != data.decode(), "the edit changed nothing"
            data = new.encode()
        return [(name, data)]
    return rewrite(src, dst, fn)


def diagram_file(folder, fmu, t_end=1.0, params="", log=None, sample_time=None, extra=""):
    text = textwrap.dedent("""\
        simulation: {{t_end: {t_end}, step: 1.0e-3}}
        blocks:
          u: {{type: constant, value: 2.0}}
          f:
            type: fmu
            path: {fmu}
        """).format(t_end=t_end, fmu=fmu)
    for line in filter(None, params.split(";")):
        text += f"    {line.strip()}\n"
    if sample_time is not None:
        text += f"    sample_time: {sample_time}\n"
    text += extra
    text += "connections: [u.y -> f.u]\n"
    if log is not None:
        text += f"log: [{', '.join(log)}]\n"
    path = folder / "d.yaml"
    path.write_text(text)
    assert text.splitlines()[PATH_LINE - 1].strip().startswith("path:")
    return str(path)


def cli(capsys, d, out="out"):
    rc = main(["run", d, "--out", out, "-q"])
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err + cap.out
    # (a kernel cache that does not have the diagram's kernels yet says it compiles them)
    err = "".join(ln for ln in cap.err.splitlines(True) if not ln.startswith("compiling "))
    return rc, err


def assert_run_failed(err, d, block, t):
    assert err.count("\n") == 1, err
    assert err.startswith(f"{d}: run failed at t = {t:g} s in block '{block}': "), err


def assert_refused(err, d, *fragments):
    assert err.count("\n") == 1, err
    msg = err.strip()
    assert msg.startswith(f"{d}:{PATH_LINE}: block 'f' (fmu): "), msg
    for f in fragments:
        assert f in msg, msg


def read_out(out):
    with open(os.path.join(out, "run.json")) as f:
        meta = json.load(f)
    return meta, pd.read_parquet(os.path.join(out, "traces.parquet"))


def assert_clean(tmp_path):
    """No extraction folder or file left in the private temp folder, nothing anywhere
    outside the working and temp folders."""
    assert os.listdir(tmp_path / "tmp") == []
    assert sorted(os.listdir(tmp_path)) == ["tmp", "work"]


# ---- 1. doStep returns Error at t = 0.5 s -------------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("sample_time", [None, 0.002])
def test_error_status_in_do_step_stops_the_run(faulty_fmus, work, tmp_path, calls, capsys,
                                               version, sample_time):
    shutil.copy(faulty_fmus[("faulty_step", version)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", sample_time=sample_time)
    rc, err = cli(capsys, d)
    assert rc == 1
    assert_run_failed(err, d, "f", 0.5)
    assert f"fmi{version}DoStep returned Error at t=0.5" in err
    assert "simulated fault" in err  # the FMU's own log message
    meta, tr = read_out("out")
    assert meta["status"] == "failed" and meta["failed_block"] == "f"
    assert meta["failed_at"] == 0.5 and "DoStep returned Error" in meta["reason"]
    # the traces up to the failure: y' = 2 from y(0) = 0, held between samples
    t = tr["time"].to_numpy()
    assert t[-1] == pytest.approx(0.5, abs=1e-12) and len(t) == 501
    period = 1e-3 if sample_time is None else sample_time
    np.testing.assert_allclose(tr["f.y"], 2.0 * period * np.floor(t / period + 1e-9),
                               rtol=0, atol=1e-12)
    # one instance, freed once, not terminated (FMI: only reset/free after Error)
    assert calls == {"instantiate": 1, "freeInstance": 1, "close": 1}
    assert_clean(tmp_path)


def test_error_time_follows_the_parameter(faulty_fmus, work, tmp_path, calls, capsys):
    shutil.copy(faulty_fmus[("faulty_step", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", params="t_fail: 0.123")
    rc, err = cli(capsys, d)
    assert rc == 1
    assert_run_failed(err, d, "f", 0.123)
    meta, tr = read_out("out")
    assert meta["failed_at"] == pytest.approx(0.123, abs=1e-12)
    assert tr["time"].iloc[-1] == pytest.approx(0.123, abs=1e-12)
    assert calls == {"instantiate": 1, "freeInstance": 1, "close": 1}
    assert_clean(tmp_path)


# ---- 2. an output turns NaN / Inf ---------------------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("kind,text", [(0, "z=nan"), (1, "z=inf"), (2, "z=-inf")])
def test_nonfinite_output_stops_the_run(faulty_fmus, work, tmp_path, calls, capsys, version,
                                        kind, text):
    shutil.copy(faulty_fmus[("faulty_nan", version)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", params=f"t_bad: 0.3; kind: {kind}")
    rc, err = cli(capsys, d)
    assert rc == 1
    assert_run_failed(err, d, "f", 0.3)
    assert f"non-finite output {text} at t=0.3" in err
    meta, tr = read_out("out")
    assert meta["status"] == "failed" and meta["failed_block"] == "f"
    assert meta["failed_at"] == pytest.approx(0.3, abs=1e-12)
    # every row kept is finite and exact: y = z = 2 t up to the step before the fault
    assert tr["time"].iloc[-1] == pytest.approx(0.299, abs=1e-12) and len(tr) == 300
    assert np.isfinite(tr.to_numpy()).all()
    np.testing.assert_allclose(tr["f.y"], 2.0 * tr["time"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(tr["f.z"], tr["f.y"])
    # a NaN output is no FMI error: the instance is terminated and freed, once each
    assert calls == {"instantiate": 1, "terminate": 1, "freeInstance": 1, "close": 1}
    assert_clean(tmp_path)


def test_nonfinite_output_is_blamed_on_the_fmu_even_when_not_logged(faulty_fmus, work,
                                                                    tmp_path, calls, capsys):
    # only the downstream gain is logged: the master's NaN check alone would blame 'g'
    shutil.copy(faulty_fmus[("faulty_nan", 2)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", params="t_bad: 0.3", log=["g.y"],
                     extra="  g: {type: gain, K: 3.0}\n")
    text = open(d).read().replace("connections: [u.y -> f.u]",
                                  "connections: [u.y -> f.u, f.z -> g.u]")
    open(d, "w").write(text)
    rc, err = cli(capsys, d)
    assert rc == 1
    assert_run_failed(err, d, "f", 0.3)
    meta, tr = read_out("out")
    assert meta["failed_block"] == "f" and list(tr.columns) == ["time", "g.y"]
    assert np.isfinite(tr["g.y"]).all()
    np.testing.assert_allclose(tr["g.y"], 6.0 * tr["time"], rtol=0, atol=1e-12)
    assert calls["freeInstance"] == 1 and calls["close"] == 1  # one FMUBlock
    assert_clean(tmp_path)


@pytest.mark.parametrize("version", VERSIONS)
def test_nonfinite_initial_output_fails_at_setup(faulty_fmus, work, tmp_path, calls, capsys,
                                                 version):
    shutil.copy(faulty_fmus[("faulty_nan", version)], work / "f.fmu")
    d = diagram_file(work, "f.fmu", params="t_bad: 0.0")
    rc, err = cli(capsys, d)
    assert rc == 1
    assert_run_failed(err, d, "f", 0.0)
    assert "non-finite output z=nan at t=0 (the initial outputs)" in err
    meta, tr = read_out("out")
    assert meta["failed_at"] == 0.0 and meta["failed_block"] == "f" and len(tr) == 0
    assert calls == {"instantiate": 1, "terminate": 1, "freeInstance": 1, "close": 1}
    assert_clean(tmp_path)


def test_a_reset_clears_a_nonfinite_output(faulty_fmus, work, tmp_path):
    b = FMUBlock("f", dt=1e-3, path=str(faulty_fmus[("faulty_nan", 3)]), t_bad=0.002)
    b.setup()
    assert b.outputs(0.0) == (0.0, 0.0)
    b.update(0.0, 1.0)
    assert b.outputs(1e-3) == pytest.approx((1e-3, 1e-3), abs=1e-15)
    b.update(1e-3, 1.0)  # the outputs at 2e-3 are read here; the fault surfaces next
    for _ in range(2):
        with pytest.raises(FMUError, match=r"non-finite output z=nan at t=0.002"):
            b.outputs(2e-3)
    with pytest.raises(FMUError, match="non-finite"):
        b.update(2e-3, 1.0)
    b.reset()
    assert b.outputs(0.0) == (0.0, 0.0)
    b.close()
    assert_clean(tmp_path)


# ---- 3. no (loadable) binary for this platform --------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_no_binary_for_this_platform_is_refused_at_load(faulty_fmus, work, tmp_path, calls,
                                                        capsys, version):
    plat = PLATFORM[version]
    other, ext = OTHER[version]

    def only_other(name, data):
        if name.startswith(f"binaries/{plat}/"):
            return [(f"binaries/{other}/faulty_step{ext}", data)]
        return [(name, data)]

    rewrite(faulty_fmus[("faulty_step", version)], work / "f.fmu", only_other)
    d = diagram_file(work, "f.fmu")
    for cmd in ("validate", "run"):
        rc = main([cmd, d] + (["--out", "out"] if cmd == "run" else []))
        err = capsys.readouterr().err
        assert rc == 2
        assert_refused(err, d, "no binary for this platform",
                       f"binaries/{plat}/faulty_step{EXT} is missing",
                       f"binaries for {other}", "ships C sources")
    assert not os.path.exists("out") and calls == {}
    assert_clean(tmp_path)
    # no binaries and no sources at all
    rewrite(faulty_fmus[("faulty_step", version)], work / "f.fmu",
            lambda n, data: [] if n.startswith(("binaries/", "sources/")) else [(n, data)])
    rc, err = cli(capsys, d)
    assert rc == 2
    assert_refused(err, d, "no binary for this platform", "the FMU has no binaries)")


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("binary,fragment", [
    (b"not an ELF file", "file too short"),
    ("other-version", "undefined symbol: fmi"),
])
def test_binary_that_does_not_load_fails_the_run_at_setup(faulty_fmus, work, tmp_path, calls,
                                                          capsys, version, binary, fragment):
    if binary == "other-version":  # the other FMI version's library under this name
        other = faulty_fmus[("faulty_step", 5 - version)]
        with zipfile.ZipFile(other) as zf:
            binary = zf.read(f"binaries/{PLATFORM[5 - version]}/faulty_step{EXT}")
    rewrite(faulty_fmus[("faulty_step", version)], work / "f.fmu",
            lambda n, data: [(n, binary if n.endswith(EXT) else data)])
    d = diagram_file(work, "f.fmu")
    rc, err = cli(capsys, d)  # a relative --out: fmpy leaves the cwd in the binary's folder
    assert rc == 1
    assert_run_failed(err, d, "f", 0.0)
    assert f"setup failed: FMUError: FMU block 'f' (f.fmu): cannot load the binary " \
           f"binaries/{PLATFORM[version]}/faulty_step{EXT}" in err
    assert fragment in err or not LINUX
    assert str(tmp_path / "tmp") not in err  # no temporary path in the message
    assert os.getcwd() == str(work)
    meta, tr = read_out(work / "out")
    assert meta["status"] == "failed" and meta["failed_at"] == 0.0 and len(tr) == 0
    assert calls == {}  # nothing instantiated; setup removed its folder itself
    assert_clean(tmp_path)
    # the block cleans up after itself, before any close()
    b = FMUBlock("f", path=str(work / "f.fmu"))
    with pytest.raises(FMUError, match="cannot load the binary"):
        b.setup()
    assert b._unzipdir is None and os.listdir(tmp_path / "tmp") == []
    assert os.getcwd() == str(work)


# ---- 4. zip entries outside the extraction folder -----------------------------------------

def evil_entries(tmp_path):
    return [
        "../evil.txt",
        "sources/../../evil.txt",
        str(tmp_path / "abs" / "evil.txt"),  # an absolute path
        "..\\evil.txt",
        "C:/evil.txt",
    ]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("k", range(5))
def test_zip_entry_outside_the_folder_is_refused_before_extraction(faulty_fmus, work,
                                                                   tmp_path, calls, capsys,
                                                                   version, k):
    entry = evil_entries(tmp_path)[k]
    rewrite(faulty_fmus[("faulty_step", version)], work / "f.fmu",
            lambda n, data: [(n, data)] + ([(entry, b"pwned")]
                                           if n == "modelDescription.xml" else []))
    with zipfile.ZipFile(work / "f.fmu") as zf:
        assert entry in [i.orig_filename for i in zf.infolist()]
    d = diagram_file(work, "f.fmu")
    rc, err = cli(capsys, d)
    assert rc == 2
    assert_refused(err, d, "is refused", repr(entry), "outside the extraction folder")
    assert calls == {} and not os.path.exists("out")
    assert_clean(tmp_path)
    assert not list(tmp_path.rglob("evil.txt"))


def test_archive_swapped_after_load_is_refused_at_setup(faulty_fmus, work, tmp_path, calls):
    good = faulty_fmus[("faulty_step", 2)]
    shutil.copy(good, work / "f.fmu")
    loaded = diagram.load(diagram_file(work, "f.fmu"))
    rewrite(good, work / "g.fmu", lambda n, data: [(n, data)] + (
        [("../evil.txt", b"pwned")] if n == "modelDescription.xml" else []))
    os.replace(work / "g.fmu", work / "f.fmu")
    res = loaded.system.run()
    assert res.status == "failed" and res.failed_block == "f" and res.failed_at == 0.0
    assert "is refused" in res.reason and "'../evil.txt'" in res.reason
    assert calls == {}
    assert_clean(tmp_path)
    assert not list(tmp_path.rglob("evil.txt"))


def test_oversized_or_non_zip_archives_are_refused(faulty_fmus, work, tmp_path, calls, capsys,
                                                   monkeypatch):
    shutil.copy(faulty_fmus[("faulty_step", 3)], work / "f.fmu")
    d = diagram_file(work, "f.fmu")
    with zipfile.ZipFile(work / "f.fmu") as zf:
        size = sum(i.file_size for i in zf.infolist())
    monkeypatch.setattr(fmu_archive, "MAX_UNPACKED_BYTES", size - 1)
    rc, err = cli(capsys, d)
    assert rc == 2
    assert_refused(err, d, "is refused: it would unpack to")
    monkeypatch.setattr(fmu_archive, "MAX_UNPACKED_BYTES", size)  # exactly the limit: fine
    FMUBlock("f", path=str(work / "f.fmu"))
    (work / "f.fmu").write_text("modelDescription.xml\n")  # not a zip at all
    rc, err = cli(capsys, d)
    assert rc == 2
    assert_refused(err, d, "is not an FMU: cannot open it as a zip archive")
    assert calls == {}
    assert_clean(tmp_path)


# ---- 5. malformed modelDescription.xml ----------------------------------------------------

def _dup_param_input(v):
    # parameter y0 (vr 2) gets the value reference of input u (vr 3): both have a start
    return lambda s: s.replace('name="y0" valueReference="2"', 'name="y0" valueReference="3"')


def _dup_input_output(v):
    def edit(s):
        s = s.replace('name="y" valueReference="4"', 'name="y" valueReference="3"')
        if v == 3:  # FMI 3.0 ModelStructure refers to value references
            s = s.replace('valueReference="4" dependencies', 'valueReference="3" dependencies')
            s = s.replace('<InitialUnknown valueReference="4"',
                          '<InitialUnknown valueReference="3"')
        return s
    return edit


MD_CASES = {
    "tag mismatch": (lambda v: lambda s: s.replace("</ModelVariables>", "</ModelVariable>"),
                     ["not well-formed XML", "Opening and ending tag mismatch"]),
    "truncated": (lambda v: lambda s: s[:len(s) // 2], ["not well-formed XML"]),
    "missing valueReference": (
        lambda v: lambda s: s.replace('name="y" valueReference="4"', 'name="y"'),
        ["not valid", "'valueReference' is required but missing"]),
    "missing name": (
        lambda v: lambda s: s.replace('name="u" valueReference="3"', 'valueReference="3"'),
        ["not valid", "'name' is required but missing"]),
    "duplicate valueReference (parameter, input)": (
        _dup_param_input, ["not valid", "'y0' (parameter) and 'u' (input) share value "
                           "reference 3"]),
    "duplicate valueReference (input, output)": (
        _dup_input_output, ["not valid", "'u' (input) and 'y' (output) share value "
                            "reference 3"]),
}


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("validate", [True, False])
@pytest.mark.parametrize("case", list(MD_CASES))
def test_malformed_model_description_is_refused_at_load(faulty_fmus, work, tmp_path, calls,
                                                        capsys, version, validate, case):
    make_edit, fragments = MD_CASES[case]
    edit_md(faulty_fmus[("faulty_step", version)], work / "f.fmu", make_edit(version))
    d = diagram_file(work, "f.fmu", params="" if validate else "validate: false")
    rc, err = cli(capsys, d)
    assert rc == 2
    if validate and version == 3 and case.startswith("duplicate"):
        fragments = ["not valid", "has the same value reference"]  # fmpy's own rule
    if not validate and version == 3 and case == "missing name":
        # fmpy's reader silently drops the nameless variable; the block's own check
        fragments = ["not valid", "a Float64 element (line 16) has no name"]
    assert_refused(err, d, *fragments)
    assert calls == {} and not os.path.exists("out")
    assert_clean(tmp_path)


def test_missing_model_description_is_refused(faulty_fmus, work, tmp_path, capsys):
    rewrite(faulty_fmus[("faulty_step", 2)], work / "f.fmu",
            lambda n, data: [] if n == "modelDescription.xml" else [(n, data)])
    d = diagram_file(work, "f.fmu")
    rc, err = cli(capsys, d)
    assert rc == 2
    assert_refused(err, d, "modelDescription.xml")
    assert_clean(tmp_path)


def test_fmi2_aliases_without_a_conflict_are_accepted(faulty_fmus, work, tmp_path):
    # FMI 2.0 allows aliases: a calculated output sharing the value reference of another
    # output is legal (and reads the same value)
    def edit(s):
        extra = ('    <ScalarVariable name="y_alias" valueReference="4" causality="output" '
                 'variability="continuous" initial="calculated"><Real/></ScalarVariable>\n')
        s = s.replace("  </ModelVariables>", extra + "  </ModelVariables>")
        s = s.replace('      <Unknown index="5" dependencies=""/>\n    </Outputs>',
                      '      <Unknown index="5" dependencies=""/>\n'
                      '      <Unknown index="6" dependencies=""/>\n    </Outputs>')
        s = s.replace('      <Unknown index="5"/>\n    </InitialUnknowns>',
                      '      <Unknown index="5"/>\n      <Unknown index="6"/>\n'
                      '    </InitialUnknowns>')
        return s
    edit_md(faulty_fmus[("faulty_step", 2)], work / "f.fmu", edit)
    b = FMUBlock("f", dt=1e-3, path=str(work / "f.fmu"))
    assert [p.name for p in b.out_ports] == ["y", "y_alias"]
    b.setup()
    b.update(0.0, 2.0)
    assert b.outputs(1e-3) == pytest.approx((2e-3, 2e-3), abs=1e-15)
    b.close()
    assert_clean(tmp_path)


# ---- Fatal: no FMI call afterwards --------------------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_after_fatal_no_fmi_function_is_called(faulty_fmus, work, tmp_path, calls, version):
    # the glue of fmus/common turns every model failure into Error; a Fatal status is
    # simulated by swapping the block's doStep pointer for one that returns fmiFatal (4)
    b = FMUBlock("f", dt=1e-3, path=str(faulty_fmus[("faulty_step", version)]))
    b.setup()
    b.update(0.0, 1.0)
    b._f_step = lambda *a: 4
    with pytest.raises(FMUError, match=r"DoStep returned Fatal at t=0.001") as ei:
        b.update(1e-3, 1.0)
    assert ei.value.status == 4
    with pytest.raises(FMUError, match="failed before"):
        b.update(2e-3, 1.0)
    b.close()
    b.close()
    # neither terminate nor freeInstance; the one effective close removed the folder
    assert calls == {"instantiate": 1, "close": 1}
    assert_clean(tmp_path)


def test_block_error_from_the_file_names_the_path_parameter(faulty_fmus, work):
    edit_md(faulty_fmus[("faulty_step", 2)], work / "f.fmu",
            lambda s: s.replace("</ModelVariables>", "</ModelVariable>"))
    with pytest.raises(BlockError) as ei:
        FMUBlock("f", path=str(work / "f.fmu"))
    assert ei.value.param == "path" and "\n" not in str(ei.value)
    assert re.search(r"line \d+", str(ei.value))
