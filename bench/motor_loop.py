"""Benchmark: a DC motor position loop (Table 4.2 motor, PD on the angle, +-24 V saturation,
3-state motor model), base step 1e-4 s, 1 s simulated.
The PD's derivative is filtered (Tf = 0.2 ms) so that both tools run the same continuous loop.

    reference step (0 -> 1 rad at 0.1 s) -> sum(+-) -> pid (PD) -> saturation(+-24 V)
        -> state_space (theta, omega, i; Eq. 3.47, exact ZOH) -> theta fed back

Prints the wall time and the real-time factor (simulated s per wall s). The loop runs
compiled (``--engine python`` for the interpreted one); the first run compiles it into an empty
cache folder (``compile_s``, ``first_run_wall_s``), the timed runs (best of ``--repeat``) use the
cache. ``--json`` prints
{"wall_s", "realtime_factor", "pathsim_wall_s", ...} instead. When PathSim is installed (the
``bench`` extra) the same loop also runs in PathSim (fixed-step RK4 at the same step, its PID
with a derivative filter) in the same process, and the ratio of the wall times is reported.
``--motor dc_motor`` uses the ``dc_motor`` block in voltage mode as the plant instead (it adds
the 5 A drive limit, so the response differs once the current limits); ``--motor fmu`` the
same motor as the C FMU of ``fmus/dc_motor`` (``--fmi 2`` or ``3``), called from the compiled
loop through its C function pointers.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir))
from _report import report  # noqa: E402 - bench/, beside this file

# Table 4.2 (Maxon RE40)
J, b, Kt, Ke, L, R = 1.34e-5, 3.5077e-6, 0.0302, 0.0302, 0.08e-3, 0.316
V_MAX = 24.0
# PD on the angle, voltage output. With V -> theta ~ Km / (s (tm s + 1)), Km = 33 rad/s/V,
# tm = J R / (Kt Ke) = 4.6 ms: Kp = 10 V/rad, Kd = 0.02 V s/rad give wn ~ 270 rad/s,
# zeta ~ 0.7 in the linear range; the 1 rad step saturates the voltage at first.
KP, KD = 10.0, 0.02
TF = 2e-4  # derivative filter Kd s / (Tf s + 1), the same in both tools (PathSim: f_max = 1/Tf)
STEP, T0 = 1.0, 0.1


def motor_abc():
    A = [[0.0, 1.0, 0.0], [0.0, -b / J, Kt / J], [0.0, -Ke / L, -R / L]]
    B = [[0.0], [0.0], [1.0 / L]]
    C = [[1.0, 0.0, 0.0]]
    return A, B, C


def dc_motor_fmu(fmi_version: int, out_dir: str) -> str:
    """The voltage-mode FMU of ``fmus/dc_motor`` (``dc_motor_voltage``) built into
    ``out_dir``, with one change: its angle ``x`` does not declare that its initial value
    reads ``ref``. (The shipped FMU declares it for every variant, so ``ref`` is a direct input
    at t = 0; here ``ref`` is the voltage from the PD of the fed-back angle, which would make
    the loop algebraic. The voltage variant starts at x0 = 0 anyway; the C code is the same.)"""
    import shutil
    from pathlib import Path

    import yaml

    from legcosim.runner.fmu.make import build as fmubuild

    src = Path(out_dir) / "src" / "dc_motor"
    if not src.is_dir():
        shutil.copytree(fmubuild.FMUS_DIR / "dc_motor", src)
        spec = yaml.safe_load((src / "fmu.yaml").read_text())
        spec["initialDependencies"]["x"] = [d for d in spec["initialDependencies"]["x"]
                                            if d != "ref"]
        (src / "fmu.yaml").write_text(yaml.safe_dump(spec))
    return str(fmubuild.build_fmu(src, out_dir, fmi_version, "dc_motor_voltage"))


def run_legcosim(step: float, t_end: float, motor: str = "state_space",
                 engine: str = "compiled", fmu_path: str | None = None):
    from legcosim.blocks.generic import PID, Saturation, StateSpace, Step, Sum
    from legcosim.runner.engine.master import System

    s = System(step=step)
    s.add("ref", Step(t0=T0, before=0.0, after=STEP))
    s.add("err", Sum(signs="+-"))
    s.add("pd", PID(Kp=KP, Kd=KD, Tf=TF))
    s.add("sat", Saturation(lower=-V_MAX, upper=V_MAX))
    if motor == "dc_motor":
        from legcosim.blocks.leg.motor import DCMotor
        from legcosim.blocks.generic import Constant
        s.add("motor", DCMotor(mode="voltage"))
        s.add("noload", Constant(value=0.0))
        s.connect("sat.y", "motor.ref")
        s.connect("noload.y", "motor.load")
        theta = "motor.x"
    elif motor == "fmu":
        from legcosim.blocks.generic import Constant
        from legcosim.runner.fmu import FMUBlock
        s.add("motor", FMUBlock(path=fmu_path, mode="voltage"))
        s.add("noload", Constant(value=0.0))
        s.connect("sat.y", "motor.ref")
        s.connect("noload.y", "motor.load")
        theta = "motor.x"
    else:
        A, B, C = motor_abc()
        s.add("motor", StateSpace(A=A, B=B, C=C))
        s.connect("sat.y", "motor.u")
        theta = "motor.y"
    s.connect("ref.y", "err.u1")
    s.connect(theta, "err.u2")
    s.connect("err.y", "pd.e")
    s.connect("pd.u", "sat.u")
    s.compile()
    t0 = time.perf_counter()
    res = s.run(t_end=t_end, log=[theta.split("[")[0], "sat.y"], engine=engine)
    wall = time.perf_counter() - t0
    if not res.ok:
        raise RuntimeError(f"legcosim run failed: {res.reason}")
    tr = res.traces
    cols = [c for c in tr.columns if c != "time"]
    th_col = next(c for c in cols if c.startswith("motor."))
    return wall, res.wall_s, tr["time"].to_numpy(), tr[th_col].to_numpy(), res.info


def run_pathsim(step: float, t_end: float):
    try:
        import pathsim  # noqa: F401
    except ImportError:
        return None
    from pathsim import Connection, Simulation
    from pathsim.blocks import PID, Adder, Clip, Scope, StateSpace, StepSource
    from pathsim.solvers import RK4

    A, B, C = motor_abc()
    ref = StepSource(amplitude=STEP, tau=T0)
    err = Adder("+-")
    pd = PID(Kp=KP, Ki=0.0, Kd=KD, f_max=1.0 / TF)
    sat = Clip(min_val=-V_MAX, max_val=V_MAX)
    mot = StateSpace(A=np.array(A), B=np.array(B), C=np.array(C), D=np.zeros((1, 1)))
    sco = Scope()
    blocks = [ref, err, pd, sat, mot, sco]
    conns = [Connection(ref, err[0]), Connection(mot, err[1], sco), Connection(err, pd),
             Connection(pd, sat), Connection(sat, mot)]
    sim = Simulation(blocks, conns, dt=step, Solver=RK4, log=False)
    t0 = time.perf_counter()
    sim.run(duration=t_end, adaptive=False)
    wall = time.perf_counter() - t0
    t, y = sco.read()
    return wall, np.asarray(t), np.asarray(y).reshape(-1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--t-end", type=float, default=1.0, help="simulated time, s (default 1)")
    ap.add_argument("--step", type=float, default=1e-4, help="base step, s (default 1e-4)")
    ap.add_argument("--motor", choices=("state_space", "dc_motor", "fmu"), default="state_space",
                    help="plant block (default: generic state_space; fmu: the dc_motor FMU)")
    ap.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                    help="FMI version of the FMU for --motor fmu (default 2)")
    ap.add_argument("--no-pathsim", action="store_true", help="skip the PathSim comparison")
    ap.add_argument("--engine", choices=("compiled", "python", "auto"), default="compiled",
                    help="legcosim's step loop (default: compiled)")
    ap.add_argument("--repeat", type=int, default=3, help="best of N legcosim runs (default 3)")
    args = ap.parse_args(argv)

    first_wall, compile_s = None, 0.0
    import tempfile

    fmu_dir = tempfile.TemporaryDirectory(prefix="motor_loop_fmu_")
    fmu_path = dc_motor_fmu(args.fmi, fmu_dir.name) if args.motor == "fmu" else None
    if args.engine == "compiled":
        # the first run of this loop on this machine: compile into an empty cache folder
        with tempfile.TemporaryDirectory() as d:
            old = os.environ.get("LEGCOSIM_CACHE_DIR")
            os.environ["LEGCOSIM_CACHE_DIR"] = d
            try:
                first_wall, _, _, _, info = run_legcosim(args.step, args.t_end, args.motor,
                                                         "compiled", fmu_path)
                compile_s = info["compile_s"]
            finally:
                if old is None:
                    del os.environ["LEGCOSIM_CACHE_DIR"]
                else:
                    os.environ["LEGCOSIM_CACHE_DIR"] = old
    runs = [run_legcosim(args.step, args.t_end, args.motor, args.engine, fmu_path)
            for _ in range(max(1, args.repeat))]
    fmu_dir.cleanup()
    wall, engine_wall, t, th, info = min(runs, key=lambda r: r[0])
    rtf = args.t_end / wall
    out = {"wall_s": wall, "realtime_factor": rtf, "pathsim_wall_s": None,
           "engine_wall_s": engine_wall, "steps": int(round(args.t_end / args.step)),
           "step_s": args.step, "t_end": args.t_end,
           "theta_end": float(th[-1]), "overshoot": float(th.max() / STEP - 1.0),
           "motor": args.motor + (f" (FMI {args.fmi})" if args.motor == "fmu" else ""),
           "engine": info["engine"], "compile_s": compile_s,
           "first_run_wall_s": first_wall}
    ps = None if args.no_pathsim else run_pathsim(args.step, args.t_end)
    if ps is not None:
        pwall, pt, pth = ps
        out["pathsim_wall_s"] = pwall
        out["pathsim_realtime_factor"] = args.t_end / pwall
        out["speedup_vs_pathsim"] = pwall / wall
        out["pathsim_theta_end"] = float(pth[-1])
        out["max_abs_diff_rad"] = float(np.max(np.abs(np.interp(t, pt, pth) - th)))
    return report(out, args.json, TEXT)


#: the text report of main()'s result (bench/_report.py)
TEXT = (
    (None, "legcosim ({engine} loop): {steps} steps of {step_s:g} s, {t_end:g} s simulated "
           "({motor}), wall {wall_s:.4f} s (engine {engine_wall_s:.4f} s), real-time factor "
           "{realtime_factor:.1f}"),
    ("first_run_wall_s", "  first run on an empty cache: {first_run_wall_s:.2f} s, of which "
                         "compiling {compile_s:.2f} s"),
    (None, "  theta(end) = {theta_end:.6f} rad, overshoot {overshoot:.2%}"),
    ("-pathsim_wall_s", "PathSim: not installed (pip install pathsim) or skipped"),
    ("pathsim_wall_s", "PathSim (RK4, same step): wall {pathsim_wall_s:.3f} s, real-time "
                       "factor {pathsim_realtime_factor:.2f}; legcosim is "
                       "{speedup_vs_pathsim:.1f}x faster"),
    ("pathsim_wall_s", "  theta(end) = {pathsim_theta_end:.6f} rad, max |difference| "
                       "{max_abs_diff_rad:.2e} rad"),
)

if __name__ == "__main__":
    sys.exit(main())
