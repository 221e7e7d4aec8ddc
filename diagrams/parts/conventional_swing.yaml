# Conventional swing leg: one geared RE40 per joint (hip, knee), position-controlled with
# a disturbance observer (Sec. 3.4.3-3.4.4, App. B), each joint torque limited to what its
# motor can deliver (Eq. 4.1; allocation `conventional` saturates at that limit).
blocks:
  alloc_sw: {type: allocation, leg: swing, config: conventional,
             T_max: [$limits.tau_conv, $limits.tau_conv]}
  dref_sw:  {type: drive_reference, from: drive}           # x_ref = q_ref + T / k_g
  m_sw_hip: {type: dc_motor, from: motor, ratio: $ratio.conv, start: reference}
  m_sw_kne: {type: dc_motor, from: motor, ratio: $ratio.conv, start: reference}
  mx_sw:    {type: mux, n: 2}
  mv_sw:    {type: mux, n: 2}
  drv_sw:   {type: drive_force, from: drive}               # gear springs -> joint torques
connections:
  - id_sw.tau -> alloc_sw.tau
  - alloc_sw.T -> dref_sw.T
  - ik_sw.q -> dref_sw.q_ref
  - dref_sw.x_ref[0] -> m_sw_hip.ref
  - dref_sw.x_ref[1] -> m_sw_kne.ref
  - m_sw_hip.x -> mx_sw.u1
  - m_sw_kne.x -> mx_sw.u2
  - m_sw_hip.v -> mv_sw.u1
  - m_sw_kne.v -> mv_sw.u2
  - mx_sw.y -> drv_sw.x
  - mv_sw.y -> drv_sw.xd
  - plant_sw.q -> drv_sw.q
  - plant_sw.qd -> drv_sw.qd
  - drv_sw.tau -> plant_sw.tau
  - drv_sw.load[0] -> m_sw_hip.load
  - drv_sw.load[1] -> m_sw_kne.load
