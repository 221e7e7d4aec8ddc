"""DC motor (Maxon RE40, Table 4.2) with position PD, disturbance observer, current loop and
24 V / 5 A limits (thesis Sec. 3.4.3-3.4.4, Fig. 3.10, Fig. 3.11, Appendix B).

One motor per block, scalar ports. A C FMU reimplements this block; the discrete algorithm
below is the specification, step for step.
"""
from __future__ import annotations

import math

import numpy as np

from ..base import Block, BlockError, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelStateBlock
from ..discrete import zoh  # noqa: F401 - also imported from here by blocks.leg.muscle


def motor_matrices(J: float, b: float, Kt: float, Ke: float, L: float, R: float):
    """Continuous state-space model of Eq. 3.47 / B.1, state z = (theta, omega, i), input
    u = (V, tau_ex):  z' = A z + B u. Returns ``(A, B)`` as numpy arrays."""
    A = np.array([[0.0, 1.0, 0.0],
                  [0.0, -b / J, Kt / J],
                  [0.0, -Ke / L, -R / L]])
    B = np.array([[0.0, 0.0],
                  [0.0, 1.0 / J],
                  [1.0 / L, 0.0]])
    return A, B


def gear_torque_core(tau, om, gear_eff, tau_c, omega_c):
    """``DCMotor.gear_torque`` on floats (see there)."""
    if tau * om > 0.0:
        tau = tau * gear_eff
    else:
        tau = tau / gear_eff
    if tau_c != 0.0:
        tau -= tau_c * math.tanh(om / omega_c)
    return tau


def _gear_trial(tm, om, i, V, p11, p12, g1V, g1T, p21, p22, g2V, g2T, i_max, V_max):
    """One step of the motor with the gear's torque ``tm`` held over it: ``(omega at the
    step's end, V after the hard current limit, d omega_end / d tm)`` (the hard limit of
    the class docstring, which the step then applies with the torque chosen)."""
    c0 = p21 * om + p22 * i + g2T * tm
    i_next = c0 + g2V * V
    k = g1T
    if i_next > i_max or i_next < -i_max:
        V = ((i_max if i_next > i_max else -i_max) - c0) / g2V
        k = g1T - g1V * g2T / g2V
        if V > V_max:
            V, k = V_max, g1T
        elif V < -V_max:
            V, k = -V_max, g1T
    return p11 * om + p12 * i + g1V * V + g1T * tm, V, k


def gear_step(tau, om, i, V, gear_eff, tau_c, omega_c, p11, p12, g1V, g1T, p21, p22, g2V,
              g2T, i_max, V_max):
    """The torque a lossy gear passes to the motor over one step, and the step's voltage
    after the hard current limit: ``(tau_m, V)``. ``tau``: the load torque (motor side),
    ``om, i``: the state at the step's start, ``V``: the commanded voltage (clamped).

    The gear loses power in the direction it flows, decided by the motion over the step (at
    its end, where the held torque has acted): moving along the load (the load drives the
    motor) the motor gets eta tau; against it (the motor drives the load) it supplies
    tau/eta. Neither consistent: the gear is at rest and its friction holds the motor there
    with the torque in [eta tau, tau/eta] that ends the step at omega = 0 (the stuck phase
    of a lossy gear; omega_end is increasing and piecewise linear in the torque, so Newton's
    steps find it). The step map is continuous in the state and the gear never gives energy.
    Coulomb friction adds -tau_c tanh(om/omega_c) (explicit, smooth)."""
    fr = tau_c * math.tanh(om / omega_c) if tau_c != 0.0 else 0.0
    t_in = gear_eff * tau - fr
    w, Vi, k = _gear_trial(t_in, om, i, V, p11, p12, g1V, g1T, p21, p22, g2V, g2T, i_max,
                           V_max)
    if tau * w > 0.0:
        return t_in, Vi
    t_out = tau / gear_eff - fr
    w_out, Vo, _k = _gear_trial(t_out, om, i, V, p11, p12, g1V, g1T, p21, p22, g2V, g2T,
                                i_max, V_max)
    if tau * w_out < 0.0 or t_out == t_in:
        return t_out, Vo
    lo, hi = min(t_in, t_out), max(t_in, t_out)
    tol = 1e-12 * (abs(w) + abs(w_out))
    t = t_in
    for _n in range(8):
        t = min(max(t - w / k, lo), hi)
        w, Vi, k = _gear_trial(t, om, i, V, p11, p12, g1V, g1T, p21, p22, g2V, g2T, i_max,
                               V_max)
        if abs(w) <= tol:
            break
    return t, Vi


class DCMotor(KernelStateBlock, Block):
    r"""DC motor with transmission, position PD + disturbance observer, current loop and
    voltage/current limits.

    **Plant** (Eq. 3.47 with the external torque of Eq. B.1), motor side::

        J theta'' + b theta' = Kt i + tau_ex
        L i' + R i = V - Ke theta'

    Its transfer function V -> theta (tau_ex = 0) is Eq. 3.49,
    Kt / (J L s^3 + (J R + b L) s^2 + (Ke Kt + b R) s)  (checked in the tests). The thesis
    prints the two equations of 3.47 without tau_ex; B.1 adds it with a plus sign although
    the text calls it a torque "that opposes the rotation": here tau_ex is *the torque the load
    exerts on the motor*, signed like theta, so an opposing load is a negative tau_ex.

    **Transmission** (ideal, lossless, rigid): ``ratio`` = output displacement per motor
    radian (m/rad for a wire on a pulley of radius r_p behind a gear N: ratio = r_p/N; rad/rad
    for a joint gear: ratio = 1/N). Output position x = ratio*theta, velocity v = ratio*omega;
    the ``load`` input (force in N, or torque in N m, that the load exerts on the output) maps
    by virtual work to tau_ex = ratio*load. ``ref`` is an output-side position.

    **Discretisation** (exact ZOH, computed in ``setup``): with z = (theta, omega, i),
    u = (V, tau_ex) held over a sample period dt,
    ``[[Phi, Gam], [0, I]] = expm([[A, B], [0, 0]] dt)`` (any double-precision-accurate matrix
    exponential; e.g. scaling and squaring with a Taylor or Pade core). Structurally
    Phi[0,0] = 1 and Phi[1,0] = Phi[2,0] = 0 (theta feeds nothing) and these are used as such.

    **Constants** (``setup``): Kp = wp^2, Kd = 2 zeta wp; ag = exp(-g_dob dt);
    ae = exp(-R dt / L), Kc = R (ae - exp(-wc dt)) / (1 - ae) (this places the sampled
    current-loop pole at exp(-wc dt): from i[k+1] = ae i[k] + (1-ae)/R (V - Ke omega) with
    V = R i_ref + Ke omega + Kc (i_ref - i), the pole is ae - (1-ae) Kc / R).
    Jn, Ktn default to J, Kt.

    **Bandwidth ladder** (the defaults of wp, g_dob and wc; one design, so one place):
    wp = 300 rad/s for the position loop, fast enough for references that change on the 1 s
    gait time scale (about 50 Hz, 30x the step's bandwidth); the observer a decade above it,
    g_dob = 3000 rad/s, so the loop sees a nearly disturbance-free nominal plant; the current
    loop wc = 12566 rad/s (2 kHz) 4x above the observer and 3x above the open-loop electrical
    corner R/L = 3950 rad/s. At dt = 1e-4 s the Nyquist rate pi/dt = 31416 rad/s is 10x above
    the observer (the sampled observer is close to its continuous design) and 2.5x above the
    current loop (pole 0.285 per sample; deadbeat, wc -> infinity, would lean on the exact
    model more than the drive's sensing justifies).

    **Initial state**: theta = x0/ratio, omega = 0, i = 0, observer state w = 0,
    V_last = 0, first = true. With ``start: reference`` (position mode) the first
    ``outputs`` call sets theta = ref/ratio (the reference input is then a feedthrough input,
    read at t = 0 only), and the first ``update`` starts in static equilibrium under the first
    load: i = clamp(-ratio*load/Kt, +-i_max), w = -Ktn*i (so tau_hat = ratio*load), before
    the step below.

    ``start: motion`` starts on the reference *in motion*, for a load that is already moving at
    t = 0 (the thesis' Case2: constant-speed walking, Sec. 4.2, begins with the hip in motion,
    so the plant starts with the reference joint rates). It adds the feedthrough input
    ``v_ref``, the reference's output-side rate, read at t = 0 only: the first ``outputs``
    sets theta = ref/ratio and omega = v_ref/ratio; the first ``update`` starts in steady
    motion at that speed under the first load, i = clamp((b_m*omega - ratio*load)/Kt, +-i_max)
    (b_m = b + b_gear; J omega' = 0), the observer at its steady state
    w = -Ktn*i - g_dob*Jn*omega (so tau_hat = -Ktn*i, the load less the friction), and
    r_prev = r - omega*dt (the PD's velocity term starts at zero, not at -Kd*omega). With
    v_ref(0) = 0 it is ``start: reference`` exactly. Of the two ways to start Case2 cleanly
    (the plant at rest under a trajectory that starts smoothly, or everything in motion) this
    is the thesis' one: its Case2 hip moves "with constant horizontal velocity" (Sec. 4.2)
    over the whole step. The C FMU (fmus/dc_motor) offers ``x0`` and ``reference`` only.

    **update(t, ref, load)**, in this order (all scalar float operations)::

        th, om, i   = state
        tau_hat     = w + g_dob*Jn*om                         # observer output (Fig. 3.10)
        if mode == "position":
            r       = ref / ratio                             # motor-side reference
            if first: r_prev = r; first = false
            a_star  = Kp*(r - th) + Kd*((r - r_prev)/dt - om)  # PD -> desired acceleration
            i_ref   = (Jn*a_star - tau_hat)/Ktn   if dob else   Jn*a_star/Ktn
            i_ref   = clamp(i_ref, -i_max, i_max)             # current limiter (App. B)
            V       = R*i_ref + Ke*om + Kc*(i_ref - i)        # current controller
            r_prev  = r
        else:  # mode == "voltage": ref is the voltage command
            V       = ref
        V           = clamp(V, -V_max, V_max)                 # voltage limiter (App. B)
        tau_ex      = ratio*load
        c0          = Phi[2,1]*om + Phi[2,2]*i + Gam[2,1]*tau_ex   # i[k+1] = c0 + Gam[2,0]*V
        i_next      = c0 + Gam[2,0]*V
        if   i_next >  i_max: V = clamp(( i_max - c0)/Gam[2,0], -V_max, V_max)   # hard limit
        elif i_next < -i_max: V = clamp((-i_max - c0)/Gam[2,0], -V_max, V_max)
        w           = ag*w + (1 - ag)*(-Ktn*i - g_dob*Jn*om)  # observer low-pass, exact ZOH
        th = th + Phi[0,1]*om + Phi[0,2]*i + Gam[0,0]*V + Gam[0,1]*tau_ex  # exact plant
        om = Phi[1,1]*om + Phi[1,2]*i + Gam[1,0]*V + Gam[1,1]*tau_ex       # step (old
        i  = c0 + Gam[2,0]*V                                               # th, om, i)
        V_last      = V

    With ``gear_eff`` < 1 or ``tau_c`` > 0, ``tau_ex = ratio*load`` is followed by
    ``tau_ex, V = gear_step(tau_ex, om, i, V, ...)`` (the torque the gear passes and the V of
    the hard limit; the hard-limit lines then leave V as it is).

    **outputs(t)** (state only, so the block breaks algebraic loops):
    x = ratio*th, v = ratio*om, i, V = V_last (the voltage applied over the last period,
    0 before the first step), tau_hat = w + g_dob*Jn*om.

    The PD is linear: a reference step large enough to saturate the current (tens of motor
    radians) overshoots, as with any linear PD on a bounded actuator; the references of the
    leg (trajectories, wire displacements) are smooth, and ``x0`` should match the initial
    reference.

    **Disturbance observer** (Fig. 3.10, App. B): tau_hat = g/(s+g) (Jn s omega - Ktn i),
    realised without differentiating omega as tau_hat = w + g Jn omega with
    w' = -g w + g (-Ktn i - g Jn omega). It estimates tau_ex - b omega plus the model error
    ((J - Jn) omega' + (Kt - Ktn) i); feeding it back through i_ref = (Jn a* - tau_hat)/Ktn
    makes the motor behave like the nominal inertia Jn with acceleration a*, so a constant
    load leaves no steady position error even when Jn, Ktn are off. It uses the *measured*
    current, so it keeps estimating correctly (and does not wind up) while the limits are
    active. The thesis gives no observer equations; this is the standard form of Fig. 3.10.

    **Hard current limit**: the voltage limiter alone does not bound the current (a step of
    24 V into a standing motor draws 76 A). The drive therefore predicts the next sampled
    current exactly (it is affine in V, and the drive's hardware current sensing is modelled
    as knowing the load over the period) and, if it would leave [-i_max, i_max], applies the V
    that lands exactly on the limit, clamped again to +-V_max. So |i| <= i_max at every
    sample whenever that is feasible within +-V_max, which holds for any load below the stall
    torque Kt i_max (the speed then stays below (V_max + R i_max)/Ke).
    """

    type_name = "dc_motor"
    kind = "stateful"
    in_ports = (
        Port("ref", 1, "m|rad|V", "output-side position reference (voltage command in "
             "mode 'voltage')"),
        Port("load", 1, "N|N m", "force/torque the load exerts on the output, signed like x; "
             "tau_ex = ratio*load"),
    )
    out_ports = (
        Port("x", 1, "m|rad", "output position ratio*theta"),
        Port("v", 1, "m/s|rad/s", "output velocity ratio*omega"),
        Port("i", 1, "A", "armature current"),
        Port("V", 1, "V", "voltage applied over the last sample period"),
        Port("tau_hat", 1, "N m", "disturbance-observer estimate of tau_ex (motor side)"),
    )
    params = (
        Param("J", 1.34e-5, "kg m^2", "rotor inertia (Table 4.2)", check=positive),
        Param("b", 3.5077e-6, "N m s/rad", "viscous friction (Table 4.2)", check=nonnegative),
        Param("Kt", 0.0302, "N m/A", "torque constant (Table 4.2)", check=positive),
        Param("Ke", 0.0302, "V s/rad", "back-emf constant (Table 4.2)", check=positive),
        Param("L", 0.08e-3, "H", "armature inductance, 0.08 mH (Table 4.2)", check=positive),
        Param("R", 0.316, "ohm", "armature resistance (Table 4.2)", check=positive),
        Param("Jn", None, "kg m^2", "nominal inertia of the controller/observer "
              "(default: J)", check=positive),
        Param("Ktn", None, "N m/A", "nominal torque constant of the controller/observer "
              "(default: Kt)", check=positive),
        Param("ratio", 1.0, "m/rad|rad/rad", "output displacement per motor radian (wire: "
              "r_p/N; joint gear: 1/N). Default 1: direct drive, output = motor angle",
              check=positive),
        Param("wp", 300.0, "rad/s", "position-loop bandwidth (Kp = wp^2, Kd = 2 zeta wp; "
              "the bandwidth ladder in the docstring says why 300)", check=positive),
        Param("zeta", 1.0, "", "position-loop damping ratio (1: critically damped, no "
              "overshoot of the nominal loop)", check=positive),
        Param("g_dob", 3000.0, "rad/s", "observer low-pass cut-off (ladder: 10x wp)",
              check=positive),
        Param("wc", 12566.0, "rad/s", "current-loop bandwidth: the sampled closed-loop "
              "current pole sits at exp(-wc dt) (ladder: 2 kHz)", check=positive),
        Param("V_max", 24.0, "V", "voltage limit (App. B)", check=positive),
        Param("i_max", 5.0, "A", "current limit (App. B)", check=positive),
        Param("x0", 0.0, "m|rad", "initial output position (start: x0)"),
        Param("start", "x0", "", "'x0': start at rest at x0 with no current; 'reference': "
              "start in static equilibrium on the reference (position mode): x = ref(0), "
              "i and the observer holding the load of the first sample; 'motion': as "
              "'reference' but moving at the input v_ref(0), for a load in motion at t = 0 "
              "(Case2)", kind="str", choices=("x0", "reference", "motion")),
        Param("dob", True, "", "enable the disturbance observer compensation", kind="bool"),
        Param("mode", "position", "", "'position': ref is a position, the PD/DOB/current "
              "loops run; 'voltage': ref is the voltage command (open loop, limits still "
              "apply)", kind="str", choices=("position", "voltage")),
        # gear friction and efficiency (thesis future work; off by default, see gear_torque)
        Param("gear_eff", 1.0, "", "gear efficiency eta: the load torque reaches the motor "
              "divided by eta while the motor drives the load and times eta while the load "
              "drives the motor; at rest the gear holds anything in between (gear_step). "
              "1: ideal gear (off)",
              check=lambda v: None if 0.0 < v <= 1.0 else "must be in (0, 1]"),
        Param("tau_c", 0.0, "N m", "Coulomb friction of the gear, motor side (0: off)",
              check=nonnegative),
        Param("b_gear", 0.0, "N m s/rad", "viscous friction of the gear, motor side, added "
              "to b (0: off)", check=nonnegative),
        Param("omega_c", 1.0, "rad/s", "velocity scale of the smoothed Coulomb friction "
              "tau_c tanh(omega/omega_c). 1 rad/s at the motor (0.03 rad/s at a joint behind "
              "N = 34): far below the gait's motor speeds (tens of rad/s), and the explicit "
              "friction stays stable (dt tau_c/(omega_c J) << 2 for tau_c of mN m)",
              check=positive),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.start in ("reference", "motion"):
            if self.mode != "position":
                raise BlockError(f"start: {self.start} needs mode: position", "start")
            ref, load = type(self).in_ports
            self.in_ports = (Port(ref.name, ref.width, ref.unit, ref.doc + "; read at t = 0 "
                                  "for the initial position", feedthrough=True), load)
            if self.start == "motion":
                self.in_ports += (Port("v_ref", 1, "m/s|rad/s", "output-side rate of the "
                                       "reference, read at t = 0 only for the initial speed "
                                       "(start: motion)", feedthrough=True),)

    def setup(self) -> None:
        dt = self.dt
        if not dt > 0:
            raise BlockError("dc_motor needs a positive sample period")
        J, b, Kt, Ke, L, R = self.J, self.b, self.Kt, self.Ke, self.L, self.R
        self._Jn = self.J if self.Jn is None else self.Jn
        self._Ktn = self.Kt if self.Ktn is None else self.Ktn
        A, B = motor_matrices(J, b + self.b_gear, Kt, Ke, L, R)
        self._gear = self.gear_eff != 1.0 or self.tau_c != 0.0
        Phi, Gam = zoh(A, B, dt)
        self.Phi, self.Gam = Phi, Gam
        # scalar copies for the hot loop (Phi[:,0] = e1 by structure)
        (self._p01, self._p02), (self._p11, self._p12), (self._p21, self._p22) = \
            [(float(Phi[r, 1]), float(Phi[r, 2])) for r in range(3)]
        (self._g0V, self._g0T), (self._g1V, self._g1T), (self._g2V, self._g2T) = \
            [(float(Gam[r, 0]), float(Gam[r, 1])) for r in range(3)]
        self._Kp = self.wp * self.wp
        self._Kd = 2.0 * self.zeta * self.wp
        self._ag = math.exp(-self.g_dob * dt)
        self._1mag = 1.0 - self._ag
        self._gJn = self.g_dob * self._Jn
        ae = math.exp(-R * dt / L)
        self.Kc = R * (ae - math.exp(-self.wc * dt)) / (1.0 - ae)
        self._inv_dt = 1.0 / dt
        self._inv_ratio = 1.0 / self.ratio
        # state
        self._th = self.x0 / self.ratio
        self._om = 0.0
        self._i = 0.0
        self._w = 0.0
        self._V = 0.0
        self._rprev = 0.0
        self._first = True
        self._pending = self.start in ("reference", "motion")
        self._b_m = self.b + self.b_gear

    def gear_torque(self, tau: float, om: float) -> float:
        """The load torque ``tau`` (= ratio*load, signed like theta) as the motor feels it
        through a gear of efficiency eta with Coulomb friction, at motor speed ``om``.

        Power flows into the motor when tau*om > 0 (the load drives it): the motor gets
        eta tau. Otherwise the motor drives the load and must supply tau/eta; at om = 0 this
        gives the motor-drives value (the start: reference equilibrium uses it). Coulomb
        friction opposes the motion: -tau_c tanh(om/omega_c), a smooth sign that is 0 at
        rest. Viscous gear friction b_gear is part of the exact matrices (b). The step itself
        uses :func:`gear_step`, which decides the direction by the motion over the step and
        holds the gear at rest in the band in between; held over the step, like the load."""
        return gear_torque_core(tau, om, self.gear_eff, self.tau_c, self.omega_c)

    # p: the constants of the step, in this order (``pack``); s: the state
    P_NAMES = ("ratio", "_inv_ratio", "_inv_dt", "_Kp", "_Kd", "_Jn", "_Ktn", "_gJn", "_ag",
               "_1mag", "R", "Ke", "Kc", "Kt", "i_max", "V_max", "_p01", "_p02", "_p11",
               "_p12", "_p21", "_p22", "_g0V", "_g0T", "_g1V", "_g1T", "_g2V", "_g2T",
               "gear_eff", "tau_c", "omega_c", "_b_m")
    S_NAMES = ("th", "om", "i", "w", "V", "rprev", "first", "pending")

    def pack(self):
        flags = [1.0 if self.mode == "position" else 0.0, 1.0 if self.dob else 0.0,
                 1.0 if self.start in ("reference", "motion") else 0.0,
                 1.0 if self._gear else 0.0, 1.0 if self.start == "motion" else 0.0]
        p = [float(getattr(self, n)) for n in self.P_NAMES] + flags
        s = [self._th, self._om, self._i, self._w, self._V, self._rprev,
             1.0 if self._first else 0.0, 1.0 if self._pending else 0.0]
        return p, s

    KERNEL = None  # set below the class: Kernel(motor_outputs, motor_update)


# the layout of p and s (DCMotor.P_NAMES, then five flags; DCMotor.S_NAMES)
(RATIO, INV_RATIO, INV_DT, KP, KD, JN, KTN, GJN, AG, ONE_M_AG, R, KE, KC, KT, I_MAX, V_MAX,
 P01, P02, P11, P12, P21, P22, G0V, G0T, G1V, G1T, G2V, G2T, GEAR_EFF, TAU_C, OMEGA_C, B_M,
 POSITION, DOB, START_REF, GEAR, START_MOTION) = range(37)
TH, OM, I, W, VL, RPREV, FIRST, PENDING = range(8)


def motor_outputs(p, s, u, y, t):
    """outputs(t) of the class docstring: x, v, i, V, tau_hat (and, with ``start:
    reference``, the initial position from the reference at the first call)."""
    if s[PENDING] != 0.0:  # start on the reference (feedthrough at t = 0 only)
        s[TH] = u[0] * p[INV_RATIO]
        if p[START_MOTION] != 0.0:  # ... moving at its rate
            s[OM] = u[2] * p[INV_RATIO]
        s[PENDING] = 0.0
    om = s[OM]
    y[0] = p[RATIO] * s[TH]
    y[1] = p[RATIO] * om
    y[2] = s[I]
    y[3] = s[VL]
    y[4] = s[W] + p[GJN] * om


def motor_update(p, s, u, t):
    """update(t, ref, load) of the class docstring, line for line."""
    th = s[TH]
    om = s[OM]
    i = s[I]
    i_max = p[I_MAX]
    V_max = p[V_MAX]
    if p[POSITION] != 0.0:
        tau_hat = s[W] + p[GJN] * om
        r = u[0] * p[INV_RATIO]
        if s[FIRST] != 0.0:
            s[RPREV] = r
            s[FIRST] = 0.0
            if p[START_MOTION] != 0.0:  # steady motion at omega under the first load
                t0 = p[RATIO] * u[1]
                if p[GEAR] != 0.0:
                    t0 = gear_torque_core(t0, om, p[GEAR_EFF], p[TAU_C], p[OMEGA_C])
                i = min(max((p[B_M] * om - t0) / p[KT], -i_max), i_max)
                s[I] = i
                s[W] = -p[KTN] * i - p[GJN] * om
                tau_hat = -p[KTN] * i
                s[RPREV] = r - om / p[INV_DT]
            elif p[START_REF] != 0.0:  # static equilibrium under the first load
                t0 = p[RATIO] * u[1]
                if p[GEAR] != 0.0:
                    t0 = gear_torque_core(t0, 0.0, p[GEAR_EFF], p[TAU_C], p[OMEGA_C])
                i = min(max(-t0 / p[KT], -i_max), i_max)
                s[I] = i
                s[W] = -p[KTN] * i
                tau_hat = s[W]
        a_star = p[KP] * (r - th) + p[KD] * ((r - s[RPREV]) * p[INV_DT] - om)
        if p[DOB] != 0.0:
            i_ref = (p[JN] * a_star - tau_hat) / p[KTN]
        else:
            i_ref = p[JN] * a_star / p[KTN]
        if i_ref > i_max:
            i_ref = i_max
        elif i_ref < -i_max:
            i_ref = -i_max
        V = p[R] * i_ref + p[KE] * om + p[KC] * (i_ref - i)
        s[RPREV] = r
    else:
        V = u[0]
    if V > V_max:
        V = V_max
    elif V < -V_max:
        V = -V_max
    tau = p[RATIO] * u[1]
    if p[GEAR] != 0.0:  # gear efficiency and Coulomb friction (off by default)
        tau, V = gear_step(tau, om, i, V, p[GEAR_EFF], p[TAU_C], p[OMEGA_C], p[P11], p[P12],
                           p[G1V], p[G1T], p[P21], p[P22], p[G2V], p[G2T], i_max, V_max)
    g2V = p[G2V]
    c0 = p[P21] * om + p[P22] * i + p[G2T] * tau
    i_next = c0 + g2V * V
    if i_next > i_max:
        V = (i_max - c0) / g2V
        if V > V_max:
            V = V_max
        elif V < -V_max:
            V = -V_max
    elif i_next < -i_max:
        V = (-i_max - c0) / g2V
        if V > V_max:
            V = V_max
        elif V < -V_max:
            V = -V_max
    s[W] = p[AG] * s[W] + p[ONE_M_AG] * (-p[KTN] * i - p[GJN] * om)
    s[TH] = th + p[P01] * om + p[P02] * i + p[G0V] * V + p[G0T] * tau
    s[OM] = p[P11] * om + p[P12] * i + p[G1V] * V + p[G1T] * tau
    s[I] = c0 + g2V * V
    s[VL] = V


DCMotor.KERNEL = Kernel(motor_outputs, motor_update)
