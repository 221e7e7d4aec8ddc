"""The layouts of a compiled FMU block's parameter array ``p`` and state array ``s``
(:mod:`.compiled` fills them, :mod:`.nbcalls` reads them; nbcalls keeps the same numbers as
its own constants, so that an edit there is a new compile, and checks them against these when
imported)."""

P_NAMES = ("version", "set", "step", "get", "instance", "in_vr", "out_vr", "in_buf",
           "out_buf", "nvr_in", "n_in", "nvr_out", "n_out", "dt", "noset", "ev", "term",
           "early", "last")
(VERSION, F_SET, F_STEP, F_GET, INST, IN_VR, OUT_VR, IN_BUF, OUT_BUF, NVR_IN, N_IN, NVR_OUT,
 N_OUT, DT, NOSET, EV, TERM, EARLY, LAST) = range(19)
S_NAMES = ("needs_python", "code", "stepped")
NEEDS_PY, CODE, STEPPED = range(3)
SET, STEP, GET, NONFINITE = 1, 2, 3, 4  # stages of an escape code (16 * stage + status)
EXACT = 2 ** 53  # integers below this are exact as doubles
