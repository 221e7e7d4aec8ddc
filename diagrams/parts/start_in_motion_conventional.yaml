# Case2 starts in motion (Sec. 4.2: constant horizontal speed, so the step begins with the hip
# already moving and the plants start with the reference joint rates). Every conventional
# motor starts with it: on its reference angle, at the reference's rate, with the current that
# holds the first load (dc_motor `start: motion`; its v_ref is read at t = 0 only). Without
# this the motors start at rest under a moving joint and sit at their 5 A limit for ~5 ms.
# The drive reference x_ref = q_ref + T/k_g moves at q_ref's rate (T/k_g changes by < 1e-6
# rad/s). Included after the conventional actuation parts: these blocks replace theirs.
blocks:
  m_st_ank: {type: dc_motor, from: motor, ratio: $ratio.conv, start: motion}
  m_st_kne: {type: dc_motor, from: motor, ratio: $ratio.conv, start: motion}
  m_sw_hip: {type: dc_motor, from: motor, ratio: $ratio.conv, start: motion}
  m_sw_kne: {type: dc_motor, from: motor, ratio: $ratio.conv, start: motion}
connections:
  - ik_st.qd[0] -> m_st_ank.v_ref
  - ik_st.qd[1] -> m_st_kne.v_ref
  - ik_sw.qd[0] -> m_sw_hip.v_ref
  - ik_sw.qd[1] -> m_sw_kne.v_ref
