# Muscle stance leg WITHOUT the biarticular muscle e5 (Sec. 4.3.2): the monoarticular pairs
# e4/f4 (ankle), e2/f2 (knee), e1/f1 (hip) and the hip-knee biarticular pair e3/f3, as in
# muscle_stance.yaml, minus e5: the joint torques go to their monoarticular pairs (allocation
# `mono_only`, the limit of Eq. 3.23 with T5 = 0), F_parallel's knee torque and the knee
# overflow beyond e2/f2 to #3 with T1 = -T3 (Eq. 3.30, Fig. 3.8). Compare with
# muscle_stance.yaml: the two differ only by e5.
# Each wire is wound by its own RE40 under position control with a disturbance observer and
# 24 V / 5 A limits. Wire order: e4 f4 e2 f2 e1 f1 e3 f3.
blocks:
  alloc_st: {type: allocation, leg: stance, config: mono_only, hip_pair: true,
             T_max: [$limits.T_muscle, $limits.T_muscle, $limits.T_muscle,
                     $limits.T_muscle, $limits.T_muscle]}     # [M4, M2, M5, M1, M3]
  mref_st:  {type: muscle_reference, from: [muscle, muscle_ref], leg: stance, hip: true, bi: false}
  m_e4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  mx_st:    {type: mux, n: 8}
  mv_st:    {type: mux, n: 8}
  mus_st:   {type: muscle_force, from: muscle, leg: stance, hip: true, bi: false}
connections:
  - tau_st.y -> alloc_st.tau
  - force.tau_par -> alloc_st.tau_par
  - alloc_st.T -> mref_st.T
  - ik_st.q -> mref_st.q_ref
  - ik_st.qd -> mref_st.qd_ref
  - mref_st.x_ref[0] -> m_e4.ref
  - mref_st.x_ref[1] -> m_f4.ref
  - mref_st.x_ref[2] -> m_e2.ref
  - mref_st.x_ref[3] -> m_f2.ref
  - mref_st.x_ref[4] -> m_st_e1.ref
  - mref_st.x_ref[5] -> m_st_f1.ref
  - mref_st.x_ref[6] -> m_st_e3.ref
  - mref_st.x_ref[7] -> m_st_f3.ref
  - m_e4.x -> mx_st.u1
  - m_f4.x -> mx_st.u2
  - m_e2.x -> mx_st.u3
  - m_f2.x -> mx_st.u4
  - m_st_e1.x -> mx_st.u5
  - m_st_f1.x -> mx_st.u6
  - m_st_e3.x -> mx_st.u7
  - m_st_f3.x -> mx_st.u8
  - m_e4.v -> mv_st.u1
  - m_f4.v -> mv_st.u2
  - m_e2.v -> mv_st.u3
  - m_f2.v -> mv_st.u4
  - m_st_e1.v -> mv_st.u5
  - m_st_f1.v -> mv_st.u6
  - m_st_e3.v -> mv_st.u7
  - m_st_f3.v -> mv_st.u8
  - mx_st.y -> mus_st.x
  - mv_st.y -> mus_st.v
  - plant_st.q -> mus_st.q
  - plant_st.qd -> mus_st.qd
  - mus_st.tau -> plant_st.tau
  - mus_st.load[0] -> m_e4.load
  - mus_st.load[1] -> m_f4.load
  - mus_st.load[2] -> m_e2.load
  - mus_st.load[3] -> m_f2.load
  - mus_st.load[4] -> m_st_e1.load
  - mus_st.load[5] -> m_st_f1.load
  - mus_st.load[6] -> m_st_e3.load
  - mus_st.load[7] -> m_st_f3.load
