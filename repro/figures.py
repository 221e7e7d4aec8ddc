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
#: every axes title just above its axes, where matplotlib puts it unless tick labels or an
#: axis' offset text (``1e3``) are at the top (none of these figures has one): given, the
#: title is not placed anew at each drawing, which lays out every y tick label once more
TITLE_Y = 1.0


#: the margins of the report's multi-panel figures as ``fig.tight_layout()`` finds them for
#: the report's panels: left, right, bottom, top in inches from the figure's edges (so they
#: hold for another number of columns), wspace and hspace as fractions of the mean axes width
#: and height. Set once, they cost nothing; ``tight_layout`` lays out every tick label once
#: more before the drawing does (a third of such a figure's CPU time).
#: ``tests/test_repro_figures.py`` checks them against ``tight_layout``.
LAYOUT = {
    "hip_xz": dict(left=0.9451, right=0.15, bottom=0.585, top=0.6834, wspace=0.2261,
                   hspace=0.1104),
    "stick_figures": dict(left=0.7861, right=0.26, bottom=0.4782, top=0.6834, wspace=0.1835,
                          hspace=0.2178),
    "joint_torques": dict(left=0.6561, right=0.15, bottom=0.585, top=0.6834, wspace=0.1468,
                          hspace=0.1709),
    # bottom: the figure legend below the panels (tight_layout's rect (0, 0.08, 1, 1))
    "polytopes": dict(left=0.8361, right=0.2282, bottom=1.177, top=0.6634, wspace=0.2019,
                      hspace=0.0555),
}


def _layout(fig, layout=None) -> None:
    """``layout`` (a ``LAYOUT`` entry) applied to ``fig``, or ``tight_layout`` without one."""
    if layout is None:
        fig.tight_layout()
        return
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=layout["left"] / w, right=1.0 - layout["right"] / w,
                        bottom=layout["bottom"] / h, top=1.0 - layout["top"] / h,
                        wspace=layout["wspace"], hspace=layout["hspace"])


#: zlib level of the PNGs: 3 encodes in 60 % of the time of PIL's default 6 (the pixels
#: are the same; the files about 5 % larger)
PNG_COMPRESS_LEVEL = 3


def _save(fig, path, layout=None):
    _layout(fig, layout)
    fig.savefig(path, dpi=110, format="png", pil_kwargs=dict(compress_level=PNG_COMPRESS_LEVEL))
    plt.close(fig)
    return path


def _label(run) -> str:
    s = f"F = {run['F']:g} N"
    if run["status"] != "ok":
        s += f" (fails {run['failed_at']:.2f} s)"
    return s


def _clipped(ax, t, y, lo, hi, **kw):
    """Plot y(t) up to where it first leaves [lo, hi]: there the curve ends with a triangle
    on the border (up or down), so a collapsing leg stays readable (what follows is the leg
    folding, not a motion to compare). Returns the line."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    out = np.flatnonzero((y < lo) | (y > hi))
    n = int(out[0]) if out.size else len(y)
    (ln,) = ax.plot(t[:n], y[:n], **kw)
    if out.size:
        up = y[n] > hi
        ax.plot([t[n]], [hi if up else lo], marker="^" if up else "v", ms=6,
                color=ln.get_color(), clip_on=False, zorder=6, ls="none")
    return ln


def _mark_failure(ax, tr, col, t_fail, colour, scale=1.0, ref=None):
    """A cross on the curve ``col`` (minus ``ref``, times ``scale``) at the failure time."""
    t = tr["time"].to_numpy()
    k = min(int(np.searchsorted(t, t_fail - 1e-9)), len(t) - 1)
    y = tr[col].to_numpy()[k] - (0.0 if ref is None else tr[ref].to_numpy()[k])
    ax.plot([t[k]], [scale * y], marker="X", ms=7, color=colour, mec="k", mew=0.6,
            zorder=7, ls="none")


def hip_xz(panels, path, title, dev_range_mm=40.0, fail_tol=FAIL_TOL):
    """Hip x and z of several runs, one column per model (Fig. 4.6/4.7, 4.10/4.11, 4.12-4.14).

    ``panels`` is a list of (column title, [run, ...]) with run = dict(F, status, failed_at,
    traces). Top row: hip x with the reference (dashed, drawn on top); middle: hip z; bottom:
    the deviation from the reference in mm (x dotted, z solid, the Euclidean |hip - ref|
    that the failure criterion judges thin) with the failure band +-``fail_tol``. A failing
    run is marked with a cross where it fails (|hip - ref| = fail_tol); a curve that leaves
    the axes ends in a triangle on the border (the deviation axis spans
    +-``dev_range_mm``; the x and z axes 3 cm / 2.5 cm beyond the reference).
    """
    from matplotlib.lines import Line2D

    ncol = len(panels)
    fig, axes = plt.subplots(3, ncol, figsize=(5.2 * ncol, 8.6), sharex=True, squeeze=False)
    for c, (name, runs) in enumerate(panels):
        ax_x, ax_z, ax_d = axes[0, c], axes[1, c], axes[2, c]
        ref = runs[0]["traces"]
        xr, zr = ref["ref.x"], ref["ref.z"]
        xlim = (float(xr.min()) - 0.03, float(xr.max()) + 0.03)
        zlim = (float(zr.min()) - 0.025, float(zr.max()) + 0.01)
        dlim = (-dev_range_mm, dev_range_mm)
        handles = []
        for i, r in enumerate(runs):
            tr = r["traces"]
            col = f"C{i}"
            t = tr["time"]
            ln = _clipped(ax_x, t, tr["hip.x"], *xlim, lw=1.4, color=col, label=_label(r))
            handles.append(ln)
            _clipped(ax_z, t, tr["hip.z"], *zlim, lw=1.4, color=col)
            dx = 1e3 * (tr["hip.x"] - tr["ref.x"])
            dz = 1e3 * (tr["hip.z"] - tr["ref.z"])
            _clipped(ax_d, t, dx, *dlim, lw=1.1, ls=":", color=col)
            _clipped(ax_d, t, dz, *dlim, lw=1.3, color=col)
            _clipped(ax_d, t, np.hypot(dx, dz), *dlim, lw=0.7, color=col)
            if r["status"] != "ok" and r.get("failed_at") is not None:
                f = float(r["failed_at"])
                _mark_failure(ax_x, tr, "hip.x", f, col)
                _mark_failure(ax_z, tr, "hip.z", f, col)
                _mark_failure(ax_d, tr, "hip.x", f, col, 1e3, "ref.x")
                _mark_failure(ax_d, tr, "hip.z", f, col, 1e3, "ref.z")
        for ax, key in ((ax_x, "ref.x"), (ax_z, "ref.z")):
            ax.plot(ref["time"], ref[key], "k--", lw=1.0, zorder=5)
        ax_x.set_ylim(*xlim)
        ax_z.set_ylim(*zlim)
        ax_d.axhspan(-1e3 * fail_tol, 1e3 * fail_tol, color="0.9", zorder=0)
        ax_d.set_ylim(*dlim)
        ax_x.set_title(name, y=TITLE_Y)
        ax_x.set_ylabel("hip x [m]")
        ax_z.set_ylabel("hip z [m]")
        ax_d.set_ylabel("deviation [mm]\n(solid z, dotted x, thin |p|)")
        ax_d.set_xlabel("time [s]")
        for ax in (ax_x, ax_z, ax_d):
            ax.grid(True, alpha=0.3)
            ax.axvline(0.3, color="0.6", lw=0.8)
        keys = [Line2D([], [], color="k", ls="--", lw=1.0, label="reference (on top)")] + \
            handles
        if any(r["status"] != "ok" for r in runs):
            keys += [Line2D([], [], marker="X", ms=7, color="0.5", mec="k", mew=0.6, ls="none",
                            label=f"fails: |hip - ref| = {1e3 * fail_tol:g} mm"),
                     Line2D([], [], marker="^", ms=6, color="0.5", ls="none",
                            label="leaves the axes")]
        ax_z.legend(handles=keys, fontsize=7, loc="lower left")
    fig.suptitle(title)
    return _save(fig, path, LAYOUT["hip_xz"])


def stick_figures(runs, path, title, l1=L1, l2=L2, every=0.05):
    """Hip x/z (top) and the stance leg's posture every ``every`` s (bottom) for each run
    (Fig. 4.8/4.9). Posture from the plant angles: ankle (0, 0), knee l2 e(theta3), hip."""
    n = len(runs)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.0), squeeze=False,
                             gridspec_kw=dict(height_ratios=[1, 1.4]))
    for c, r in enumerate(runs):
        tr = r["traces"]
        ax = axes[0, c]
        lo, hi = -0.15, 0.45
        _clipped(ax, tr["time"], tr["hip.x"], lo, hi, lw=1.3, color="C0", label="hip x")
        _clipped(ax, tr["time"], tr["hip.z"], lo, hi, lw=1.3, color="C1", label="hip z")
        ax.plot(tr["time"], tr["ref.x"], "k--", lw=0.9, zorder=5)
        ax.plot(tr["time"], tr["ref.z"], "k--", lw=0.9, zorder=5, label="reference")
        failed = r["status"] != "ok" and r.get("failed_at") is not None
        if failed:
            _mark_failure(ax, tr, "hip.x", float(r["failed_at"]), "C0")
            _mark_failure(ax, tr, "hip.z", float(r["failed_at"]), "C1")
            ax.plot([], [], marker="X", ms=7, color="0.5", mec="k", mew=0.6, ls="none",
                    label="fails")
        ax.set_ylim(lo, hi)
        ax.axvline(0.3, color="0.6", lw=0.8)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[m]")
        ax.set_title(_label(r), y=TITLE_Y)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")  # (free there; "best" costs a second)
        ax2 = axes[1, c]
        t = tr["time"].to_numpy()
        q0 = tr["plant_st.q[0]"].to_numpy()
        q1 = tr["plant_st.q[1]"].to_numpy()
        cmap = plt.get_cmap("viridis")
        T = t[-1] if t[-1] > 0 else 1.0
        # up to just after the failure: beyond it the leg folds (the model has no ground
        # contact for the knee and hip), which no posture of the thesis shows
        t_show = min(T, float(r["failed_at"]) + every) if failed else T
        for tk in np.arange(0.0, t_show + 1e-9, every):
            k = min(int(np.searchsorted(t, tk - 1e-9)), len(t) - 1)
            kx, kz = l2 * math.cos(q0[k]), l2 * math.sin(q0[k])
            hx, hz = kx + l1 * math.cos(q0[k] + q1[k]), kz + l1 * math.sin(q0[k] + q1[k])
            ax2.plot([0.0, kx, hx], [0.0, kz, hz], "-o", ms=2.5, lw=1.2,
                     color=cmap(t[k] / T))
        ax2.plot(tr["ref.x"], tr["ref.z"], "k--", lw=0.8, label="hip reference")
        ax2.axhline(0.0, color="k", lw=0.8)
        ax2.set_aspect("equal")
        ax2.set_xlim(-0.3, 0.3)
        ax2.set_ylim(-0.05, 0.45)
        ax2.set_xlabel("x [m]")
        ax2.set_ylabel("z [m]")
        ax2.grid(True, alpha=0.3)
        ax2.set_title(f"stance leg every {every:g} s, coloured by time"
                      + (f", to {t_show:.2f} s (failure + {every:g} s)" if failed
                         else f" (0..{T:g} s)"), fontsize=9, y=TITLE_Y)
    fig.suptitle(title)
    return _save(fig, path, LAYOUT["stick_figures"])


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
            ax.axhline(s * lim["tau_conv"], color="r", lw=0.8, ls="--",
                       label="conventional joint limit" if s > 0 else None)
        ax.set_title(f"{name}: joint torques, {_label(conv)}", y=TITLE_Y)
        ax.set_ylabel("[N m]")
        ax.legend(fontsize=8, loc="upper left")  # (where "best" puts it, at its cost)
        ax.grid(True, alpha=0.3)
        ax = axes[1, c]
        tm = mus["traces"]
        # T1 = -T3 (Eq. 3.30): T1 drawn wide and pale, T3 dashed over it, so that the two
        # stay apart where they coincide (both 0 at F = 0: no F_parallel, no knee overflow)
        hip = [f"alloc_st.T[{i}]" for i in (3, 4)]
        zero = all(c in tm.columns for c in hip) and \
            float(tm[hip].abs().to_numpy().max()) == 0.0
        note = ", both 0 here" if zero else ""
        styles = ({}, {}, {}, dict(lw=3.5, alpha=0.45), dict(ls="--", lw=1.3))
        for i, lab in enumerate(("T4 (ankle mono)", "T2 (knee mono)", "T5 (biarticular e5)",
                                 f"T1 (hip mono; T1 = -T3{note})",
                                 f"T3 (hip-knee bi, dashed{note})")):
            col = f"alloc_st.T[{i}]"
            if col in tm.columns:
                ax.plot(tm["time"], tm[col], label=lab, color=f"C{i}", **styles[i])
        for s in (1, -1):
            ax.axhline(s * lim["T_muscle"], color="r", lw=0.8, ls="--",
                       label="muscle limit" if s > 0 else None)
        ax.set_title(f"{name}: muscle torques (allocation), {_label(mus)}", y=TITLE_Y)
        ax.set_ylabel("[N m]")
        ax.set_xlabel("time [s]")
        ax.legend(fontsize=8, loc="upper left")  # (where "best" puts it, at its cost)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    return _save(fig, path, LAYOUT["joint_torques"])


def polytopes(postures, path, title, l1=L1, l2=L2):
    """End-point force polytopes at several postures (Fig. 2.7/2.8), in force space.

    ``postures``: list of dict(q, label, polys, vertical_max) with polys a list of (vertices
    [N], style dict, name, largest upward force [N]). With a nearly straight knee the sets
    are long slivers along the leg, so the force axes are not to scale (Fx spans half of Fz)
    and each panel is zoomed on the origin (+-1.4 x the largest upward force). The black
    arrow is the upward hip force that carries the load, the magenta arrow the load; the
    posture is drawn above each panel (ankle at the origin); one legend names the sets, and
    each panel lists their largest upward force in the sets' colours."""
    from matplotlib.lines import Line2D

    n = len(postures)
    fig, axes = plt.subplots(2, n, figsize=(3.9 * n, 7.4), squeeze=False,
                             gridspec_kw=dict(height_ratios=[1.0, 3.6]))
    for c, ps in enumerate(postures):
        ax, top = axes[1, c], axes[0, c]
        R = 1.4 * min(max(ps["vertical_max_all"]), 400.0)
        lines = []
        for V, style, name, up in ps["polys"]:
            P = np.vstack([V, V[:1]])
            lines.append(ax.plot(P[:, 0], P[:, 1], label=name, **style)[0])
        ax.annotate("", xy=(0.0, ps["vertical_max"]), xytext=(0.0, 0.0),
                    arrowprops=dict(arrowstyle="-|>", color="k", lw=1.6), zorder=6)
        ax.annotate("", xy=(0.0, -0.3 * R), xytext=(0.0, -0.02 * R),
                    arrowprops=dict(arrowstyle="-|>", color="m", lw=1.6), zorder=6)
        ax.axhline(0.0, color="0.5", lw=0.6)
        ax.axvline(0.0, color="0.5", lw=0.6)
        # Fx fitted to the sets within the Fz window (they are slivers along the leg)
        fx = [0.03 * R]
        for V, *_r in ps["polys"]:
            P = np.vstack([V, V[:1]])
            w = np.linspace(0.0, 1.0, 200)[:, None]
            pts = np.vstack([a + w * (b - a) for a, b in zip(P[:-1], P[1:])])
            pts = pts[np.abs(pts[:, 1]) <= R]
            if pts.size:
                fx.append(float(np.max(np.abs(pts[:, 0]))))
        X = 1.15 * max(fx)
        ax.set_xlim(-X, X)
        ax.set_ylim(-R, R)
        ax.set_xlabel("hip force Fx [N]")
        if c == 0:
            ax.set_ylabel("hip force Fz [N] (axes not to scale)")
        ax.grid(True, alpha=0.3)
        top.text(0.52, 0.98, "largest upward force", fontsize=7, ha="left", va="top",
                 transform=top.transAxes)
        for k, (_V, style, name, up) in enumerate(ps["polys"]):
            top.text(0.56, 0.8 - 0.15 * k, f"{up:.0f} N", fontsize=8, ha="left", va="top",
                     color=style.get("color", "k"), transform=top.transAxes)
        q0, q1 = ps["q"]
        kx, kz = l2 * math.cos(q0), l2 * math.sin(q0)
        hx, hz = kx + l1 * math.cos(q0 + q1), kz + l1 * math.sin(q0 + q1)
        top.plot([0, kx, hx], [0, kz, hz], "-o", color="0.3", lw=2, ms=3)
        top.axhline(0.0, color="k", lw=0.6)
        top.set_xlim(-0.22, 0.62)
        top.set_ylim(-0.02, 0.42)
        top.set_aspect("equal")
        top.axis("off")
        top.set_title(ps["label"], fontsize=9, y=TITLE_Y)
    handles = lines + [Line2D([], [], color="k", lw=1.6, marker=">", ms=0,
                              label="upward force carried (the diagrams' stance leg)"),
                       Line2D([], [], color="m", lw=1.6, label="the load (downward)")]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(title)
    return _save(fig, path, LAYOUT["polytopes"])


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
    ax.set_title(title, fontsize=10, y=TITLE_Y)
    return _save(fig, path)


def capacity(curves, thresholds, path, title):
    """Static vertical load capacity along the step: ``curves`` list of (label, t, F_ideal,
    F_alloc); ``thresholds`` {label: measured threshold} drawn as horizontal lines."""
    fig, ax = plt.subplots(figsize=(8.0, 5.8))
    for label, t, Fi, Fa in curves:
        line, = ax.plot(t, Fa, lw=1.5, label=f"{label}: allocation, unclipped")
        ax.plot(t, Fi, lw=1.0, ls="--", color=line.get_color(),
                label=f"{label}: polytope (any allocation)")
        thr = thresholds.get(label)
        if thr is not None:
            ax.axhline(thr, lw=0.8, ls=":", color=line.get_color())
    ax.set_ylim(0, 160)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("largest static vertical load [N]\n(above 160 N: off the axes)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.13),
              frameon=False)
    ax.set_title(title, fontsize=10, y=TITLE_Y)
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
    ax.set_title(title, fontsize=10, y=TITLE_Y)
    return _save(fig, path)
