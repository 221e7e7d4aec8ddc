"""Figures of the reproduction report (matplotlib, Agg backend), modelled on the thesis'.

Every function takes data (traces as DataFrames, polygons as arrays) and a PNG path, writes
the figure and returns the path. No simulation happens here.
"""
from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from legcosim.blocks.leg.kinematics import L1, L2  # noqa: E402

FAIL_TOL = 0.01   # default band; the report passes the diagrams' failure.tol


def _save(fig, path):
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
    return path


def _label(run) -> str:
    s = f"F = {run['F']:g} N"
    if run["status"] != "ok":
        s += f" (fails {run['failed_at']:.2f} s)"
    return s


def hip_xz(panels, path, title, dev_range_mm=60.0, fail_tol=FAIL_TOL):
    """Hip x and z of several runs, one column per model (Fig. 4.6/4.7, 4.10/4.11, 4.12-4.14).

    ``panels`` is a list of (column title, [run, ...]) with run = dict(F, status, failed_at,
    traces). Top row: hip x with the reference; middle: hip z; bottom: the deviation from the
    reference in mm (x dotted, z solid, the Euclidean |hip - ref| that the failure criterion
    judges thin) with the failure band +-``fail_tol`` (the deviation of a collapsing leg leaves
    the axes: ``dev_range_mm`` bounds it).
    """
    ncol = len(panels)
    fig, axes = plt.subplots(3, ncol, figsize=(5.2 * ncol, 8.0), sharex=True, squeeze=False)
    for c, (name, runs) in enumerate(panels):
        ax_x, ax_z, ax_d = axes[0, c], axes[1, c], axes[2, c]
        ref = runs[0]["traces"]
        ax_x.plot(ref["time"], ref["ref.x"], "k--", lw=1.0, label="reference")
        ax_z.plot(ref["time"], ref["ref.z"], "k--", lw=1.0, label="reference")
        for r in runs:
            tr = r["traces"]
            lab = _label(r)
            ax_x.plot(tr["time"], tr["hip.x"], lw=1.3, label=lab)
            ax_z.plot(tr["time"], tr["hip.z"], lw=1.3, label=lab)
            ax_d.plot(tr["time"], 1e3 * (tr["hip.x"] - tr["ref.x"]), lw=1.1, ls=":",
                      color=ax_x.lines[-1].get_color())
            ax_d.plot(tr["time"], 1e3 * (tr["hip.z"] - tr["ref.z"]), lw=1.3,
                      color=ax_x.lines[-1].get_color())
            ax_d.plot(tr["time"], 1e3 * np.hypot(tr["hip.x"] - tr["ref.x"],
                                                 tr["hip.z"] - tr["ref.z"]),
                      lw=0.7, color=ax_x.lines[-1].get_color())
        zr = float(ref["ref.z"].mean())
        ax_z.set_ylim(zr - 0.05, zr + 0.02)
        xr = ref["ref.x"]
        ax_x.set_ylim(float(xr.min()) - 0.05, float(xr.max()) + 0.03)
        ax_d.axhspan(-1e3 * fail_tol, 1e3 * fail_tol, color="0.9", zorder=0)
        ax_d.set_ylim(-dev_range_mm, 0.4 * dev_range_mm)
        ax_x.set_title(name)
        ax_x.set_ylabel("hip x [m]")
        ax_z.set_ylabel("hip z [m]")
        ax_d.set_ylabel("deviation [mm]\n(solid z, dotted x, thin |p|)")
        ax_d.set_xlabel("time [s]")
        for ax in (ax_x, ax_z, ax_d):
            ax.grid(True, alpha=0.3)
            ax.axvline(0.3, color="0.6", lw=0.8)
        ax_z.legend(fontsize=7, loc="lower left")
    fig.suptitle(title)
    return _save(fig, path)


def stick_figures(runs, path, title, l1=L1, l2=L2, every=0.05):
    """Hip x/z (top) and the stance leg's posture every ``every`` s (bottom) for each run
    (Fig. 4.8/4.9). Posture from the plant angles: ankle (0, 0), knee l2 e(theta3), hip."""
    n = len(runs)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.0), squeeze=False,
                             gridspec_kw=dict(height_ratios=[1, 1.4]))
    for c, r in enumerate(runs):
        tr = r["traces"]
        ax = axes[0, c]
        ax.plot(tr["time"], tr["ref.x"], "k--", lw=0.9)
        ax.plot(tr["time"], tr["ref.z"], "k--", lw=0.9, label="reference")
        ax.plot(tr["time"], tr["hip.x"], lw=1.3, label="hip x")
        ax.plot(tr["time"], tr["hip.z"], lw=1.3, label="hip z")
        ax.set_ylim(-0.15, 0.45)
        ax.axvline(0.3, color="0.6", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[m]")
        ax.set_title(_label(r))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        ax2 = axes[1, c]
        t = tr["time"].to_numpy()
        q0 = tr["plant_st.q[0]"].to_numpy()
        q1 = tr["plant_st.q[1]"].to_numpy()
        cmap = plt.get_cmap("viridis")
        T = t[-1] if t[-1] > 0 else 1.0
        for tk in np.arange(0.0, t[-1] + 1e-9, every):
            k = min(int(np.searchsorted(t, tk - 1e-9)), len(t) - 1)
            kx, kz = l2 * math.cos(q0[k]), l2 * math.sin(q0[k])
            hx, hz = kx + l1 * math.cos(q0[k] + q1[k]), kz + l1 * math.sin(q0[k] + q1[k])
            ax2.plot([0.0, kx, hx], [0.0, kz, hz], "-o", ms=2.5, lw=1.2,
                     color=cmap(t[k] / T))
        ax2.plot(tr["ref.x"], tr["ref.z"], "k--", lw=0.8, label="hip reference")
        ax2.axhline(0.0, color="k", lw=0.8)
        ax2.set_aspect("equal")
        ax2.set_xlim(-0.45, 0.45)
        ax2.set_ylim(-0.45, 0.45)
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("z [m]")
        ax2.grid(True, alpha=0.3)
        ax2.set_title(f"stance leg every {every:g} s (colour: time 0..{T:g} s)", fontsize=9)
    fig.suptitle(title)
    return _save(fig, path)


def joint_torques(cases, path, title):
    """Stance joint torque demand tau_st = inverse dynamics + load feed-forward (Fig. 4.5) and
    the muscle torques the allocation commands, one column per case.

    ``cases``: list of (name, conventional run, muscle run, limits dict(tau_conv, T_muscle))."""
    n = len(cases)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 6.5), sharex=True, squeeze=False)
    for c, (name, conv, mus, lim) in enumerate(cases):
        tr = conv["traces"]
        ax = axes[0, c]
        ax.plot(tr["time"], tr["tau_st.y[0]"], label=r"$\tau_3$ ankle")
        ax.plot(tr["time"], tr["tau_st.y[1]"], label=r"$\tau_2$ knee")
        for s in (1, -1):
            ax.axhline(s * lim["tau_conv"], color="r", lw=0.8, ls="--")
        ax.set_title(f"{name}: joint torques, {_label(conv)}")
        ax.set_ylabel("[N m]")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
        ax = axes[1, c]
        tm = mus["traces"]
        for i, lab in enumerate(("T4 (ankle mono)", "T2 (knee mono)", "T5 (biarticular e5)",
                                 "T1 (hip mono)", "T3 (hip-knee bi, = -T1)")):
            col = f"alloc_st.T[{i}]"
            if col in tm.columns:
                ax.plot(tm["time"], tm[col], label=lab)
        for s in (1, -1):
            ax.axhline(s * lim["T_muscle"], color="r", lw=0.8, ls="--")
        ax.set_title(f"{name}: muscle torques (allocation), {_label(mus)}")
        ax.set_ylabel("[N m]")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path)


def polytopes(postures, path, title, l1=L1, l2=L2):
    """End-point force polytopes at several postures (Fig. 2.7/2.8), in force space.

    ``postures``: list of dict(q, label, polys, vertical_max) with polys a list of (vertices
    [N], style dict, legend label). With a nearly straight knee the sets are long slivers
    along the leg, so each panel is zoomed on the origin (equal axes, +-1.4 x the largest
    upward force): the black arrow is the upward hip force that carries the load, the magenta
    arrow the load. The inset shows the posture (ankle at the origin)."""
    n = len(postures)
    fig, axes = plt.subplots(1, n, figsize=(4.4 * n, 5.0), squeeze=False)
    for c, ps in enumerate(postures):
        ax = axes[0, c]
        R = 1.4 * min(max(ps["vertical_max_all"]), 400.0)
        for V, style, lab in ps["polys"]:
            P = np.vstack([V, V[:1]])
            ax.plot(P[:, 0], P[:, 1], label=lab, **style)
        ax.annotate("", xy=(0.0, ps["vertical_max"]), xytext=(0.0, 0.0),
                    arrowprops=dict(arrowstyle="->", color="k", lw=1.4))
        ax.annotate("load", xy=(0.0, -0.35 * R), xytext=(0.0, -0.05 * R), ha="center",
                    va="top", fontsize=8, color="m",
                    arrowprops=dict(arrowstyle="->", color="m", lw=1.4))
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.axvline(0.0, color="0.5", lw=0.6)
        ax.set_aspect("equal")
        ax.set_xlim(-R, R)
        ax.set_ylim(-R, R)
        ax.set_title(ps["label"], fontsize=9)
        ax.set_xlabel("hip force Fx [N]")
        if c == 0:
            ax.set_ylabel("hip force Fz [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6.5, loc="lower right")
        ins = ax.inset_axes([0.02, 0.62, 0.3, 0.36])
        q0, q1 = ps["q"]
        kx, kz = l2 * math.cos(q0), l2 * math.sin(q0)
        hx, hz = kx + l1 * math.cos(q0 + q1), kz + l1 * math.sin(q0 + q1)
        ins.plot([0, kx, hx], [0, kz, hz], "-o", color="0.3", lw=2, ms=3)
        ins.axhline(0.0, color="k", lw=0.6)
        ins.set_xlim(-0.2, 0.2)
        ins.set_ylim(-0.02, 0.42)
        ins.set_aspect("equal")
        ins.set_xticks([])
        ins.set_yticks([])
    fig.suptitle(title)
    return _save(fig, path)


def torque_sets(polys, path, title):
    """The joint-torque sets themselves: list of (vertices, style, label)."""
    fig, ax = plt.subplots(figsize=(5.8, 5.6))
    for V, style, lab in polys:
        P = np.vstack([V, V[:1]])
        ax.plot(P[:, 0], P[:, 1], label=lab, **style)
    ax.axhline(0, color="k", lw=0.6)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_aspect("equal")
    ax.set_xlabel(r"ankle torque $\tau_3$ [N m]")
    ax.set_ylabel(r"knee torque $\tau_2$ [N m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


def capacity(curves, thresholds, path, title):
    """Static vertical load capacity along the step: ``curves`` list of (label, t, F_ideal,
    F_alloc); ``thresholds`` {label: measured threshold} drawn as horizontal lines."""
    fig, ax = plt.subplots(figsize=(8.0, 4.6))
    for label, t, Fi, Fa in curves:
        line, = ax.plot(t, Fa, lw=1.5, label=f"{label}: allocation, unclipped")
        ax.plot(t, Fi, lw=1.0, ls="--", color=line.get_color(),
                label=f"{label}: polytope (any allocation)")
        thr = thresholds.get(label)
        if thr is not None:
            ax.axhline(thr, lw=0.8, ls=":", color=line.get_color())
    ax.set_ylim(0, 160)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("largest static vertical load [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)


def hip_pair_capacity(rows, path, title, thesis, band, diagrams_fraction):
    """Muscle thresholds against the #1/#3 capacity: ``rows`` as ``limits.sweep_rows`` (the
    fraction of tau_max, the thresholds per model, where each point comes from); ``thesis``
    {model: N} and the Case2 ``band`` drawn as lines, the diagrams' capacity marked."""
    fig, ax = plt.subplots(figsize=(7.6, 4.6))
    ax.axhspan(band[0], band[1], color="tab:red", alpha=0.10,
               label=f"Case2 within 10 % of the thesis ({band[0]:g}-{band[1]:g} N)")
    for model, color, name in (("case1_muscle", "tab:blue", "Case1"),
                               ("case2_muscle", "tab:red", "Case2")):
        pts = [(r["tau_max_fraction"], r["thresholds"].get(model)) for r in rows
               if r["thresholds"].get(model) is not None]
        if not pts:
            continue
        x, y = zip(*pts)
        ax.plot(x, y, "o-", color=color, lw=1.5, ms=4, label=f"{name} muscle, measured")
        ax.axhline(thesis[model], color=color, lw=0.9, ls="--",
                   label=f"thesis {name}: {thesis[model]:g} N")
        for r in rows:
            v = r["thresholds"].get(model)
            if r["source"] == "no_hip_pairs" and v is not None and name == "Case2":
                ax.annotate("0: #1/#3 removed (no_hip_pairs)", (r["tau_max_fraction"], v),
                            fontsize=7, textcoords="offset points", xytext=(6, -10))
    ax.axvline(diagrams_fraction, color="k", lw=0.8, ls=":")
    ax.annotate("the diagrams: as #2/#4/#5", (diagrams_fraction, 0.97),
                xycoords=("data", "axes fraction"), fontsize=7, ha="right", va="top",
                textcoords="offset points", xytext=(-4, 0))
    ax.set_xlim(-0.02, max(0.7, diagrams_fraction + 0.03))
    ys = [v for r in rows for v in r["thresholds"].values() if v is not None]
    ys += list(band) + [thesis[m] for m in ("case1_muscle", "case2_muscle")]
    ax.set_ylim(10 * (min(ys) // 10) - 5, 10 * (max(ys) // 10) + 15)
    ax.set_xlabel("capacity of #1/#3 (maximum joint torque) [tau_max of a conventional joint]")
    ax.set_ylabel("largest force that passes [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="lower right", framealpha=0.95)
    ax.set_title(title, fontsize=10)
    return _save(fig, path)
