# Parameters of the thesis model, in one place.
#
# Every value says where it comes from: a table of the thesis, or why it was chosen where the
# thesis leaves it out. Exactly ONE value is calibrated: gear.N_conv (see there). Everything
# else is either the thesis' or a physically motivated choice made once, before calibration.
# Angles in radians (`deg` is pi/180 in expressions), SI units throughout.
params:
  case: 1                      # 1: fixed knee, cubic hip x; 2: constant height and speed

  sim:
    t_end: 1.0                 # one step of the stance leg (traj.T)
    step: 1.0e-4               # base step: 0.4 x the motors' electrical time constant L/R
    log_step: 1.0e-3           # traces at 1 kHz (every 10th base step)

  links:                       # Table 4.1
    m1: 3.0                    # thigh mass [kg]
    m2: 3.0                    # shank mass [kg]
    l1: 0.2                    # thigh length [m]
    l2: 0.2                    # shank length [m]
    r1: 0.03                   # link (cylinder) radius [m], inertia by Eq. 3.11
    r2: 0.03
    g: 9.81

  traj:                        # Sec. 4.1-4.2
    T: 1.0                     # step duration [s]: not given; the figures span 0..1 s with
                               # the force switched on at 0.3 s
    theta3_start: "= 95*deg"   # "rotating around its ankle from 95 to 75 degrees": shank angle
    theta3_end: "= 75*deg"
    knee: 0.1745               # knee angle, fixed in Case1 (Table 4.1); Case2's endpoints.
                               # Table 4.1 prints it as 0.1745 rad (10 deg to four digits) and
                               # it is kept as printed: 10 deg exactly differs by 3.3e-5 rad,
                               # 7 um at the hip (l1 x 3.3e-5), far below anything measured
    lift: 0.01                 # swing ankle lift (Sec. 4.2: "moves up to 1 cm")
    swing: rest                # the swing foot "lifts the ground" and touches it "at the end
                               # of its motion" (Sec. 4.2): at rest at both ends, its world x
                               # the rest-to-rest cubic (Eq. 3.4) over twice the hip's distance
                               # (Sec. 3.2.1). 'hip' doubles the hip's x at every instant: the
                               # same in Case1, in Case2 a foot sliding at 2 x 0.14 m/s

  force:                       # Sec. 3.3 / 4.3: vertical (downward) force at the hip
    F: 0.0                     # magnitude [N]; the experiments set it with --set force.F=...
    t_on: 0.3                  # switched on at t = 0.3 s (Sec. 4.4.1)

  failure:                     # THE failure criterion, used by every diagram (block `fail`)
    norm: euclid               # on the hip POSITION error |hip.p - ref.p| (x and z): the
                               # thesis judges failure from the hip X and Z plots together
                               # (Fig. 4.6/4.7, 4.10/4.11, 4.14). A height-only check passes a
                               # leg whose ankle motor sits at its current limit while the
                               # hip tips forward by 4 cm.
    tol: 0.01                  # 1 cm: the swing foot's clearance (traj.lift). The swing ankle
                               # is placed relative to the hip, so a hip error of 1 cm in any
                               # direction is a 1 cm error of the swing foot: downwards it
                               # strikes the ground, along x it misses its foothold by 1 cm,
                               # 7 % of the 0.14 m step
    t_start: 0.0
    stop: true
    what: "hip position error (1 cm: swing-foot clearance)"

  motor:                       # Maxon RE40, Table 4.2; limits of Appendix B
    J: 1.34e-5                 # rotor inertia [kg m^2]
    b: 3.5077e-6               # viscous friction [N m s/rad]
    Kt: 0.0302                 # torque constant [N m/A]
    Ke: 0.0302                 # back-emf constant [V s/rad]
    L: 0.08e-3                 # inductance [H]
    R: 0.316                   # resistance [ohm]
    V_max: 24.0                # voltage limiter [V] (App. B)
    i_max: 5.0                 # current limiter [A] (App. B)
    wp: 300.0                  # position-loop bandwidth [rad/s] and observer bandwidth
    zeta: 1.0                  # [rad/s]: the dc_motor block's defaults; why these values:
    g_dob: 3000.0              # its "bandwidth ladder" (`legcosim blocks dc_motor`)
    dob: true

  gear:
    # CALIBRATED (the only calibrated value): the conventional joints' gear ratio. The thesis
    # gives no gear; N_conv sets the conventional joint torque limit Kt i_max N_conv, and it
    # is chosen so that the conventional Case1 leg fails at 43 N as in the thesis
    # (`legcosim reproduce` re-derives it and reports the other three thresholds as
    # predictions).
    N_conv: 34.2
    # Muscle motors: same RE40 with the SAME total actuator torque as the conventional leg
    # (Table 4.3a; Sec. 4.3.1: "maximum possible joint torque can be increased by keeping the
    # total torque of actuators"): three muscles share what two conventional motors have, so
    # each muscle's maximum joint torque is 2/3 of a conventional joint's. The rule is applied
    # to each three-muscle set of Eq. 4.5: #2/#4/#5 (knee and ankle, the set the thesis
    # simulates for the stance leg) and #1/#2/#3 (hip and knee); the hip pairs #1/#3 of the
    # stance leg get the same, as the thesis gives them no other capacity (the one value of
    # #1/#3 that moves Case2: `legcosim reproduce` measures the muscle thresholds over it and
    # reports which capacity the thesis' Case2 would need; a fit, so not used). Other readings of
    # the rule for five muscles (the whole leg's total: 3/5; #1/#3 sharing the hip motor: 1/2;
    # the stance leg's total: 2/5; Table 4.3b: 1/2) are run by `legcosim reproduce` and
    # reported beside this one; none is chosen from its result. With the wire pulley equal
    # to the joint radius (r_p = r_j) this makes the muscle gear 2/3 N_conv.
    N_muscle: "= 2/3 * gear.N_conv"

  drive:                       # conventional gear as a torsional spring (blocks/leg/drive.py)
    k_g: 1.0e4                 # [N m/rad] harmonic-drive class torsional stiffness
    b_g: 50.0                  # [N m s/rad] lumped transmission damping: the link (0.3 kg m^2)
                               # on the gear spring is a 29 Hz mode that a position-controlled
                               # motor cannot damp; 50 gives it zeta ~ 0.45 (with 2 N m s/rad
                               # it rings at zeta 0.02 and drives the current into its limit)

  muscle:                      # wires of Sec. 3.4 (muscle_reference and muscle_force)
    r_j: $links.r1             # joint radius [m] = moment arm: the link radius of Table 4.1
    K: 2.0e5                   # wire stiffness [N/m]: K r_j^2 = 180 N m/rad per wire, a
                               # muscle-joint mode of ~5 Hz on the 0.3 kg m^2 stance leg, 5x
                               # the step's bandwidth and resolved at 1e-4 s
    B: 3.0e3                   # wire damping [N s/m]: 2.7 N m s/rad per wire at the joint
  muscle_ref:
    m: 0.5                     # muscle mass of Eq. 3.44 [kg], shapes the reference filter only
    f_pre: 5.0                 # pretension [N] keeps antagonists taut (0: the thesis' reading)
  muscle_drive:
    r_p: 0.03                  # wire pulley on the motor [m] (= r_j, a 1:1 wire transmission)

  # Derived limits (not parameters: consequences of the ones above)
  limits:
    tau_conv: "= motor.Kt * motor.i_max * gear.N_conv"        # conventional joint max [N m]
    T_muscle: "= motor.Kt * motor.i_max * gear.N_muscle * muscle.r_j / muscle_drive.r_p"
  ratio:
    conv: "= 1 / gear.N_conv"                                 # joint rad per motor rad
    muscle: "= muscle_drive.r_p / gear.N_muscle"              # wire m per motor rad
