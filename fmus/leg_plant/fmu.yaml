# The FMU of the Python block leg_plant (blocks/leg/plant.py), C twin in model.c. The builder
# (runner/fmugen.py) takes every parameter and port -- name, default, unit, description, range,
# choices -- from the block's Param and Port declarations; this file says only what the block
# cannot. tests/test_fmu_params.py checks the built FMUs against the block.
block: leg_plant
description: >-
  Rigid two-link leg D(q) qdd + C(q, qd) qd + g(q) = tau + J^T F - damping qd, classic RK4
  (legcosim; the FMU of the Python block leg_plant, blocks/leg/plant.py, operation for
  operation).
defaultExperiment: {startTime: 0.0, stopTime: 0.5, stepSize: 0.0001}
# A Param default of None has no FMU start value; the numbers that stand for it:
stand_ins:
  # the block picks the Case1 start pose of its leg; an FMU start value cannot depend on `leg`:
  # the pose of the STANCE leg at t = 0, [95, 10] deg (a swing leg with start = params must set
  # q0, [85, -10] deg)
  q0: {start: [1.658062789394614, 0.1745329251994313], means: the Case1 stance pose}
  qd0: {start: [0.0, 0.0], means: at rest}
  # -1 stands for "half the link length" (model.c); a COM distance is otherwise >= 0
  lc1: {start: -1.0, means: l1/2}
  lc2: {start: -1.0, means: l2/2}
# The FMU always has the q_init/qd_init inputs (read in initialization mode only, when
# start = reference).
ports_with: {start: reference}
initialDependencies:
  q[1]: ["q_init[1]", "q0[1]", start]
  q[2]: ["q_init[2]", "q0[2]", start]
  qd[1]: ["qd_init[1]", "qd0[1]", start]
  qd[2]: ["qd_init[2]", "qd0[2]", start]
# Model Exchange as well: these outputs are the continuous states (model.c, MODEL_EXCHANGE),
# integrated by the importer's solver (the fmu block: fmi_type: ModelExchange)
states: ["q[1]", "q[2]", "qd[1]", "qd[2]"]
