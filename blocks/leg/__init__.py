"""Blocks of the thesis model (Chapters 3 and 4), one module per thesis section.

Conventions shared by every module here (and by the C FMUs in ``fmus/``):

Stance leg ("legon", Sec. 3.2): ankle pinned at the world origin, x forward, z up.
  q = [theta3, theta2]: theta3 is the shank angle from the ground (+x), theta2 the knee angle,
  so the thigh points at theta3 + theta2. Hip (Eq. 3.8):
      x = l1 cos(theta2 + theta3) + l2 cos(theta3),  z = l1 sin(theta2 + theta3) + l2 sin(theta3)
  link 2 = shank (m2, l2, COM lc2 from the ankle), link 1 = thigh (m1, l1, COM lc1 from the knee).
  Joint torques tau = [tau3, tau2] (ankle on shank w.r.t. ground, knee on thigh w.r.t. shank),
  positive in the direction of increasing angle.

Swing leg ("legoff"): hip is the origin of the swing frame.
  q = [theta1, theta2]: the direction from knee to hip is at theta1 from +x, the direction from
  ankle to knee at theta1 + theta2, so the ankle relative to the hip is
      p = -(l1 cos(theta1) + l2 cos(theta1 + theta2), l1 sin(theta1) + l2 sin(theta1 + theta2))
  link 1 = thigh (COM lc1 from the hip), link 2 = shank (COM lc2 from the knee).
  tau = [tau1, tau2].

Vector order everywhere: element 0 = the joint at the leg's fixed end (ankle in stance, hip in
swing), element 1 = the knee. Muscle torques for a leg: T = [T_fixed_mono, T_knee_mono, T_bi]
(stance: [T4, T2, T5]; swing: [T1, T2, T3]) with tau[0] = T[0] + T[2], tau[1] = T[1] + T[2].

A downward force of magnitude F at the hip is F_world = (0, -F).
Angles in radians, SI units throughout.
"""
