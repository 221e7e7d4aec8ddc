"""The calibration the parameter file states, and the model's Case1 ordering.

diagrams/params/thesis.yaml says gear.N_conv is chosen so that the conventional Case1 leg
fails at 43 N (the thesis' number); the muscle leg with Table 4.3a's equal total actuator
torque must then carry more in Case1 (the thesis' central claim, 68 > 43 N).
"""
from __future__ import annotations

import os

from legcosim.runner.study import bracket, probe

D = os.path.join(os.path.dirname(__file__), "..", "diagrams")


def test_calibrated_conventional_case1_threshold_is_43N():
    r = bracket.threshold(os.path.join(D, "case1_conventional.yaml"), "force.F", 30.0, 60.0,
                         tol=1.0, workers=2)
    assert r.lowest_failure is not None
    assert 42.0 <= r.threshold <= 44.0 <= r.lowest_failure + 1.0


def test_muscle_leg_carries_more_in_case1():
    conv = os.path.join(D, "case1_conventional.yaml")
    mus = os.path.join(D, "case1_muscle.yaml")
    assert probe.probe(conv, ["force.F=50"])["status"] == "failed"
    assert probe.probe(mus, ["force.F=50"])["status"] == "ok"
    assert probe.probe(mus, ["force.F=75"])["status"] == "failed"  # thesis: fails at 75 N
