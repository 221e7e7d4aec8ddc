# The part of every leg diagram that does not depend on how the joints are actuated:
# reference trajectories (Sec. 3.2.2), inverse kinematics and dynamics (Sec. 3.2.3), the
# external hip force and its feed-forward torques (Sec. 3.3), the two leg plants, forward
# kinematics of the plants, and the failure criterion.
#
# Actuation parts (conventional_*.yaml, muscle_*.yaml) take the torque demands
# `tau_st.y` / `id_sw.tau` and the reference joint states, and drive `plant_st.tau` /
# `plant_sw.tau`.
include: [../params/thesis.yaml]
simulation:
  t_end: $sim.t_end
  step: $sim.step
  log_step: $sim.log_step
blocks:
  ref:      {type: trajectory, from: [links, traj], case: $case}
  ik_st:    {type: leg_ik, from: links, leg: stance}       # stance: q = [theta3, theta2]
  ik_sw:    {type: leg_ik, from: links, leg: swing}        # swing:  q = [theta1, theta2]
  id_st:    {type: inverse_dynamics, from: links, leg: stance}
  id_sw:    {type: inverse_dynamics, from: links, leg: swing}
  force:    {type: hip_force, from: [links, force]}
  tau_st:   {type: sum, signs: "++"}                       # Eq. 3.14-3.15 + (-J^T F)
  plant_st: {type: leg_plant, from: links, leg: stance, start: reference}
  plant_sw: {type: leg_plant, from: links, leg: swing, start: reference}
  hip:      {type: leg_fk, from: links, leg: stance}       # the plant's hip position
  foot_sw:  {type: leg_fk, from: links, leg: swing}        # the plant's swing ankle
  fail:     {type: bound_monitor, from: failure}            # |hip.p - ref.p| > failure.tol
connections:
  - ref.p -> ik_st.p
  - ref.v -> ik_st.v
  - ref.a -> ik_st.a
  - ref.ps -> ik_sw.p
  - ref.vs -> ik_sw.v
  - ref.as_ -> ik_sw.a
  - ik_st.q -> id_st.q, force.q, plant_st.q_init
  - ik_st.qd -> id_st.qd, plant_st.qd_init
  - ik_st.qdd -> id_st.qdd
  - ik_sw.q -> id_sw.q, plant_sw.q_init
  - ik_sw.qd -> id_sw.qd, plant_sw.qd_init
  - ik_sw.qdd -> id_sw.qdd
  - id_st.tau -> tau_st.u1
  - force.tau_ff -> tau_st.u2
  - force.F -> plant_st.F, plant_sw.F
  - plant_st.q -> hip.q
  - plant_st.qd -> hip.qd
  - plant_sw.q -> foot_sw.q
  - plant_sw.qd -> foot_sw.qd
  - hip.p -> fail.u
  - ref.p -> fail.ref
