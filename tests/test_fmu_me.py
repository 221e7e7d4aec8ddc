"""Model Exchange FMUs in the ``fmu`` block (runner/fmu/me.py), FMI 2.0 and 3.0.

The test FMUs are the hand-written ME-only bouncing balls ``tests/fmu_src/ball2`` / ``ball3``
(``tests/fmu_src/common/ball.h``): a state event at every bounce, a time event (the kick at
t_kick = 1.5 s) and an input acceleration. The references: ``fmpy.simulate_fmu(...,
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
    for col in ("h", "v", "bounces", "t_bounce"):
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
        events = [e for e in blk.events if e[1] != "initialization"]
    finally:
        blk.close()
    exact = analytic_events()
    assert [k for _t, k in events] == [k for _t, k in exact]
    worst = max(abs(t - te) for (t, _), (te, _) in zip(events, exact))
    assert worst <= tol, worst
    assert [t for t, k in events if k == "time"] == [T_KICK]
    theirs = fmpy_events(me_fmus[version])
    assert len(theirs) == len(events)
    assert np.max(np.abs(np.array([t for t, _ in events]) - theirs)) <= 1e-7


@pytest.mark.parametrize("version", [2, 3])
def test_both_engines_give_bit_identical_traces(me_fmus, tmp_path, version):
    d = diagram(tmp_path, me_fmus[version], 0.25, ", solver: rk4, max_step: 2.5 ms")
    a = legcosim.run(d, engine="python").traces
    b = legcosim.run(d, engine="compiled").traces
    c = legcosim.run(d, engine="python").traces
    assert a.equals(b) and a.equals(c)


def test_rk4_sub_steps_converge_to_the_cvode_solution(me_fmus, tmp_path):
    """With a = -g the ball would float; with a sinusoid-free constant input the sub-steps do
    not change a parabola: RK4 with 4 sub-steps equals RK4 with 1 to rounding, and both
    equal CVode at 1e-10 to 1e-7."""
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
    from legcosim.runner import api

    _loaded, res = api.run(diagram(tmp_path, me_fmus[3]), engine="compiled")
    assert "Model Exchange" in res.info["interpreted"]["ball"]
