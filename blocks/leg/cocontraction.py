"""Co-contraction of antagonistic wires (the thesis' future work: stiffness control).

A command c >= 0 (N) adds the same tension to both wires of every antagonistic pair of a leg
(e/f of the monoarticular pairs, and of the biarticular pairs e3/f3; the stance leg's
unilateral e5 has no antagonist and is left alone, a tension on it would be a torque). The
pair's joint torque r_j (e - f) does not change; its wires are stretched further.

Implementation: ``muscle_reference_cc`` is ``muscle_reference`` with an input c added to the
target tension of every paired wire before its muscle filter (Eq. 3.44), so that x_ref and
v_ref follow consistently (statically x_ref grows by c/K on paired wires). It runs the same
kernel functions (``reference_outputs``/``reference_update``): its p has the co-contraction
flag set and a per-wire mask of the paired wires (``reference_cc``, ``reference_tension``)::

    f_ref'_w = f_ref_w + max(c, 0)     (w in a pair),      f_ref'_w = f_ref_w    (otherwise)

Joint stiffness it gives (derivation). Take a pair on one joint with moment arm r = r_j and
tensions e, f >= 0 while the motors hold their positions. A joint rotation dq shortens the
extensor's path by r dq and lengthens the flexor's, so e' = e - K r dq and f' = f + K r dq as
long as both stay >= 0, and the pair's torque is r (e' - f') = r (e - f) - 2 K r^2 dq: the
joint stiffness is

    k = -d tau/dq = 2 K r^2      for  -f/(K r) <= dq <= e/(K r)    (both wires taut)
    k = K r^2                    beyond (one wire slack; the other alone)

The band of rotation over which the pair is doubly stiff is [-f, e]/(K r), i.e. it resists a
perturbing torque up to 2 r min(e, f) at the stiffness 2 K r^2; co-contraction by c raises
min(e, f) by c, so it widens that band by 2 r c in torque. A joint spanned also by a
biarticular pair adds that pair's K r^2 S^T S term (``muscle_force``). With the project's
linear wire springs the stiffness itself does not grow with tension (it would with a
progressive, e.g. quadratic, spring): here co-contraction buys range -- no wire goes slack
under a perturbation up to 2 r (f_pre + c) -- not a steeper spring. ``tests/test_cocontraction``
checks both numbers on the ``muscle_force`` block by finite differences.

With c = 0 the block is ``muscle_reference`` exactly (a test compares the diagrams).
"""
from __future__ import annotations

import numpy as np

from ..base import Port
from .muscle import MuscleReference

__all__ = ["CoContractedReference", "paired_wires"]


def paired_wires(names) -> np.ndarray:
    """Mask of the wires that have an antagonist (e<n> with f<n>) in ``names``."""
    have = set(names)
    return np.array([(n[0] == "e" and "f" + n[1:] in have) or
                     (n[0] == "f" and "e" + n[1:] in have) for n in names])


class CoContractedReference(MuscleReference):
    """muscle_reference with co-contraction: the input c (N) is added to the target tension
    of both wires of every antagonistic pair (the joint torques are unchanged; joint stiffness
    2 K r_j^2 per pair over a perturbation band widened by 2 r_j c, see
    ``blocks/leg/cocontraction.py``). Inputs T, q_ref, qd_ref as muscle_reference, plus c."""

    type_name = "muscle_reference_cc"

    def __init__(self, name: str = "", dt: float = 1e-3, **values):
        super().__init__(name, dt, **values)
        self.in_ports = self.in_ports + (
            Port("c", 1, "N", "co-contraction tension added to both wires of each pair "
                 "(negative values count as 0)"),)
        self._mask = paired_wires(self.names).astype(float)

    def cocontraction_mask(self) -> np.ndarray:
        """f_w += max(c, 0) on the paired wires (the kernel's per-wire flag in p, RW_MASK)."""
        return self._mask
