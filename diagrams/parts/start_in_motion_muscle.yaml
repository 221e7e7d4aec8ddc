# Case2 starts in motion (Sec. 4.2: constant horizontal speed, so the step begins with the hip
# already moving and the plants start with the reference joint rates). Every wire motor starts
# with it: on its wire reference, at the reference's rate mref.v_ref, with the current that
# holds the first wire tension (dc_motor `start: motion`; v_ref is read at t = 0 only).
# Without this the motors start at rest under moving wires and sit at their 5 A limit for
# ~5 ms. Included after the muscle actuation parts: these blocks replace theirs.
blocks:
  m_e4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_f4:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_e2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_f2:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_e5:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_st_e1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_st_f1:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_st_e3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_st_f3:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_e1:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_f1:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_sw_e2:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_sw_f2:  {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_e3:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
  m_f3:     {type: dc_motor, from: motor, ratio: $ratio.muscle, start: motion}
connections:
  - mref_st.v_ref[0] -> m_e4.v_ref
  - mref_st.v_ref[1] -> m_f4.v_ref
  - mref_st.v_ref[2] -> m_e2.v_ref
  - mref_st.v_ref[3] -> m_f2.v_ref
  - mref_st.v_ref[4] -> m_e5.v_ref
  - mref_st.v_ref[5] -> m_st_e1.v_ref
  - mref_st.v_ref[6] -> m_st_f1.v_ref
  - mref_st.v_ref[7] -> m_st_e3.v_ref
  - mref_st.v_ref[8] -> m_st_f3.v_ref
  - mref_sw.v_ref[0] -> m_e1.v_ref
  - mref_sw.v_ref[1] -> m_f1.v_ref
  - mref_sw.v_ref[2] -> m_sw_e2.v_ref
  - mref_sw.v_ref[3] -> m_sw_f2.v_ref
  - mref_sw.v_ref[4] -> m_e3.v_ref
  - mref_sw.v_ref[5] -> m_f3.v_ref
