# The FMUs of the Python block dc_motor (blocks/leg/motor.py), C twin in model.c. The builder
# (runner/fmugen.py) takes every parameter and port -- name, default, unit, description, range,
# choices -- from the block's Param and Port declarations; this file says only what the block
# cannot. tests/test_fmu_params.py checks the built FMUs against the block.
block: dc_motor
description: >-
  Maxon RE40 DC motor with transmission, position PD + disturbance observer, current loop and
  24 V / 5 A limits (legcosim; the FMU of the Python block dc_motor, blocks/leg/motor.py, step
  for step).
defaultExperiment: {startTime: 0.0, stopTime: 0.05, stepSize: 0.0001}
# Gear friction and efficiency (the thesis' future work) are modelled in the Python block only;
# the block's defaults switch them off, and with them the C model equals the block.
python_only: [gear_eff, tau_c, b_gear, omega_c]
# Jn, Ktn default to None (= J, Kt) in the block; an FMU start value must be a number: 0 stands
# for "use J / Kt" (model.c), so 0 is allowed although a nominal value must be > 0.
stand_ins:
  Jn: {start: 0.0, min: 0, means: J}
  Ktn: {start: 0.0, min: 0, means: Kt}
ports_with: {start: reference}
# The block's `start: motion` (a load already moving at t = 0: Case2) is Python-only: its
# extra input v_ref is not in model.c, so the variants below offer x0 and reference.
# With start = reference the initial position is the reference input (read in initialization
# mode); the other outputs start at 0.
initialDependencies: {x: [ref, x0, ratio, start], v: [], i: [], V: [], tau_hat: []}
# FMI gives a variable ONE unit, but the block's positions are m or rad (it drives a wire or a
# joint) and its ref is a voltage in mode voltage: one FMU per use, each with single units.
variants:
  dc_motor:
    description: "Joint drive (ratio = 1/N rad/rad): positions in rad, load in N m."
    units: {m|rad: rad, m/s|rad/s: rad/s, N|N m: N m, m/rad|rad/rad: rad/rad, m|rad|V: rad}
    choices: {mode: [position], start: [x0, reference]}
  dc_motor_wire:
    description: "Wire drive (ratio = r_p/N m/rad): positions in m, load in N."
    units: {m|rad: m, m/s|rad/s: m/s, N|N m: N, m/rad|rad/rad: m/rad, m|rad|V: m}
    choices: {mode: [position], start: [x0, reference]}
  dc_motor_voltage:
    description: "Open-loop joint drive (mode voltage): ref is the voltage command in V."
    units: {m|rad: rad, m/s|rad/s: rad/s, N|N m: N m, m/rad|rad/rad: rad/rad, m|rad|V: V}
    choices: {mode: [voltage], start: [x0]}
