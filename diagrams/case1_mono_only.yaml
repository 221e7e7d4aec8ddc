# Case1, muscle actuation WITHOUT the biarticular muscle e5 in the stance leg (Sec. 4.3.2):
# the same leg as case1_muscle.yaml with monoarticular muscles only, to show what the
# biarticular muscle does for self-stability (Fig. 4.12-4.14: 80 and 90 N).
include: [parts/legs.yaml, parts/muscle_stance_mono.yaml, parts/muscle_swing.yaml]
params:
  case: 1
