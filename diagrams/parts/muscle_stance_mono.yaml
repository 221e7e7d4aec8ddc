# Muscle stance leg WITHOUT the biarticular muscle (Sec. 4.3.2): only the monoarticular pairs
# e4/f4 (ankle) and e2/f2 (knee); each joint's torque goes to its own pair (allocation
# `mono_only`, the limit of Eq. 3.23 with T5 = 0). Compare with muscle_stance.yaml.
# The wire tensions and displacement references follow Eq. 3.35-3.46 and each wire is wound
# by its own RE40 under position control with a disturbance observer. Wire order: e4 f4 e2 f2.
blocks:
  alloc_st: {type: allocation, leg: stance, config: mono_only,
             T_max: [$limits.T_muscle, $limits.T_muscle, $limits.T_muscle]}
  mref_st:  {type: muscle_reference, from: [muscle, muscle_ref], leg: stance, bi: false}
  m_e4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  mx_st:    {type: mux, n: 4}
  mv_st:    {type: mux, n: 4}
  mus_st:   {type: muscle_force, from: muscle, leg: stance, bi: false}
connections:
  - tau_st.y -> alloc_st.tau
  - alloc_st.T -> mref_st.T
  - ik_st.q -> mref_st.q_ref
  - ik_st.qd -> mref_st.qd_ref
  - mref_st.x_ref[0] -> m_e4.ref
  - mref_st.x_ref[1] -> m_f4.ref
  - mref_st.x_ref[2] -> m_e2.ref
  - mref_st.x_ref[3] -> m_f2.ref
  - m_e4.x -> mx_st.u1
  - m_f4.x -> mx_st.u2
  - m_e2.x -> mx_st.u3
  - m_f2.x -> mx_st.u4
  - m_e4.v -> mv_st.u1
  - m_f4.v -> mv_st.u2
  - m_e2.v -> mv_st.u3
  - m_f2.v -> mv_st.u4
  - mx_st.y -> mus_st.x
  - mv_st.y -> mus_st.v
  - plant_st.q -> mus_st.q
  - plant_st.qd -> mus_st.qd
  - mus_st.tau -> plant_st.tau
  - mus_st.load[0] -> m_e4.load
  - mus_st.load[1] -> m_f4.load
  - mus_st.load[2] -> m_e2.load
  - mus_st.load[3] -> m_f2.load
