"""Mono- and biarticular muscles as spring-damper wires wound by DC motors (thesis Sec. 3.4,
Eq. 3.1-3.3, 3.34-3.46, Fig. 3.9).

Wires of one leg, in port order (``wire_layout``), with the vector order of ``blocks.leg``
(element 0 = the joint at the leg's fixed end, element 1 = the knee; T = [T_fixed_mono,
T_knee_mono, T_bi]):

    stance: e4, f4 (ankle mono), e2, f2 (knee mono), e5 (ankle+knee bi, pulls only)  5 wires
    swing:  e1, f1 (hip mono),   e2, f2 (knee mono), e3, f3 (hip+knee bi pair)       6 wires

``bi=False`` drops the biarticular wire(s) e5 / e3 f3 (the "without biarticular muscle" runs
of Sec. 4.3.2). ``hip=True`` (stance) appends the stance leg's hip pair e1 f1 (#1) and hip-knee
biarticular pair e3 f3 (#3), which Sec. 3.3.1 uses to reject F_parallel (T1 = -T3, Eq. 3.30):
9 wires (8 with ``bi=False``, which then drops only e5).

Geometry. Wire w wraps the joint(s) it spans on pulleys of radius r_j; its moment arm vector
is a_w = r_j s_w with s_w in {-1, 0, 1}^2 (extensor +1, flexor -1 on each spanned joint, with
``extensor_sign = +1``):

    e4/e1 (1, 0)   f4/f1 (-1, 0)   e2 (0, 1)   f2 (0, -1)   e5/e3 (1, 1)   f3 (-1, -1)
    stance e1 (1, 1)   f1 (-1, -1)   e3 (1, 2)   f3 (-1, -2)      (``hip_arm_signs``)

Virtual work fixes every sign: the path from the motor to the joint shortens by a_w . dq when
the joints turn by dq, so with x_w the wire the motor has wound in (the motor block's output
position, positive = pulling) the spring-damper stretch is

    dx_w = x_w - a_w . (q - q_zero),        dx_w' = v_w - a_w . qd

(Eq. 3.45/3.46: x - r theta for a monoarticular, x - r (theta_a + theta_b) for a biarticular
muscle; the thesis writes only the extensor, a flexor has -r; ``q_zero`` is the pose at which
a wire wound in by x = 0 is just taut), the tension is f_w >= 0 and the joint torques are

    tau = sum_w a_w f_w                     (Eq. 3.1-3.3: T = (e - f) r_j, tau0 = T0 + T2,
                                             tau1 = T1 + T2)

and the force the wire exerts on its motor's output, signed like x_w, is load_w = -f_w.
"""
from __future__ import annotations

import numpy as np

from ..base import Block, BlockError, Param, Port, nonnegative, positive
from ..kernel import Kernel, KernelStateBlock
from .kinematics import TABLE_4_1
from .motor import zoh
from .muscle_kernels import (F_A, F_BETA, R_NT, R_T0, R_T1, R_T2, R_T2M, R_T3, R_T4,
                             R_WIRES, force_outputs, force_update, reference_cc,
                             reference_outputs, reference_tension, reference_torques,
                             reference_update)
from .muscle_kernels import _balance_sum, pelvis_balance  # noqa: F401 - imported from here

LEG_CHOICES = ("stance", "swing")


def wire_layout(leg: str, bi: bool = True, extensor_sign: int = 1, hip: bool = False):
    """``(names, S, src, side)`` for a leg: wire names, the sign matrix S (n x 2, moment arms
    a_w = r_j S[w]), the index into T that each wire serves, and +1/-1 for the wire that
    pulls for a positive/negative T (the biarticular stance wire e5 is always +1, Eq. 3.43).
    ``hip`` (stance only) appends e1 f1 e3 f3 (``hip_arm_signs``), served by T[3], T[4]."""
    if leg not in LEG_CHOICES:
        raise BlockError(f"leg must be one of {', '.join(LEG_CHOICES)}; got {leg!r}", "leg")
    if hip and leg != "stance":
        raise BlockError("hip wires (#1, #3) are part of the stance leg only; the swing leg "
                         "has them already", "hip")
    es = 1 if extensor_sign >= 0 else -1
    if leg == "stance":
        names = ["e4", "f4", "e2", "f2"]
    else:
        names = ["e1", "f1", "e2", "f2"]
    S = [[es, 0], [-es, 0], [0, es], [0, -es]]
    src = [0, 0, 1, 1]
    side = [es, -es, es, -es]
    if bi:
        if leg == "stance":
            names.append("e5")
            S.append([1, 1])
            src.append(2)
            side.append(1)
        else:
            names += ["e3", "f3"]
            S += [[es, es], [-es, -es]]
            src += [2, 2]
            side += [es, -es]
    if hip:
        h1, h3 = hip_arm_signs()
        names += ["e1", "f1", "e3", "f3"]
        S += [[es * h1[0], es * h1[1]], [-es * h1[0], -es * h1[1]],
              [es * h3[0], es * h3[1]], [-es * h3[0], -es * h3[1]]]
        src += [3, 3, 4, 4]
        side += [es, -es, es, -es]
    return tuple(names), np.array(S, dtype=float), tuple(src), tuple(side)


def hip_arm_signs():
    """Moment-arm signs of the stance leg's e1 (hip mono) and e3 (hip-knee bi) in the stance
    plant's coordinates q = [theta3, theta2].

    The stance hip angle is psi - beta with psi = theta3 + theta2, the direction from knee to
    hip measured from +x (the swing leg's theta1, ``blocks.leg``), and beta the pelvis'
    rotation (0 = upright). By Eq. 3.1 and 3.46 e1 shortens by r_j d(psi - beta) and e3 by
    r_j (d(psi - beta) + d(theta2)), so a_e1 = r_j (1, 1) and a_e3 = r_j (1, 2) in q, and
    -r_j on beta. With T1 = -T3 (Eq. 3.30) the pair's generalized torque
    T1 (1, 1) + T3 (1, 2) = (0, T3): a pure knee torque, no net torque on the hip."""
    return (1, 1), (1, 2)


def wire_positions(leg: str, q, dx, r_j: float = TABLE_4_1["r"], q_zero=(0.0, 0.0), bi: bool = True,
                   extensor_sign: int = 1, hip: bool = False) -> np.ndarray:
    """Motor output positions x_w = a_w . (q - q_zero) + dx_w for given stretches dx (scalar or
    n): e.g. the motors' ``x0`` for a start at pose q with the reference stretches."""
    _, S, _, _ = wire_layout(leg, bi, extensor_sign, hip)
    qq = np.asarray(q, float) - np.asarray(q_zero, float)
    return r_j * (S @ qq) + np.broadcast_to(np.asarray(dx, float), (S.shape[0],))


_COMMON = (
    Param("leg", "stance", "", "stance (wires e4 f4 e2 f2 e5) or swing (e1 f1 e2 f2 e3 f3)",
          kind="str", choices=LEG_CHOICES),
    Param("bi", True, "", "include the biarticular wire(s) (stance e5, swing e3/f3); False: "
          "without them (Sec. 4.3.2 'without biarticular muscle')", kind="bool"),
    Param("r_j", TABLE_4_1["r"], "m", "joint (pulley) radius = moment arm of every wire. "
          "0.03 m: the link radius of Table 4.1, the natural size of a pulley at the joint",
          check=positive),
    Param("K", 2.0e5, "N/m", "wire (muscle) stiffness. 2e5 N/m gives K r_j^2 = 180 N m/rad per "
          "wire: with the three wires on a stance joint 540 N m/rad, an order above the "
          "gravity + 70 N load toppling stiffness (~40 N m/rad), a knee mode ~18 Hz and an "
          "ankle mode ~7 Hz (well above the 1 Hz gait, resolved by 1e-4 s); 1 mm of stretch per "
          "200 N, a visibly compliant leg (Sec. 4.4.1)", check=positive),
    Param("B", 3.0e3, "N s/m", "wire damping. 3e3 N s/m gives 2.7 N m s/rad per wire at the "
          "joint: damping ratio ~0.3 (ankle) to ~0.9 (knee) of the muscle-joint modes",
          check=nonnegative),
    Param("q_zero", [0.0, 0.0], "rad", "joint angles at which a wire wound in by x = 0 is just "
          "taut (dx = x - a.(q - q_zero)); set it to the initial pose to start the motors near "
          "x = 0", kind="vector"),
    Param("hip", False, "", "stance only: add the hip pair e1/f1 (#1) and the hip-knee "
          "biarticular pair e3/f3 (#3) after the other wires (T[3] = T1, T[4] = T3; moment "
          "arms r_j (1, 1) and r_j (1, 2) in [theta3, theta2], see hip_arm_signs)",
          kind="bool"),
    Param("extensor_sign", 1, "", "+1: an extensor pulls toward +q (Eq. 3.1, T = (e-f) r_j); "
          "-1: toward -q (the reading of Eq. 3.35-3.42 that gives the extensor the negative "
          "T). The unilateral e5 always has T5 = e5 r_j >= 0 (Eq. 3.43)", kind="int",
          check=lambda v: None if v in (-1, 1) else "must be +1 or -1"),
)


def _check_q_zero(blk):
    if blk.q_zero.size != 2:
        raise BlockError("q_zero must have 2 elements [fixed joint, knee]", "q_zero")


class _Wires(KernelStateBlock, Block):
    """Common to the muscle blocks: the leg's wire layout (names, moment-arm signs)."""

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        _check_q_zero(self)
        self.names, self.S, self.src, self.side = wire_layout(self.leg, self.bi,
                                                              self.extensor_sign, self.hip)
        self.n_wires = len(self.names)


class MuscleReference(_Wires):
    r"""Muscle torques -> wire tensions -> wire displacement references (Eq. 3.35-3.46).

    Inputs T (3: [T_fixed_mono, T_knee_mono, T_bi] from the allocation; 5 with ``hip``:
    [T4, T2, T5, T1, T3]), q_ref, qd_ref (2);
    outputs x_ref, v_ref (the motors' position references and their rates) and f_ref (the
    target tensions), one element per wire (``wire_layout``).

    **Tensions** (tension-only reading of Eq. 3.35-3.43). With T = (e - f) r_j (Eq. 3.1) and
    wires that only pull::

        e = max(T, 0)/r_j + f_pre,   f = max(-T, 0)/r_j + f_pre         (pairs)
        e5 = T5/r_j + f_pre,  T5 >= 0                                   (stance bi, Eq. 3.43)

    Eq. 3.35-3.42 as printed put T/r_j on the extensor when T < 0 and on the flexor when
    T >= 0: a negative (pushing) extensor force, and a flexor that adds a positive T although
    it enters 3.1 with a minus sign. The reading above gives the same (e - f) r_j = T with
    both tensions >= 0 and the thesis' choice of which wire is stretched by the sign of T.
    Two further steps keep tau = [T0 + T2, T1 + T2] exact for any input:
    if the stance T5 < 0 (e5 cannot push), Eq. 3.23 is applied here (T0 += T5, T1 += T5,
    T5 = 0; with ``bi=False`` T2 is always folded into the monoarticular torques this way),
    and the pretension of the unilateral e5, which adds r_j f_pre to both joints, is taken off
    both monoarticular torques before the split (the pairs' pretensions cancel by
    themselves). ``f_pre = 0`` is the thesis.

    **Displacements** (Eq. 3.44-3.46). Each wire's stretch dx obeys the muscle model
    m dx'' + B dx' + K dx = f_ref (Eq. 3.44), discretised exactly (ZOH of f_ref over the sample)
    with state (dx, dx'); the references are

        x_ref = a_w . (q_ref - q_zero) + dx,     v_ref = a_w . qd_ref + dx'

    If the motor holds x = x_ref and the joints follow q_ref, the wire force
    K dx + B dx' = f_ref - m dx'' (``muscle_force``), i.e. f_ref through the low-pass
    (K + B s)/(m s^2 + B s + K), flat to ~B/m; statically exactly f_ref.
    With ``steady_start`` the filter starts at rest at dx = f_ref(0)/K (no start-up transient,
    the "initialization problem" of Sec. 4.3.1); otherwise at dx = 0.

    Direct feedthrough from q_ref, qd_ref, T (f_ref): kind "function"; the filter state is
    advanced in ``update``.

    Kernel (``reference_outputs``/``reference_update``, one pair of functions for every leg,
    ``bi``, ``hip``, ``extensor_sign`` and the co-contraction variant): p holds the flags,
    the filter constants and, per wire, its moment arm, which (processed) torque it serves
    and how (extensor, flexor, unilateral), and whether it takes the co-contraction tension
    (``R_*``, ``RW_*`` in ``muscle_kernels``); s = [first, dx_0 .. dx_{n-1}, dx'_0 .. dx'_{n-1}].
    """

    type_name = "muscle_reference"
    kind = "function"
    in_ports = (
        Port("T", 3, "N m", "muscle torques [T_fixed_mono, T_knee_mono, T_bi]"),
        Port("q_ref", 2, "rad", "reference joint angles [fixed joint, knee]"),
        Port("qd_ref", 2, "rad/s", "reference joint rates"),
    )
    out_ports = (
        Port("x_ref", "n_wires", "m", "wire displacement references (motor output positions)"),
        Port("v_ref", "n_wires", "m/s", "their rates"),
        Port("f_ref", "n_wires", "N", "target wire tensions"),
    )
    params = _COMMON + (
        Param("m", 0.5, "kg", "muscle mass of Eq. 3.44, used only in this reference filter: "
              "it sets the force-tracking bandwidth B/m = 6000 rad/s (0.6 rad per 1e-4 s "
              "sample, resolved) and keeps x_ref smooth", check=positive),
        Param("f_pre", 5.0, "N", "pretension of every wire. 5 N keeps each antagonist taut "
              "(no slack wire, stiffness on both sides of every joint) for 3% of the ~150 N "
              "wire force of an RE40 at 5 A on a 1 mm/rad drive; 0 follows the thesis",
              check=nonnegative),
        Param("steady_start", True, "", "start the filter at the steady state of the first "
              "input", kind="bool"),
    )

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        if self.hip:
            self.in_ports = (Port("T", 5, "N m", "muscle torques [T4, T2, T5, T1, T3]"),) \
                + self.in_ports[1:]

    def setup(self) -> None:
        K, B, m, dt = self.K, self.B, self.m, self.dt
        A = np.array([[0.0, 1.0], [-K / m, -B / m]])
        Bm = np.array([[0.0], [1.0 / m]])
        Phi, Gam = zoh(A, Bm, dt)
        self.Phi, self.Gam = Phi, Gam
        # every wire runs the same filter: (dx, dx')_{k+1} = Phi (dx, dx')_k + Gam f_k
        (self._p00, self._p01, self._p10, self._p11, self._g0, self._g1) = (
            float(Phi[0, 0]), float(Phi[0, 1]), float(Phi[1, 0]), float(Phi[1, 1]),
            float(Gam[0, 0]), float(Gam[1, 0]))
        self._A = self.r_j * self.S                        # moment arms a_w (rows)
        self._qz0, self._qz1 = float(self.q_zero[0]), float(self.q_zero[1])
        # pretension torque of the wires that are not in antagonistic pairs (stance e5)
        unpaired = self.leg == "stance" and self.bi
        self._pre_tau = self.r_j * self.f_pre if unpaired else 0.0
        self._unilateral = unpaired
        self._inv_r = 1.0 / self.r_j

    def _wire_roles(self) -> list[tuple[int, int]]:
        """Per wire: (which processed torque it serves: index into ``reference_torques``'s
        tuple, how: +1 extensor, -1 flexor, 0 the unilateral e5)."""
        roles: list[tuple[int, int]] = [(0, 0)] * self.n_wires
        pairs = [(R_T0, 0), (R_T1, 2)]
        if self.bi and not self._unilateral:
            pairs.append((R_T2M, 4))                        # swing e3 f3
        if self.hip:                                        # e1 f1 e3 f3 after the others
            k = 5 if self.bi else 4
            pairs += [(R_T3, k), (R_T4, k + 2)]
        for j, w in pairs:
            roles[w] = (j, 1)
            roles[w + 1] = (j, -1)
        if self.bi and self._unilateral:
            roles[4] = (R_T2, 0)                            # stance e5
        return roles

    def cocontraction_mask(self) -> np.ndarray | None:
        """The wires the co-contraction input adds to (None: no such input; see
        muscle_reference_cc)."""
        return None

    def pack(self):
        mask = self.cocontraction_mask()
        p = [float(self.n_wires), 5.0 if self.hip else 3.0, 1.0 if self.bi else 0.0,
             1.0 if self._unilateral else 0.0, 1.0 if self.hip else 0.0,
             1.0 if self.extensor_sign < 0 else 0.0, 1.0 if self.steady_start else 0.0,
             0.0 if mask is None else 1.0,
             float(self._pre_tau), float(self._inv_r), float(self.f_pre), float(self.K),
             self._qz0, self._qz1, self._p00, self._p01, self._p10, self._p11, self._g0,
             self._g1]
        assert len(p) == R_WIRES
        for w, (j, how) in enumerate(self._wire_roles()):
            p += [float(self._A[w, 0]), float(self._A[w, 1]), float(j), float(how),
                  0.0 if mask is None else float(mask[w])]
        s = [1.0] + [0.0] * (2 * self.n_wires)             # first, dx_w, dx'_w
        return p, s

    def tensions(self, T, *extra) -> np.ndarray:
        """Target tensions f_ref for muscle torques T (3, or 5 with ``hip``), in wire order:
        the kernel's own functions (``extra``: the further inputs they read, e.g. c)."""
        p, _s = self.arrays()
        nT = int(p[R_NT])
        ex = np.asarray(extra, float).reshape(-1)
        u = np.zeros(nT + 5 + ex.size)             # (a missing c reads 0)
        u[:nT] = np.asarray(T, float)[:nT]
        u[nT + 4:nT + 4 + ex.size] = ex
        tv = reference_torques(p, u)
        cc = reference_cc(p, u)
        return np.array([reference_tension(p, tv, w, cc) for w in range(self.n_wires)])

    KERNEL = Kernel(reference_outputs, reference_update)


class MuscleForce(_Wires):
    r"""Wire tensions and joint torques from the motor positions and the joint motion
    (Eq. 3.1-3.3, 3.34, 3.45-3.46).

    Inputs x, v (n_wires: the motors' output positions/velocities, muxed in wire order), q, qd
    (2: the plant's joint angles/rates). Per wire (moment arms a_w = r_j s_w, see the module
    docstring)::

        dx  = x - a_w . (q - q_zero),   dx' = v - a_w . qd
        f   = max(0, K dx + B dx')          (a wire only pulls)
        tau = sum_w a_w f_w                 (Eq. 3.1-3.3)
        load = -f                           (the tension pulls the wire back out of the motor)

    ``load`` feeds the motors' ``load`` inputs (dc_motor: tau_ex = ratio*load, so a motor with
    ratio r_p/N feels -f r_p/N). The muscle's mass of Eq. 3.34 is not a state here: the wire is
    a massless Kelvin-Voigt element (its mass would add m r_j^2 ~ 5e-4 kg m^2 to the joint, far
    below the leg's inertia); m only shapes the reference (``muscle_reference``). The thesis'
    output-angle calculation (Eq. 3.50-3.55) is what this block and the leg dynamics do
    together: for engaged wires the passive joint stiffness is -dtau/dq = K r_j^2 S^T S
    (knee and ankle coupled through the biarticular wire) and the damping B r_j^2 S^T S.
    tau is the negative gradient of the elastic energy sum K/2 max(dx, 0)^2 (B = 0), and
    load is its negative gradient in x: the two are consistent by virtual work.

    Stance hip wires (``hip``: e1 f1 e3 f3, the last four). Their far ends sit on the pelvis,
    which the model does not hold: it is massless and free to rotate by beta, so the hip wires
    can put no net torque on it, sum_w hb_w f_w = 0 (hb = +1 for e1, e3, -1 for f1, f3). Their
    stretch is dx_w = x_w - a_w . (q - q_zero) + r_j hb_w beta. With damping (B > 0) beta is a
    state: each tick the balance is solved exactly for beta' (``pelvis_balance``; the sum is
    monotone in beta'), and ``update`` advances beta by beta' dt (relaxation time B/K = 15 ms,
    150 ticks); with B = 0 the balance is solved for beta itself. The pair therefore puts only
    a knee torque on the leg and nothing can prop the leg against a fixed pelvis.

    Kernel (``force_outputs``/``force_update``, one pair of functions for every leg, ``bi``
    and ``hip``): p holds n, the number of wires before the hip wires, the flags, K, B, q_zero,
    r_j, dt, the hip wires' signs hb and the moment arms a_w (``F_*`` in ``muscle_kernels``);
    s = [beta, beta'] with ``hip``, empty without.
    """

    type_name = "muscle_force"
    kind = "function"
    in_ports = (
        Port("x", "n_wires", "m", "wire positions (motor outputs), wire order"),
        Port("v", "n_wires", "m/s", "wire velocities"),
        Port("q", 2, "rad", "joint angles [fixed joint, knee]"),
        Port("qd", 2, "rad/s", "joint rates"),
    )
    out_ports = (
        Port("f", "n_wires", "N", "wire tensions (>= 0)"),
        Port("tau", 2, "N m", "joint torques from the wires [fixed joint, knee]"),
        Port("load", "n_wires", "N", "force of each wire on its motor's output (= -f)"),
    )
    params = _COMMON

    def setup(self) -> None:
        # stance hip wires e1 f1 e3 f3 (``hip``): their signs on the free pelvis angle beta
        n0 = self.n_wires - 4 if self.hip else self.n_wires
        self._n0 = n0
        self._hb = tuple(float(v) for v in self.side[n0:]) if self.hip else ()
        self._A = self.r_j * self.S                        # moment arms a_w (rows)
        self._qz0, self._qz1 = float(self.q_zero[0]), float(self.q_zero[1])

    def pack(self):
        hb = list(self._hb) if self.hip else [0.0] * 4
        p = [float(self.n_wires), float(self._n0), 1.0 if self.hip else 0.0, float(self.K),
             float(self.B), self._qz0, self._qz1, float(self.r_j), float(self.dt)] + hb
        assert len(p) == F_A
        for w in range(self.n_wires):
            p += [float(self._A[w, 0]), float(self._A[w, 1])]
        s = [0.0, 0.0] if self.hip else []                 # beta, beta'
        return p, s

    @property
    def pelvis_angle(self) -> float:
        """beta: the free pelvis' rotation (rad) that balances the hip wires (``hip``)."""
        return float(self.state[F_BETA]) if self.hip else 0.0

    KERNEL = Kernel(force_outputs, force_update)

