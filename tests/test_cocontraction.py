"""Co-contraction (blocks/leg/cocontraction.py, diagrams/case1_muscle_cocontraction.yaml).

Facts checked: the joint stiffness stated in the docstring, by finite differences on the
muscle_force block (2 K r^2 per pair while both wires are taut, K r^2 once one is slack, and
the taut band widened by c/(K r) per side); the added tension leaves the joint torques of the
reference unchanged; with c = 0 the co-contraction diagram is case1_muscle exactly; under the
force step a positive c keeps more stance wires taut.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from legcosim.blocks.leg.cocontraction import CoContractedReference, paired_wires
from legcosim.blocks.leg.muscle import MuscleForce, MuscleReference
from legcosim.runner.api import library as api

ROOT = Path(__file__).resolve().parents[1]
K, R = 2.0e5, 0.03


def _knee_torque(dq, e, f):
    """Knee torque of the swing leg's monoarticular knee pair e2/f2 alone (other wires slack)
    with the motors holding the positions that give tensions e, f at q = 0."""
    mf = MuscleForce("mf", leg="swing", bi=False, K=K, B=0.0, r_j=R)
    mf.in_widths, mf.out_widths = [4, 4, 2, 2], [4, 2, 4]
    mf.setup()
    # wires e1 f1 e2 f2: e1/f1 slack (x = -1 m), e2 stretched e/K, f2 stretched f/K
    x = np.array([-1.0, -1.0, e / K, f / K])
    _f, tau, _l = mf.outputs(0.0, x, np.zeros(4), np.array([0.0, dq]), np.zeros(2))
    return tau[1]


@pytest.mark.parametrize("e, f", [(50.0, 5.0), (20.0, 20.0)])
def test_pair_stiffness_is_2Kr2_while_taut_and_Kr2_beyond(e, f):
    h = 1e-7
    k_taut = -(_knee_torque(h, e, f) - _knee_torque(-h, e, f)) / (2 * h)
    assert abs(k_taut - 2 * K * R * R) <= 1e-6 * K * R * R
    # beyond the band [-f, e]/(K r) one wire is slack
    dq = 1.5 * e / (K * R)
    k_one = -(_knee_torque(dq + h, e, f) - _knee_torque(dq - h, e, f)) / (2 * h)
    assert abs(k_one - K * R * R) <= 1e-6 * K * R * R
    c = 30.0  # co-contraction widens the doubly stiff band by c/(K r) on each side
    dq2 = (e + 0.5 * c) / (K * R)
    k_cc = -(_knee_torque(dq2 + h, e + c, f + c) - _knee_torque(dq2 - h, e + c, f + c)) / (2 * h)
    assert abs(k_cc - 2 * K * R * R) <= 1e-6 * K * R * R
    k_no = -(_knee_torque(dq2 + h, e, f) - _knee_torque(dq2 - h, e, f)) / (2 * h)
    assert abs(k_no - K * R * R) <= 1e-6 * K * R * R


def test_added_tension_keeps_the_torques():
    kw = dict(leg="stance", hip=True, K=K, r_j=R)
    a = MuscleReference("a", dt=1e-4, **kw)
    b = CoContractedReference("b", dt=1e-4, **kw)
    for blk in (a, b):
        blk.setup()
    T = np.array([3.0, -2.0, 1.0, 0.5, -0.5])
    q = np.array([1.4, 0.2])
    fa = a.outputs(0.0, T, q, np.zeros(2))[2]
    fb = b.outputs(0.0, T, q, np.zeros(2), 40.0)[2]
    mask = paired_wires(b.names)
    assert list(b.names[i] for i in range(len(mask)) if not mask[i]) == ["e5"]
    assert np.allclose(fb - fa, 40.0 * mask)
    A = R * b.S
    assert np.allclose(A.T @ fa, A.T @ fb)  # the joint torques of the tensions are equal
    # tensions() runs the kernel's own tension functions: c as the extra input, 0 without it
    assert np.array_equal(b.tensions(T, 40.0), fb)
    assert np.array_equal(b.tensions(T, -3.0), fa) and np.array_equal(b.tensions(T), fa)
    assert np.array_equal(a.tensions(T), fa)


def test_zero_cocontraction_is_case1_muscle():
    over = ["force.F=40", "force.t_on=0.02"]
    _, a = api.run(str(ROOT / "diagrams" / "case1_muscle.yaml"), overrides=over, t_end=0.05)
    _, b = api.run(str(ROOT / "diagrams" / "case1_muscle_cocontraction.yaml"),
                   overrides=over + ["cocontraction.c=0"], t_end=0.05)
    cols = list(a.traces.columns)
    assert np.max(np.abs(a.traces[cols].to_numpy() - b.traces[cols].to_numpy())) == 0.0


def test_cocontraction_keeps_stance_wires_taut_under_the_force_step():
    path = str(ROOT / "diagrams" / "case1_muscle_cocontraction.yaml")
    slack = {}
    for c in (0.0, 30.0):
        _, r = api.run(path, overrides=["force.F=70", f"cocontraction.c={c}"], t_end=0.5)
        assert r.status == "ok"
        tr = r.traces
        f = tr[[k for k in tr.columns if k.startswith("mus_st.f[")]].to_numpy()
        slack[c] = int(np.sum(f[tr["time"].to_numpy() >= 0.3].min(axis=0) <= 0.0))
    assert slack[30.0] < slack[0.0]
