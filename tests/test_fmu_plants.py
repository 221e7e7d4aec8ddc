"""The DC-motor and leg-plant FMUs (fmus/dc_motor, fmus/leg_plant; FMI 2.0 and 3.0) against
their Python blocks (blocks/leg/motor.py ``dc_motor``, blocks/leg/plant.py ``leg_plant``).

The FMUs reimplement the blocks' documented algorithms, so on the same input signals their
traces must agree to rounding (the motor's ZOH matrices come from a different matrix
exponential, a few ulp apart; the plant repeats the float sequence exactly). Also: fmpy
validation, standalone runs of the default experiments with physical checks, independent
instances, error statuses for bad parameters and NaN inputs, start on the reference, and the
whole Case1 diagrams with every motor and plant swapped for its FMU.
"""
from __future__ import annotations

import math
import zlib

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from legcosim.blocks.leg.dynamics import energy
from legcosim.blocks.leg.motor import DCMotor
from legcosim.blocks.leg.plant import LegPlant
from legcosim.runner.cli import commands as cli
from legcosim.runner.view import compare
from legcosim.runner.store import folder as store
from legcosim.blocks.base import BlockError
from legcosim.runner.fmu import FMUBlock, FMUError

DT = 1e-4
VERSIONS = (2, 3)
RATIO_CONV = 1 / 28.5               # joint gear (diagrams/params/thesis.yaml)
RATIO_MUSCLE = 0.03 / (2 / 3 * 28.5)  # wire pulley behind the muscle gear
ATOL = 1e-9


def motor_fmu(fmus, version, fmu="dc_motor", **params):
    """The motor FMU ``fmu``: ``dc_motor`` (a joint gear: rad, N m), ``dc_motor_wire`` (m, N)
    or ``dc_motor_voltage`` (mode voltage: ref in V); fmus/dc_motor/fmu.yaml."""
    b = FMUBlock(name="m", dt=DT, path=str(fmus[(fmu, version)]), **params)
    b.setup()
    return b


def plant_fmu(fmus, version, **params):
    b = FMUBlock(name="p", dt=DT, path=str(fmus[("leg_plant", version)]), **params)
    b.setup()
    return b


def python_block(cls, **params):
    b = cls(name="py", dt=DT, **params)
    b.setup()
    return b


def drive(blocks, inputs):
    """Run blocks side by side with the master's protocol (outputs at t, then update with the
    inputs held); ``inputs[k]`` is the tuple of port values at tick k. Returns one array
    (ticks x flattened outputs) per block."""
    traces = [[] for _ in blocks]
    for k, u in enumerate(inputs):
        t = k * DT
        for b, tr in zip(blocks, traces):
            tr.append(np.hstack([np.atleast_1d(y) for y in b.outputs(t, *u)]))
        for b in blocks:
            b.update(t, *u)
    for b in blocks:
        b.close()
    return [np.array(tr) for tr in traces]


def piecewise(rng, n, hold, lo, hi, width=None):
    """Random piecewise-constant signal: a new uniform value every ``hold`` ticks."""
    shape = (-(-n // hold),) if width is None else (-(-n // hold), width)
    return np.repeat(rng.uniform(lo, hi, shape), hold, axis=0)[:n]


# ---- dc_motor -----------------------------------------------------------------------------

MOTOR_CASES = {
    # name: (Python parameters, FMU parameters, reference amplitude (output side), load
    # amplitude); the FMU: dc_motor_wire for a wire ratio, dc_motor_voltage in mode voltage. References jump every 80 ms by up to 95 motor radians, so the motor
    # accelerates at the current limit until the back-emf drives the voltage into its limit;
    # loads reach ~80 % of the stall load Kt i_max / ratio (4.3 N m at the joint, 96 N on
    # the wire), where the hard current limit is still feasible.
    "conv_position": (dict(ratio=RATIO_CONV), dict(ratio=RATIO_CONV), 2.5, 3.5),
    "muscle_reference_offnominal": (
        dict(ratio=RATIO_MUSCLE, start="reference", Jn=1.6e-5, Ktn=0.028),
        dict(ratio=RATIO_MUSCLE, start="reference", Jn=1.6e-5, Ktn=0.028), 0.15, 80.0),
    "conv_no_dob": (dict(ratio=RATIO_CONV, dob=False, wp=200.0, zeta=0.8),
                    dict(ratio=RATIO_CONV, dob=False, wp=200.0, zeta=0.8), 2.5, 3.5),
    "conv_voltage": (dict(ratio=RATIO_CONV, mode="voltage"),
                     dict(ratio=RATIO_CONV, mode=1), 40.0, 3.5),  # an item by its value
}


@pytest.mark.parametrize("case", sorted(MOTOR_CASES))
@pytest.mark.parametrize("version", VERSIONS)
def test_motor_fmu_equals_the_python_block_with_limits_active(project_fmus, version, case):
    py_par, fmu_par, ref_amp, load_amp = MOTOR_CASES[case]
    rng = np.random.default_rng(zlib.crc32(case.encode()))
    n = 4000
    ref = piecewise(rng, n, 800, -ref_amp, ref_amp)
    load = piecewise(rng, n, 130, -load_amp, load_amp)
    py = python_block(DCMotor, **py_par)
    fmu = "dc_motor_wire" if "muscle" in case else \
        "dc_motor_voltage" if "voltage" in case else "dc_motor"
    fm = motor_fmu(project_fmus, version, fmu, **fmu_par)
    a, b = drive([py, fm], list(zip(ref, load)))
    # The ZOH matrices of the two come from different matrix exponentials (scipy's Pade-13
    # and the FMU's Taylor core), a few ulp apart; during saturation the motor integrates
    # open loop, so these differences drift to ~1e-10 over the 0.4 s, far below 1e-9.
    np.testing.assert_allclose(b, a, rtol=0, atol=ATOL)
    # the limits were active: the voltage sat on 24 V, the current reached 5 A (the hard
    # limit holds it there exactly in voltage mode; in position mode the current limiter
    # clamps i_ref and the sampled current loop follows it to within 0.2 %)
    i, V = a[:, 2], a[:, 3]
    assert np.sum(np.abs(V) == 24.0) > 50
    assert 4.99 < np.max(np.abs(i)) <= 5.0 + 1e-9
    if "voltage" in case:
        assert np.sum(np.abs(np.abs(i) - 5.0) < 1e-12) > 50


@pytest.mark.parametrize("version", VERSIONS)
def test_motor_zoh_matches_a_50_digit_matrix_exponential(project_fmus, version):
    # Voltage mode from rest: one step with V (or the load) held gives z1 = Gam u, a second
    # z2 = Phi Gam u + Gam u. Compare with expm([[A, B], [0, 0]] dt) in 50-digit arithmetic
    # (independent of both scipy and the FMU's scaling-and-squaring Taylor series).
    import mpmath
    from legcosim.blocks.leg.motor import motor_matrices
    mpmath.mp.dps = 50
    A, B = motor_matrices(1.34e-5, 3.5077e-6, 0.0302, 0.0302, 0.08e-3, 0.316)
    M = np.zeros((5, 5))
    M[:3, :3], M[:3, 3:] = A, B
    E = mpmath.expm(mpmath.matrix((M * DT).tolist()))
    Phi = np.array([[float(E[r, c]) for c in range(3)] for r in range(3)])
    Gam = np.array([[float(E[r, c]) for c in range(3, 5)] for r in range(3)])
    for u in ((1.0, 0.0), (0.0, 0.05)):   # V = 1 V, or a 0.05 N m load (ratio 1)
        fm = motor_fmu(project_fmus, version, "dc_motor_voltage", mode="voltage")
        fm.outputs(0.0, u[0], u[1])
        fm.update(0.0, u[0], u[1])
        z1 = np.array(fm.outputs(DT)[:3])
        fm.update(DT, u[0], u[1])
        z2 = np.array(fm.outputs(2 * DT)[:3])
        fm.close()
        g = Gam @ np.array(u)
        np.testing.assert_allclose(z1, g, rtol=2e-15, atol=0)
        np.testing.assert_allclose(z2, Phi @ g + g, rtol=4e-15, atol=0)


@pytest.mark.parametrize("version", VERSIONS)
def test_motor_fmu_ports_equal_the_python_blocks(project_fmus, version):
    fm = motor_fmu(project_fmus, version, start="reference")
    py = DCMotor(start="reference")
    assert [(p.name, p.width) for p in fm.in_ports] == [(p.name, p.width) for p in py.in_ports]
    assert [(p.name, p.width) for p in fm.out_ports] == [(p.name, p.width) for p in py.out_ports]
    # the reference is an input the initial outputs read: a feedthrough port in both
    assert [p.feedthrough for p in fm.in_ports] == [p.feedthrough for p in py.in_ports] \
        == [True, False]
    fm.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_motor_fmu_starts_on_the_reference(project_fmus, version):
    fm = motor_fmu(project_fmus, version, "dc_motor_wire", ratio=RATIO_MUSCLE, start="reference")
    x, v, i, V, tau_hat = fm.outputs(0.0, 0.0123, -40.0)   # read at t = 0
    assert x == pytest.approx(0.0123, rel=1e-15)
    assert (v, i, V, tau_hat) == (0.0, 0.0, 0.0, 0.0)
    # first step: static equilibrium under the first load, i = -ratio*load/Kt ...
    fm.update(0.0, 0.0123, -40.0)
    x1, v1, i1, _V1, tau1 = fm.outputs(DT)
    assert i1 == pytest.approx(RATIO_MUSCLE * 40.0 / 0.0302, rel=1e-9)
    assert abs(x1 - 0.0123) < 1e-9 and abs(v1) < 1e-6  # ... so it holds its position
    assert tau1 == pytest.approx(-RATIO_MUSCLE * 40.0, rel=1e-3)  # observer holds the load
    fm.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_motor_default_experiment_settles_on_its_step(project_fmus, version):
    # standalone fmpy run: a 0.1 rad reference step from rest (start values), no load; the
    # critically damped position loop (wp = 300 rad/s) settles within the 50 ms experiment
    path = str(project_fmus[("dc_motor", version)])
    res = fmpy.simulate_fmu(path, start_values={"ref": 0.1})
    t, x, i = res["time"], res["x"], res["i"]
    assert t[-1] == pytest.approx(0.05)
    assert x[0] == 0.0 and x[-1] == pytest.approx(0.1, abs=1e-5)
    assert np.max(x) < 0.1 * (1 + 1e-3)              # no overshoot (zeta = 1, DOB on)
    assert abs(i[-1]) < 1e-3 and np.max(np.abs(i)) < 5.0


# ---- leg_plant ----------------------------------------------------------------------------

PLANT_CASES = {
    "stance_params": (dict(leg="stance", q0=[1.7, 0.3], qd0=[0.2, -0.1], damping=0.5),
                      dict(leg="stance", q0=[1.7, 0.3], qd0=[0.2, -0.1], damping=0.5)),
    "swing_params": (dict(leg="swing", q0=[1.48, -0.17], n_sub=3, m1=2.5, lc2=0.08),
                     dict(leg="swing", q0=[1.48, -0.17], n_sub=3, m1=2.5, lc2=0.08)),
    "stance_reference": (dict(leg="stance", start="reference", l1=0.25, r2=0.02),
                         dict(leg="stance", start="reference", l1=0.25, r2=0.02)),
    "swing_reference": (dict(leg="swing", start="reference", damping=0.2, n_sub=2),
                        dict(leg=1, start=1, damping=0.2, n_sub=2)),  # item values
}


@pytest.mark.parametrize("case", sorted(PLANT_CASES))
@pytest.mark.parametrize("version", VERSIONS)
def test_plant_fmu_equals_the_python_block(project_fmus, version, case):
    py_par, fmu_par = PLANT_CASES[case]
    rng = np.random.default_rng(zlib.crc32(case.encode()))
    n = 3000
    tau = piecewise(rng, n, 150, -25.0, 25.0, 2)
    F = piecewise(rng, n, 400, -60.0, 60.0, 2)
    q_init, qd_init = np.array([1.62, 0.21]), np.array([-0.3, 0.4])
    py = python_block(LegPlant, **py_par)
    fm = plant_fmu(project_fmus, version, **fmu_par)
    inputs = [(tau[k], F[k]) + ((q_init, qd_init) if "reference" in case else ())
              for k in range(n)]
    if "reference" not in case:  # the FMU always has the q_init/qd_init inputs
        fm_inputs = [u + (q_init, qd_init) for u in inputs]
        traces = []
        for blk, ins in ((py, inputs), (fm, fm_inputs)):
            traces += drive([blk], ins)
        a, b = traces
    else:
        a, b = drive([py, fm], inputs)
    np.testing.assert_allclose(b, a, rtol=0, atol=ATOL)
    assert np.max(np.abs(a[:, 2:])) > 1.0  # the leg really moved (rates > 1 rad/s)
    if "reference" in case:
        np.testing.assert_array_equal(a[0], np.r_[q_init, qd_init])


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_fmu_ports_equal_the_python_blocks(project_fmus, version):
    fm = plant_fmu(project_fmus, version, start="reference")
    py = LegPlant(start="reference")
    for f, p in ((fm.in_ports, py.in_ports), (fm.out_ports, py.out_ports)):
        assert [(x.name, x.width, x.feedthrough) for x in f] == \
            [(x.name, x.width, x.feedthrough) for x in p]
    fm.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_plant_default_experiment_conserves_energy(project_fmus, version):
    # standalone fmpy run: the stance leg released from the Case1 start pose with no torque
    # falls under gravity; without damping RK4 at 1e-4 s keeps the energy
    path = str(project_fmus[("leg_plant", version)])
    res = fmpy.simulate_fmu(path)
    q = np.c_[res["q[1]"], res["q[2]"]]
    qd = np.c_[res["qd[1]"], res["qd[2]"]]
    assert res["time"][-1] == pytest.approx(0.5)
    E = np.array([energy("stance", a, b) for a, b in zip(q, qd)])
    assert np.ptp(qd) > 1.0                       # it moved
    assert np.max(np.abs(E - E[0])) < 1e-6 * np.max(np.abs(E))
    np.testing.assert_allclose(q[0], [math.radians(95), 0.1745329251994313], atol=1e-12)


# ---- both FMUs: validity, independence, errors ----------------------------------------------

FMUS = [(n, v) for n in ("dc_motor", "dc_motor_wire", "dc_motor_voltage", "leg_plant")
        for v in VERSIONS]


@pytest.mark.parametrize("name,version", FMUS)
def test_fmu_is_valid(project_fmus, name, version):
    assert validate_fmu(str(project_fmus[(name, version)])) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_two_instances_are_independent(project_fmus, version):
    # two motor FMUs with different parameters, stepped interleaved in one process, each
    # equal to its own Python twin
    rng = np.random.default_rng(7)
    n = 1500
    ref = piecewise(rng, n, 100, -0.5, 0.5)
    load = piecewise(rng, n, 70, -3.0, 3.0)
    py1, py2 = python_block(DCMotor, ratio=RATIO_CONV), python_block(DCMotor, ratio=0.02, wp=150.0)
    f1 = motor_fmu(project_fmus, version, ratio=RATIO_CONV)
    f2 = motor_fmu(project_fmus, version, ratio=0.02, wp=150.0)
    a1, a2, b1, b2 = drive([py1, py2, f1, f2], list(zip(ref, load)))
    np.testing.assert_allclose(b1, a1, rtol=0, atol=ATOL)
    np.testing.assert_allclose(b2, a2, rtol=0, atol=ATOL)
    assert np.max(np.abs(a1 - a2)) > 0.1


BAD = [("dc_motor", dict(J=-1.0), "'J'"), ("dc_motor", dict(ratio=0.0), "'ratio'"),
       ("dc_motor", dict(i_max=0.0, start=1), "'i_max'"),
       ("leg_plant", dict(m1=-3.0), "'m1'"),
       ("leg_plant", dict(lc1=-0.5, start="reference"), "lc1")]


@pytest.mark.parametrize("name,params,message", BAD)
@pytest.mark.parametrize("version", VERSIONS)
def test_bad_parameter_is_an_error_with_a_message(project_fmus, version, name, params,
                                                  message):
    blk = FMUBlock(name="bad", dt=DT, path=str(project_fmus[(name, version)]), **params)
    with pytest.raises(FMUError) as e:
        blk.setup()  # fails in setup, also when initialization is deferred (start = 1)
    assert e.value.status == 3
    assert any(message in m for _s, _c, m in e.value.messages), e.value.messages
    blk.close()


@pytest.mark.parametrize("version", VERSIONS)
def test_parameter_outside_its_declared_range_is_refused(project_fmus, version):
    blk = FMUBlock(name="bad", dt=DT, path=str(project_fmus[("dc_motor", version)]), J=-1.0)
    with pytest.raises(FMUError, match="'J'"):
        blk.setup()
    blk.close()
    motor, plant, volt = (str(project_fmus[(n, version)])
                          for n in ("dc_motor", "leg_plant", "dc_motor_voltage"))
    # choices, booleans and integers are refused when the block is built, with the words; a
    # variant offers only its own words (the unit of ref differs in mode voltage)
    for path, kw, msg in ((motor, dict(mode="voltage"), r"items: position$"),
                          (motor, dict(mode=1), r"items: position \(0\)$"),
                          (volt, dict(mode="position"), r"items: voltage$"),
                          (volt, dict(start="reference"), r"items: x0$"),
                          (motor, dict(start=0.5), r"items: x0 \(0\), reference \(1\)"),
                          (motor, dict(start="referense"), r"did you mean 'reference'"),
                          (motor, dict(dob=2), r"'dob' \(Boolean\) cannot be set to 2"),
                          (plant, dict(leg="stanse"), r"items: stance, swing; did you mean"),
                          (plant, dict(n_sub=1.5), r"'n_sub' \(Int(eger|32)\) cannot be set to "
                                                   r"1.5 \(an integer is needed\)")):
        with pytest.raises(BlockError, match=msg):
            FMUBlock(name="bad", dt=DT, path=path, **kw)


@pytest.mark.parametrize("version", VERSIONS)
def test_nan_input_is_an_error(project_fmus, version):
    fm = motor_fmu(project_fmus, version)
    fm.outputs(0.0, 0.0, 0.0)
    fm.update(0.0, 0.1, 0.0)
    with pytest.raises(FMUError) as e:
        fm.update(DT, math.nan, 0.0)
    assert e.value.function in ("fmi2SetReal", "fmi3SetFloat64")
    assert any("finite" in m for _s, _c, m in e.value.messages)
    fm.close()
    # a NaN initial condition, read in initialization mode, is refused as well
    pl = plant_fmu(project_fmus, version, start=1)
    with pytest.raises(FMUError, match="finite"):
        pl.outputs(0.0, np.zeros(2), np.zeros(2), np.array([1.0, math.nan]), np.zeros(2))
    pl.close()


# ---- whole diagrams -------------------------------------------------------------------------

FMU_BLOCKS = {  # diagram: (FMI version, motor FMU, its blocks)
    "case1_conventional": (2, "dc_motor", ["m_st_ank", "m_st_kne", "m_sw_hip", "m_sw_kne"]),
    "case1_muscle": (3, "dc_motor_wire", ["m_e4", "m_f4", "m_e2", "m_f2", "m_e5",
                         "m_st_e1", "m_st_f1", "m_st_e3", "m_st_f3",
                         "m_e1", "m_f1", "m_sw_e2", "m_sw_f2", "m_e3", "m_f3"]),
}


@pytest.mark.parametrize("force", (0.0, 50.0))
@pytest.mark.parametrize("diagram", sorted(FMU_BLOCKS))
def test_fmu_diagram_equals_the_python_diagram(project_fmus, tmp_path, diagram, force):
    from pathlib import Path
    ddir = Path(__file__).resolve().parent.parent / "diagrams"
    version, motor, motors = FMU_BLOCKS[diagram]
    # point the FMU diagram at the FMUs this session built
    paths = [f"{m}.path={project_fmus[(motor, version)]}" for m in motors]
    paths += [f"{p}.path={project_fmus[('leg_plant', version)]}" for p in ("plant_st", "plant_sw")]
    common = ["--set", f"force.F={force}", "--t-end", "0.4", "-q"]
    runs = {}
    for tag, path, extra in (("py", ddir / f"{diagram}.yaml", []),
                             ("fmu", ddir / f"{diagram}_fmu.yaml", paths)):
        out = tmp_path / tag
        argv = ["run", str(path), *common, "--out", str(out)]
        for s in extra:
            argv += ["--set", s]
        rc = cli.main(argv)
        runs[tag] = store.read_run(str(out))
        assert rc in (0, 1)
    (a, ma), (b, mb) = runs["py"], runs["fmu"]
    types = {n: p["type"] for n, p in mb["parameters"].items()}
    assert sum(t == "fmu" for t in types.values()) == len(motors) + 2
    assert ma["status"] == mb["status"] and ma.get("failed_at") == mb.get("failed_at")
    assert list(a.columns) == list(b.columns) and len(a) == len(b) > 300
    cmp = compare.compare(a, b, rtol=0.0, atol=1e-9).table
    bad = cmp[~cmp["passed"]]
    assert bad.empty, bad.to_string()


# ---- the builder's initialDependencies ------------------------------------------------------

@pytest.mark.parametrize("version", VERSIONS)
def test_initial_dependencies_are_declared_in_the_model_structure(project_fmus, version):
    md = fmpy.read_model_description(str(project_fmus[("dc_motor", version)]))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies)
            for u in md.initialUnknowns}
    assert deps == {"x": ["ratio", "ref", "start", "x0"], "v": [], "i": [], "V": [],
                    "tau_hat": []}
    assert all(o.dependencies == [] for o in md.outputs)  # no feedthrough in step mode


@pytest.mark.parametrize("deps,match", [
    (["y"], "not an input, parameter or state"), (["nope"], "not an input, parameter or state"),
    ("u", "list of distinct variable names"), (["u", "u"], "list of distinct variable names")])
def test_builder_rejects_bad_initial_dependencies(tmp_path, deps, match):
    import json
    from legcosim.runner.fmu.make import build as fmubuild
    table = {"variables": [
        {"name": "u", "causality": "input", "start": 0.0},
        {"name": "y", "causality": "output", "initialDependencies": deps}]}
    (tmp_path / "variables.json").write_text(json.dumps(table))
    with pytest.raises(fmubuild.FMUBuildError, match=match):
        fmubuild.load_table(tmp_path)


def test_builder_allows_initial_dependencies_only_on_calculated_outputs(tmp_path):
    import json
    from legcosim.runner.fmu.make import build as fmubuild
    table = {"variables": [{"name": "u", "causality": "input", "start": 0.0},
                           {"name": "y", "causality": "output", "start": 0.0,
                            "initialDependencies": ["u"]}]}
    (tmp_path / "variables.json").write_text(json.dumps(table))
    with pytest.raises(fmubuild.FMUBuildError, match="calculated output"):
        fmubuild.load_table(tmp_path)
