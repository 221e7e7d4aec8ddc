# Case1, muscle actuation, with co-contraction of the stance leg's antagonistic wires (the
# thesis' future work, stiffness control): `muscle_reference_cc` is the stance leg's
# muscle_reference (same parameters as parts/muscle_stance.yaml) plus an input c that adds the
# same tension to both wires of every pair (e4/f4, e2/f2, e1/f1, e3/f3; not the unilateral e5),
# so the joint torques are unchanged. blocks/leg/cocontraction.py derives the joint stiffness:
# 2 K r_j^2 per pair while both wires are taut, over a band widened by 2 r_j c in torque.
#   legcosim run diagrams/case1_muscle_cocontraction.yaml --set force.F=70 --set cocontraction.c=30
# With c = 0 the traces are case1_muscle's (tests/test_cocontraction.py).
include: [case1_muscle.yaml]
params:
  cocontraction:
    c: 30.0          # [N] per wire: 6x the pretension f_pre (5 N) and 1/5 of the ~150 N an RE40
                     # at 5 A pulls on a wire, so the pairs keep most of their capacity for the
                     # joint torques; enough to keep the knee and hip pairs taut under 70 N
blocks:
  mref_st: {type: muscle_reference_cc, from: [muscle, muscle_ref], leg: stance, hip: true}
  cc:      {type: constant, value: $cocontraction.c}
connections:
  - cc.y -> mref_st.c
