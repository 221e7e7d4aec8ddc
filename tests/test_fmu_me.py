"""Model Exchange FMUs in the ``fmu`` block (runner/fmu/me.py), FMI 2.0 and 3.0.

The test FMUs are the hand-written ME-only bouncing balls ``tests/fmu_src/ball2`` / ``ball3``
(``tests/fmu_src/common/ball.h``): a state event at every bounce, a time event (the kick at
t_kick = 1.5 s), a step event (completedIntegratorStep asks for event mode once, after
t_step = 1.995 s) and an input acceleration. The references: ``fmpy.simulate_fmu(...,
fmi_type="ModelExchange")`` (CVode at a tight tolerance) at the master's output points, and
the bounce times in closed form (between events the motion is a parabola).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import legcosim
from legcosim.blocks.base import BlockError
from legcosim.runner.fmu import FMUBlock

DT = 0.01
T_END = 3.0
# the FMUs' defaults
G, E, V_MIN, H0, V0, T_KICK, DV_KICK = -9.81, 0.7, 0.1, 1.0, 0.0, 1.5, 3.0


def analytic_events(a=0.0, t_end=T_END):
    """``[(t, kind)]`` of the ball in closed form (g + a constant between events)."""
    g = G + a
    t, h, v, kicked, resting, out = 0.0, H0, V0, False, False, []
    while t < t_end:
        if resting:
            if kicked:
                break
            t, h, v, kicked, resting = T_KICK, 0.0, DV_KICK, True, False
            out.append((t, "time"))
            continue
        s = (v + math.sqrt(v * v - 2.0 * g * h)) / -g  # the next landing, h + v s + g s^2/2 = 0
        if not kicked and t + s > T_KICK:
            d = T_KICK - t
            h, v, t, kicked = h + v * d + 0.5 * g * d * d, v + g * d + DV_KICK, T_KICK, True
            out.append((t, "time"))
            continue
        t, h, v = t + s, 0.0, -E * (v + g * s)
        out.append((t, "state"))
        if v < V_MIN:
            v, resting = 0.0, True
    return [e for e in out if e[0] <= t_end]


def diagram(tmp_path, fmu, a=0.0, extra="", name="ball.yaml"):
    p = tmp_path / name
    p.write_text(f"""
simulation: {{t_end: {T_END}, step: {DT}}}
blocks:
  acc: {{type: constant, value: {a}}}
  ball: {{type: fmu, path: "{fmu}"{extra}}}
connections:
  - acc.y -> ball.a
""")
    return str(p)


def fmpy_reference(fmu, a=0.0):
    import fmpy
    return fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=T_END,
                             output_interval=DT, relative_tolerance=1e-10,
                             start_values={"a": a}, record_events=False)


def fmpy_events(fmu, a=0.0):
    """The event times fmpy's ME loop finds (the rows it records twice, before and after)."""
    import fmpy
    r = fmpy.simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=T_END,
                          output_interval=DT, relative_tolerance=1e-10,
                          start_values={"a": a}, record_events=True)
    t = r["time"]
    return t[1:][np.diff(t) == 0]


SOLVERS = [("cvode", ", solver: cvode, rtol: 1.0e-10"), ("rk4", ", solver: rk4")]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("solver,extra", SOLVERS)
def test_an_me_only_fmu_equals_fmpy_model_exchange(me_fmus, tmp_path, version, solver, extra):
    fmu = me_fmus[version]
    a = 0.5  # an input, held by the master, added to g
    run = legcosim.run(diagram(tmp_path, fmu, a, extra))
    assert run.ok
    tr = run.traces
    ref = fmpy_reference(fmu, a)
    assert np.allclose(tr.index.to_numpy() if "time" not in tr else tr["time"], ref["time"],
                       rtol=0, atol=1e-12)
    for col in ("h", "v", "bounces", "t_bounce", "t_step_event"):
        ours, theirs = tr[f"ball.{col}"].to_numpy(), ref[col]
        # rtol 1e-6 at the output points; where a value passes through zero (v at an apex)
        # 1e-6 of the signal's peak: a difference of 1e-9 s in a bounce time is 1e-8 m/s in v
        peak = np.max(np.abs(theirs))
        np.testing.assert_allclose(ours, theirs, rtol=1e-6, atol=1e-6 * peak, err_msg=col)
    # the ball bounced (state events), was kicked (the time event) and came to rest
    bounces = tr["ball.bounces"].to_numpy()
    assert bounces[-1] == len([e for e in analytic_events(a) if e[1] == "state"]) >= 8
    assert tr["ball.v"].iloc[-1] == 0.0


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("solver,extra,tol", [("cvode", {"rtol": 1e-10}, 1e-7),
                                              ("rk4", {}, 1e-10)])
def test_events_at_the_closed_form_times_and_at_fmpys(me_fmus, version, solver, extra, tol):
    """Every event where the closed form puts it (to the solver's accuracy: RK4 integrates
    a parabola exactly, so its bounces are located to ``event_tol``), the time event at
    t_kick exactly, and the same events fmpy's ME loop finds."""
    blk = FMUBlock("ball", dt=DT, path=str(me_fmus[version]), solver=solver, **extra)
    blk.setup()
    try:
        n = round(T_END / DT)
        for k in range(n):
            blk.outputs(k * DT, 0.0)
            blk.update(k * DT, 0.0)
        every = [e for e in blk.events if e[1] != "initialization"]
    finally:
        blk.close()
    events = [e for e in every if e[1] != "step"]
    exact = analytic_events()
    assert [k for _t, k in events] == [k for _t, k in exact]
    worst = max(abs(t - te) for (t, _), (te, _) in zip(events, exact))
    assert worst <= tol, worst
    assert [t for t, k in events if k == "time"] == [T_KICK]
    # the step event: at the first completedIntegratorStep at or after t_step = 1.995 s, the
    # end of the step to 2.0 s
    assert [t for t, k in every if k == "step"] == [pytest.approx(2.0, abs=1e-12)]
    theirs = fmpy_events(me_fmus[version])  # (fmpy records its step events too)
    assert len(theirs) == len(every)
    assert np.max(np.abs(np.array([t for t, _ in every]) - theirs)) <= 1e-7


@pytest.mark.parametrize("version", [2, 3])
def test_both_engines_give_bit_identical_traces(me_fmus, tmp_path, version):
    d = diagram(tmp_path, me_fmus[version], 0.25, ", solver: rk4, max_step: 2.5 ms")
    a = legcosim.run(d, engine="python").traces
    b = legcosim.run(d, engine="compiled").traces
    c = legcosim.run(d, engine="python").traces
    assert a.equals(b) and a.equals(c)


def test_rk4_sub_steps_converge_to_the_cvode_solution(me_fmus, tmp_path):
    """Between bounces the height is a parabola, which RK4 integrates exactly: 4 sub-steps
    per step equal 1 to rounding (the bounces are located to event_tol either way), and both
    equal CVode at rtol 1e-10 to 1e-7."""
    d1 = diagram(tmp_path, me_fmus[2], 0.0, ", solver: rk4", "one.yaml")
    d4 = diagram(tmp_path, me_fmus[2], 0.0, ", solver: rk4, max_step: 2.5 ms", "four.yaml")
    dc = diagram(tmp_path, me_fmus[2], 0.0, ", rtol: 1.0e-10", "cv.yaml")
    h1, h4, hc = (legcosim.run(d).traces["ball.h"].to_numpy() for d in (d1, d4, dc))
    assert np.max(np.abs(h1 - h4)) <= 1e-9
    assert np.max(np.abs(h1 - hc)) <= 1e-7


def test_wrong_interface_and_solver_options_are_one_line_errors(me_fmus, project_fmus):
    ball = str(me_fmus[2])
    with pytest.raises(BlockError, match="does not support co-simulation") as e:
        FMUBlock("b", dt=DT, path=ball, fmi_type="CoSimulation")
    assert "\n" not in str(e.value)
    with pytest.raises(BlockError, match="fmi_type must be ModelExchange or CoSimulation"):
        FMUBlock("b", dt=DT, path=ball, fmi_type="ME")
    with pytest.raises(BlockError, match="solver must be one of cvode, rk4"):
        FMUBlock("b", dt=DT, path=ball, solver="euler")
    cs = str(project_fmus[("dc_motor", 2)])
    with pytest.raises(BlockError, match="'solver' sets the solver of a Model Exchange FMU"):
        FMUBlock("m", dt=DT, path=cs, solver="rk4")
    with pytest.raises(BlockError, match="does not support model exchange"):
        FMUBlock("m", dt=DT, path=cs, fmi_type="model_exchange")


def test_the_compiled_engine_names_the_me_block_as_interpreted(me_fmus, tmp_path):
    from legcosim.runner.api import library as api

    _loaded, res = api.run(diagram(tmp_path, me_fmus[3]), engine="compiled")
    assert "Model Exchange" in res.info["interpreted"]["ball"]


# ---- the leg plant as Model Exchange (fmus/leg_plant: states q, qd; fmus/common/exchange.c) ----

def test_the_leg_plant_fmu_offers_model_exchange_and_equals_fmpy_on_it(project_fmus):
    """Both interfaces in one FMU (co-simulation stays the default); the plant integrated by
    the block equals fmpy's ME simulation of it (CVode at 1e-10 both), the free-falling leg
    from its default start."""
    import fmpy

    for version in (2, 3):
        path = str(project_fmus[("leg_plant", version)])
        md = fmpy.read_model_description(path)
        assert md.coSimulation is not None and md.modelExchange is not None
        assert md.numberOfContinuousStates == 4
        assert type(FMUBlock("p", dt=1e-3, path=path)).__name__ == "FMUBlock"
        blk = FMUBlock("p", dt=1e-3, path=path, fmi_type="ModelExchange", rtol=1e-10)
        names = [p.name for p in blk.in_ports]
        zero = [0.0 if p.width == 1 else np.zeros(p.width) for p in blk.in_ports]
        blk.setup()
        rows = []
        try:
            for k in range(500):
                rows.append(np.concatenate([np.atleast_1d(y) for y in
                                            blk.outputs(k * 1e-3, *zero)]))
                blk.update(k * 1e-3, *zero)
        finally:
            blk.close()
        ours = np.array(rows)
        out = [p.name for p in blk.out_ports]
        assert out[:2] == ["q", "qd"] and "q_init" in names
        ref = fmpy.simulate_fmu(path, fmi_type="ModelExchange", stop_time=0.499,
                                output_interval=1e-3, relative_tolerance=1e-10,
                                output=["q[1]", "q[2]", "qd[1]", "qd[2]"])
        theirs = np.column_stack([ref[c] for c in ("q[1]", "q[2]", "qd[1]", "qd[2]")])
        assert len(theirs) == 500
        peak = np.max(np.abs(theirs), axis=0)
        assert np.all(np.max(np.abs(ours[:, :4] - theirs), axis=0) <= 1e-6 * peak)
        assert np.max(np.abs(ours[-1, 2:4])) > 1.0  # it fell: the comparison is not of zeros


@pytest.mark.parametrize("version,solver,tol", [(3, "rk4", 1e-12), (3, "cvode", 1e-6),
                                                (2, "rk4", 1e-12)])
def test_case1_muscle_fmu_with_the_plants_as_model_exchange_equals_the_cs_plants(
        project_fmus, version, solver, tol):
    """``case1_muscle_fmu`` (F = 50 N, 0.4 s) with both leg plants integrated by the master's
    solver instead of their own RK4: the hip trajectory equals the co-simulation plants' to
    ``tol`` m (rk4 with the step as its sub-step is the CS plant's own RK4 in Python, to
    rounding; CVode at rtol 1e-10)."""
    from pathlib import Path

    d = str(Path(__file__).resolve().parent.parent / "diagrams" / "case1_muscle_fmu.yaml")
    motor = project_fmus[("dc_motor_wire", 3)]
    base = {"force.F": 50.0}
    for name in ("m_e4", "m_f4", "m_e2", "m_f2", "m_e5", "m_st_e1", "m_st_f1", "m_st_e3",
                 "m_st_f3", "m_e1", "m_f1", "m_sw_e2", "m_sw_f2", "m_e3", "m_f3"):
        base[f"{name}.path"] = str(motor)
    for p in ("plant_st", "plant_sw"):
        base[f"{p}.path"] = str(project_fmus[("leg_plant", version)])
    me = dict(base)
    for p in ("plant_st", "plant_sw"):
        me.update({f"{p}.fmi_type": "ModelExchange", f"{p}.solver": solver})
        if solver == "cvode":
            me[f"{p}.rtol"] = 1e-10
    cs_run = legcosim.run(d, set=base, t_end=0.4)
    me_run = legcosim.run(d, set=me, t_end=0.4)
    assert cs_run.status == me_run.status == "ok"
    assert me_run.meta["solvers"]["plant_st"]["solver"] == solver
    a, b = cs_run.traces, me_run.traces
    assert len(a) == len(b) > 300
    for col in ("hip.x", "hip.z"):
        err = np.max(np.abs(a[col].to_numpy() - b[col].to_numpy()))
        assert err <= tol, (col, err)
    assert np.ptp(a["hip.x"].to_numpy()) > 0.01  # the hip moved


def test_a_solver_or_fmu_failure_fails_the_run_in_one_line_keeping_its_traces(me_fmus,
                                                                              tmp_path,
                                                                              project_fmus):
    # CVode gives up at once (a = 1e308); RK4 overflows to inf in the first step
    for solver, at, what in (("cvode", 0.0, "CVode failed integrating from t=0.0 to 0.01"),
                             ("rk4", DT, "non-finite output v=inf at t=0.01")):
        run = legcosim.run(diagram(tmp_path, me_fmus[2], 1e308, f", solver: {solver}"))
        assert run.status == "failed" and run.meta["failed_block"] == "ball"
        assert run.failed_at == pytest.approx(at) and what in run.reason
        assert "\n" not in run.reason and len(run.traces) == 1  # the sample at t = 0 kept
    # the FMU's own Error inside CVode's right-hand side (the leg plant's derivatives)
    from legcosim.runner.fmu import FMUError

    blk = FMUBlock("p", dt=1e-3, path=str(project_fmus[("leg_plant", 3)]),
                   fmi_type="ModelExchange")
    u = [np.full(p.width, 1e308) if p.name == "tau" else
         (0.0 if p.width == 1 else np.zeros(p.width)) for p in blk.in_ports]
    blk.setup()
    try:
        blk.outputs(0.0, *u)
        with pytest.raises(FMUError, match="fmi3GetContinuousStateDerivatives returned Error "
                           "integrating from t=0.0 to 0.001; FMU log: .*derivatives became "
                           "non-finite"):
            blk.update(0.0, *u)
    finally:
        blk.close()
