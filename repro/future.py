"""The thesis' future work as experiments of ``legcosim reproduce``: the force-rejection
thresholds of case1 with the bounded QP allocation (``allocation`` config ``qp``) and with gear
friction/efficiency in the motors, beside the baseline thresholds and the thesis' numbers.

Stated values: the QP runs change only the two allocation blocks' config (stance and swing) of
case1_muscle. The friction runs give every motor of case1_conventional the efficiency of a
maxon GP 42 C planetary gearhead with three stages, 72 % (maxon's catalogue value for the
3-stage GP 42 C, the stage count of a ratio around the calibrated N_conv ~ 34), and no
Coulomb or extra viscous term (the catalogue gives none that is separable from the
efficiency). ``gear_eff`` applies the loss against the power flow: the motor supplies the
load torque divided by eta while it drives the load, and feels eta times it while the load
drives the motor (one value both ways, as the catalogue gives one; a back-driving
efficiency below the forward one would only add to the effect explained next).

The lossy gear carries MORE hip force than the ideal one, and that is physics, not a sign
error: from mid-step on the Case1 stance leg falls forward over the ankle and the
ankle motor brakes it, so the joint back-drives the motor and the gear's friction takes
(1 - eta) of the joint torque off the motor (tests/test_gear_power_flow.py pins the power
flow and the currents). The control experiment ``case1_conventional_ankle_imax_eta`` (ideal
gears, only the ankle motor's current limit raised to i_max/eta) isolates that mechanism.
"""
from __future__ import annotations

from .experiments import Config, run_searches, threshold_row, threshold_spec

#: maxon GP 42 C, 3 stages: maximum efficiency 72 % (catalogue)
GEAR_EFF = 0.72
QP_BLOCKS = ("alloc_st", "alloc_sw")
MOTORS_CONV = ("m_st_ank", "m_st_kne", "m_sw_hip", "m_sw_kne")
CONTROL = "case1_conventional_ankle_imax_eta"

#: experiment -> (model, extra overrides)
FUTURE = {
    "case1_muscle_qp": ("case1_muscle", [f"{b}.config=qp" for b in QP_BLOCKS]),
    "case1_conventional_eta72": ("case1_conventional",
                                 [f"{m}.gear_eff={GEAR_EFF!r}" for m in MOTORS_CONV]),
    # the control of the one above: ideal gears, the braking ankle's motor 1/eta stronger
    CONTROL: ("case1_conventional", [f"m_st_ank.i_max== motor.i_max / {GEAR_EFF!r}"]),
}


def future_specs(cfg: Config, thresholds: dict | None = None) -> dict:
    """The force.F search of each FUTURE experiment (bracket as for the baselines), started
    around its baseline's threshold when known (a guess: it only saves runs)."""
    return {name: threshold_spec(cfg, model, extra,
                                 guess=(thresholds or {}).get(model, {}).get("threshold"))
            for name, (model, extra) in FUTURE.items()}


def future_rows(specs: dict, res: dict) -> dict:
    out = {}
    for name, (model, extra) in FUTURE.items():
        if name in specs:
            out[name] = dict(threshold_row(res[name], specs[name]), model=model,
                             overrides=extra)
    return out


def future_thresholds(cfg: Config, workers: int, ex=None,
                      thresholds: dict | None = None) -> dict:
    """Threshold (force.F) of each FUTURE experiment: :func:`future_specs`, run."""
    specs = future_specs(cfg, thresholds)
    return future_rows(specs, run_searches(specs, workers, ex))


def future_text(future: dict, thresholds: dict, thesis: dict,
                limits: dict | None = None) -> list[str]:
    """Markdown lines: each future-work threshold beside its baseline and the thesis', and
    why the lossy gear carries more (``limits``: ``read_limits()``, for the torques)."""
    if not future:
        return []
    lines = ["## Future work: QP allocation and gear efficiency", "",
             "| experiment | threshold [N] | baseline (same diagram) [N] | thesis [N] |",
             "| --- | --- | --- | --- |"]

    def fmt(d):
        v = (d or {}).get("threshold")
        return "n/a" if v is None else f"{v:.1f}"

    for name, d in future.items():
        model = d["model"]
        lines.append(f"| {name} | {fmt(d)} | {fmt(thresholds.get(model))} | "
                     f"{thesis.get(model, 'n/a')} |")
    lines += ["", f"QP: `allocation` config `qp` in both legs (bounded QP, "
              "blocks/leg/qp.py) instead of the 2-norm allocation followed by clipping. "
              f"Efficiency: every motor with gear_eff = {GEAR_EFF} (maxon GP 42 C, 3 "
              "stages), no separate Coulomb or viscous gear term. "
              f"{CONTROL}: ideal gears, only the ankle motor's current limit raised to "
              f"i_max/eta.", ""]
    lines += gear_text(future, thresholds, limits)
    return lines


def gear_text(future: dict, thresholds: dict, limits: dict | None = None) -> list[str]:
    """Why the lossy gear carries more than the ideal one, with this report's numbers."""
    lossy, ctrl = future.get("case1_conventional_eta72"), future.get(CONTROL)
    if not lossy or not ctrl:
        return []
    eta = GEAR_EFF
    s = ("Why the lossy gear carries more: from mid-step on, the stance leg falls forward "
         "over the ankle and the ankle motor brakes it, so the joint back-drives the motor "
         "(power flows from the load into it; tests/test_gear_power_flow.py). A gear loses "
         "power in the direction it flows, so while braking the motor feels only eta of the "
         "joint torque")
    if limits:
        tau = limits["tau_conv"]
        s += (f": at i_max = {limits['i_max']:g} A the ankle holds tau_conv/eta = "
              f"{tau / eta:.2f} N m instead of tau_conv = {tau:.2f} N m")
    s += "."
    a, b = (lossy.get("threshold"), lossy.get("lowest_failure")), \
        (ctrl.get("threshold"), ctrl.get("lowest_failure"))
    if None not in a + b:
        same = a[0] < b[1] and b[0] < a[1]
        s += (f" With ideal gears and the ankle motor {1 / eta:.2f}x stronger the leg fails "
              f"between {b[0]:.1f} and {b[1]:.1f} N, with the lossy gears between {a[0]:.1f} "
              f"and {a[1]:.1f} N" + (": the same, so the braking ankle accounts for the "
                                      "whole gain." if same else "."))
    base = (thresholds.get("case1_conventional") or {}).get("threshold")
    if base and a[0] is not None and a[0] > base / eta:
        s += (f" The gain exceeds the baseline's {base:.1f} N / eta = {base / eta:.1f} N "
              "because the leg's own weight takes a share of the ankle torque that does not "
              "grow with the hip force: all of the extra holding torque, (1/eta - 1) tau_conv"
              + (f" = {(1 / eta - 1) * limits['tau_conv']:.2f} N m" if limits else "")
              + ", is available to the force.")
    return [s, ""]
