# Muscle stance leg (Sec. 3.1-3.4): monoarticular pairs e4/f4 (ankle), e2/f2 (knee), e1/f1
# (hip), the biarticular e5 (ankle + knee, pulls only) and the hip-knee biarticular pair e3/f3.
# The joint torques minus F_parallel's are shared by #2, #4, #5 with the weighted 2-norm
# allocation (App. A.5, Eq. 3.22-3.24, negative T5 folded by Eq. 3.23); F_parallel's knee
# torque (Sec. 3.3.1, force.tau_par) and whatever #2 cannot take beyond its capacity go to #3
# with T1 = -T3, no net hip torque (Eq. 3.30, Fig. 3.8). Torques become wire tensions and
# displacement references (Eq. 3.35-3.46), and each wire is wound by its own RE40 under
# position control with a disturbance observer and 24 V / 5 A limits.
# Every muscle has the same capacity: T_muscle (limits.T_muscle, the same motor, gear and
# pulley for every wire). Wire order: e4 f4 e2 f2 e5 e1 f1 e3 f3.
blocks:
  alloc_st: {type: allocation, leg: stance, config: mono_bi, hip_pair: true,
             T_max: [$limits.T_muscle, $limits.T_muscle, $limits.T_muscle,
                     $limits.T_muscle, $limits.T_muscle]}     # [M4, M2, M5, M1, M3]
  mref_st:  {type: muscle_reference, from: [muscle, muscle_ref], leg: stance, hip: true}
  m_e4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e5:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_e3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_st_f3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  mx_st:    {type: mux, n: 9}
  mv_st:    {type: mux, n: 9}
  mus_st:   {type: muscle_force, from: muscle, leg: stance, hip: true}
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
  - mref_st.x_ref[4] -> m_e5.ref
  - mref_st.x_ref[5] -> m_st_e1.ref
  - mref_st.x_ref[6] -> m_st_f1.ref
  - mref_st.x_ref[7] -> m_st_e3.ref
  - mref_st.x_ref[8] -> m_st_f3.ref
  - m_e4.x -> mx_st.u1
  - m_f4.x -> mx_st.u2
  - m_e2.x -> mx_st.u3
  - m_f2.x -> mx_st.u4
  - m_e5.x -> mx_st.u5
  - m_st_e1.x -> mx_st.u6
  - m_st_f1.x -> mx_st.u7
  - m_st_e3.x -> mx_st.u8
  - m_st_f3.x -> mx_st.u9
  - m_e4.v -> mv_st.u1
  - m_f4.v -> mv_st.u2
  - m_e2.v -> mv_st.u3
  - m_f2.v -> mv_st.u4
  - m_e5.v -> mv_st.u5
  - m_st_e1.v -> mv_st.u6
  - m_st_f1.v -> mv_st.u7
  - m_st_e3.v -> mv_st.u8
  - m_st_f3.v -> mv_st.u9
  - mx_st.y -> mus_st.x
  - mv_st.y -> mus_st.v
  - plant_st.q -> mus_st.q
  - plant_st.qd -> mus_st.qd
  - mus_st.tau -> plant_st.tau
  - mus_st.load[0] -> m_e4.load
  - mus_st.load[1] -> m_f4.load
  - mus_st.load[2] -> m_e2.load
  - mus_st.load[3] -> m_f2.load
  - mus_st.load[4] -> m_e5.load
  - mus_st.load[5] -> m_st_e1.load
  - mus_st.load[6] -> m_st_f1.load
  - mus_st.load[7] -> m_st_e3.load
  - mus_st.load[8] -> m_st_f3.load
