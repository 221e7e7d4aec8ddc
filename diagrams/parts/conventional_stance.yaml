# Conventional stance leg: one geared RE40 per joint (ankle, knee), position-controlled with
# a disturbance observer (Sec. 3.4.3-3.4.4, App. B), each joint torque limited to what its
# motor can deliver (Eq. 4.1; allocation `conventional` saturates at that limit).
blocks:
  alloc_st: {type: allocation, leg: stance, config: conventional,
             T_max: [$limits.tau_conv, $limits.tau_conv]}
  dref_st:  {type: drive_reference, from: drive}           # x_ref = q_ref + T / k_g
  m_st_ank: {type: dc_motor, from: motor, ratio: $ratio.conv, start: reference}
  m_st_kne: {type: dc_motor, from: motor, ratio: $ratio.conv, start: reference}
  mx_st:    {type: mux, n: 2}
  mv_st:    {type: mux, n: 2}
  drv_st:   {type: drive_force, from: drive}               # gear springs -> joint torques
connections:
  - tau_st.y -> alloc_st.tau
  - alloc_st.T -> dref_st.T
  - ik_st.q -> dref_st.q_ref
  - dref_st.x_ref[0] -> m_st_ank.ref
  - dref_st.x_ref[1] -> m_st_kne.ref
  - m_st_ank.x -> mx_st.u1
  - m_st_kne.x -> mx_st.u2
  - m_st_ank.v -> mv_st.u1
  - m_st_kne.v -> mv_st.u2
  - mx_st.y -> drv_st.x
  - mv_st.y -> drv_st.xd
  - plant_st.q -> drv_st.q
  - plant_st.qd -> drv_st.qd
  - drv_st.tau -> plant_st.tau
  - drv_st.load[0] -> m_st_ank.load
  - drv_st.load[1] -> m_st_kne.load
