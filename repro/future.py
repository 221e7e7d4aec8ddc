"""The thesis' future work as experiments of ``legcosim reproduce``: the force-rejection
thresholds of case1 with the bounded QP allocation (``allocation`` config ``qp``) and with gear
friction/efficiency in the motors, beside the baseline thresholds and the thesis' numbers.

Stated values: the QP runs change only the two allocation blocks' config (stance and swing) of
case1_muscle. The friction runs give every motor of case1_conventional the efficiency of a
maxon GP 42 C planetary gearhead with three stages, 72 % (maxon's catalogue value for the
3-stage GP 42 C, the stage count of a ratio around the calibrated N_conv ~ 34), and no
Coulomb or extra viscous term (the catalogue gives none that is separable from the
efficiency); ``gear_eff`` divides the load torque by eta while the motor drives the load.
"""
from __future__ import annotations

from .experiments import Config, run_searches, threshold_row, threshold_spec

#: maxon GP 42 C, 3 stages: maximum efficiency 72 % (catalogue)
GEAR_EFF = 0.72
QP_BLOCKS = ("alloc_st", "alloc_sw")
MOTORS_CONV = ("m_st_ank", "m_st_kne", "m_sw_hip", "m_sw_kne")

#: experiment -> (model, extra overrides)
FUTURE = {
    "case1_muscle_qp": ("case1_muscle", [f"{b}.config=qp" for b in QP_BLOCKS]),
    "case1_conventional_eta72": ("case1_conventional",
                                 [f"{m}.gear_eff={GEAR_EFF!r}" for m in MOTORS_CONV]),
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


def future_text(future: dict, thresholds: dict, thesis: dict) -> list[str]:
    """Markdown lines: each future-work threshold beside its baseline and the thesis'."""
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
              "stages), no separate Coulomb or viscous gear term.", ""]
    return lines
