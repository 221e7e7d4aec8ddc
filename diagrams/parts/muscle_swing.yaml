# Muscle swing leg (Sec. 3.2.4, Eq. 3.25): monoarticular pairs e1/f1 (hip) and e2/f2 (knee)
# and the biarticular pair e3/f3 (hip + knee). Wire order: e1 f1 e2 f2 e3 f3.
blocks:
  alloc_sw: {type: allocation, leg: swing, config: mono_bi,
             T_max: [$limits.T_muscle, $limits.T_muscle, $limits.T_muscle]}
  mref_sw:  {type: muscle_reference, from: [muscle, muscle_ref], leg: swing}
  m_e1:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f1:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_sw_e2:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_sw_f2:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_e3:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  m_f3:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: reference}
  mx_sw:    {type: mux, n: 6}
  mv_sw:    {type: mux, n: 6}
  mus_sw:   {type: muscle_force, from: muscle, leg: swing}
connections:
  - id_sw.tau -> alloc_sw.tau
  - alloc_sw.T -> mref_sw.T
  - ik_sw.q -> mref_sw.q_ref
  - ik_sw.qd -> mref_sw.qd_ref
  - mref_sw.x_ref[0] -> m_e1.ref
  - mref_sw.x_ref[1] -> m_f1.ref
  - mref_sw.x_ref[2] -> m_sw_e2.ref
  - mref_sw.x_ref[3] -> m_sw_f2.ref
  - mref_sw.x_ref[4] -> m_e3.ref
  - mref_sw.x_ref[5] -> m_f3.ref
  - m_e1.x -> mx_sw.u1
  - m_f1.x -> mx_sw.u2
  - m_sw_e2.x -> mx_sw.u3
  - m_sw_f2.x -> mx_sw.u4
  - m_e3.x -> mx_sw.u5
  - m_f3.x -> mx_sw.u6
  - m_e1.v -> mv_sw.u1
  - m_f1.v -> mv_sw.u2
  - m_sw_e2.v -> mv_sw.u3
  - m_sw_f2.v -> mv_sw.u4
  - m_e3.v -> mv_sw.u5
  - m_f3.v -> mv_sw.u6
  - mx_sw.y -> mus_sw.x
  - mv_sw.y -> mus_sw.v
  - plant_sw.q -> mus_sw.q
  - plant_sw.qd -> mus_sw.qd
  - mus_sw.tau -> plant_sw.tau
  - mus_sw.load[0] -> m_e1.load
  - mus_sw.load[1] -> m_f1.load
  - mus_sw.load[2] -> m_sw_e2.load
  - mus_sw.load[3] -> m_sw_f2.load
  - mus_sw.load[4] -> m_e3.load
  - mus_sw.load[5] -> m_f3.load
