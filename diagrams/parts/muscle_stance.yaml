# Muscle stance leg (Sec. 3.2.4, 3.4): monoarticular pairs e4/f4 (ankle) and e2/f2 (knee) and
# the biarticular e5 (ankle + knee, pulls only). The joint torques are shared by the
# weighted 2-norm allocation (App. A.5, Eq. 3.22-3.24), turned into wire tensions and
# displacement references (Eq. 3.35-3.46), and each wire is wound by its own RE40 under
# position control with a disturbance observer. Wire order: e4 f4 e2 f2 e5.
blocks:
  alloc_st: {type: allocation, leg: stance, config: mono_bi,
             T_max: [$limits.T_muscle, $limits.T_muscle, $limits.T_muscle]}
  mref_st:  {type: muscle_reference, from: [muscle, muscle_ref], leg: stance}
  m_e4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e5:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  mx_st:    {type: mux, n: 5}
  mv_st:    {type: mux, n: 5}
  mus_st:   {type: muscle_force, from: muscle, leg: stance}
connections:
  - tau_st.y -> alloc_st.tau
  - alloc_st.T -> mref_st.T
  - ik_st.q -> mref_st.q_ref
  - ik_st.qd -> mref_st.qd_ref
  - mref_st.x_ref[0] -> m_e4.ref
  - mref_st.x_ref[1] -> m_f4.ref
  - mref_st.x_ref[2] -> m_e2.ref
  - mref_st.x_ref[3] -> m_f2.ref
  - mref_st.x_ref[4] -> m_e5.ref
  - m_e4.x -> mx_st.u1
  - m_f4.x -> mx_st.u2
  - m_e2.x -> mx_st.u3
  - m_f2.x -> mx_st.u4
  - m_e5.x -> mx_st.u5
  - m_e4.v -> mv_st.u1
  - m_f4.v -> mv_st.u2
  - m_e2.v -> mv_st.u3
  - m_f2.v -> mv_st.u4
  - m_e5.v -> mv_st.u5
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
