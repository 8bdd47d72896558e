"""Pictures of a vesica run: a shaded snapshot, the run's time series and the
parallel-tempering diagnostics. Every function returns a matplotlib Figure (shown
inline by Jupyter) and saves it when given `out` (.png or .pdf). No pyplot state is
used, so these work under any backend, with or without a display.
"""
import os

import numpy as np
from matplotlib import colormaps
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from ._h5 import VesicaError, VesicaValueError


def _save(fig, out, dpi):
    if out is not None:
        if os.path.splitext(os.fspath(out))[1].lower() not in (".png", ".pdf", ".svg"):
            raise VesicaValueError(f"{out}: the picture must be named .png, .pdf or .svg")
        fig.savefig(out, dpi=dpi, bbox_inches="tight" if dpi >= 200 else None)
    return fig


# ---------------------------------------------------------------------------------
# Snapshot

HARD = np.array([0.60, 0.66, 0.76])
SOFT = np.array([0.98, 0.82, 0.18])
LIGHT = np.array([-0.3, 0.45, 1.0]) / np.linalg.norm([-0.3, 0.45, 1.0])  # camera frame: upper left, in front
AMBIENT = 0.3


def camera(elev, azim):
    """Rows: screen right, screen up, toward the viewer (matplotlib's elev/azim convention)."""
    e, a = np.radians(elev), np.radians(azim)
    return np.array([[-np.sin(a), np.cos(a), 0.0],
                     [-np.sin(e) * np.cos(a), -np.sin(e) * np.sin(a), np.cos(e)],
                     [np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]])


def occluded(x, tri, faces, pts):
    """For each vertex in pts, whether one of the triangles `faces` lies in front of it.

    x is in the camera frame (z toward the viewer). Faces incident to the vertex contain
    it only on their boundary or at its own depth, so the strict tests skip them.
    """
    a, b, c = (x[tri[faces, k]] for k in range(3))          # (M,3) each
    p = x[pts][:, None, :]                                  # (P,1,3)
    e1, e2, d = b - a, c - a, p - a
    den = e1[:, 0] * e2[:, 1] - e2[:, 0] * e1[:, 1]         # > 0 for front faces
    u = (d[..., 0] * e2[:, 1] - e2[:, 0] * d[..., 1]) / den
    v = (e1[:, 0] * d[..., 1] - d[..., 0] * e1[:, 1]) / den
    inside = (u > 0) & (v > 0) & (u + v < 1)
    z = a[:, 2] + u * e1[:, 2] + v * e2[:, 2]
    return (inside & (z > p[..., 2] + 1e-6 * np.ptp(x[:, 2]))).any(axis=1)


def snapshot(cfg, out=None, elev=20.0, azim=-60.0, title=""):
    """Shaded 3-D snapshot of one configuration (a vesica._h5.Config, e.g. run.config()).

    Faces of type-0 vertices are blue-grey, faces touching a soft vertex (type != 0)
    yellow, and the twelve five-fold defects are red dots. The projection is done here
    rather than by mplot3d, whose per-face depth sorting breaks on closed meshes.
    """
    # Centre first: the shell drifts, and the camera frame is about the origin.
    x = (cfg.positions - cfg.positions.mean(axis=0)) @ camera(elev, azim).T
    tri = cfg.triangles
    corners = x[tri]                                            # (F,3,3), camera frame
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    front = normals[:, 2] > 0                                   # outward normals face the viewer
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    shade = AMBIENT + (1 - AMBIENT) * np.clip(unit @ LIGHT, 0, None)
    soft = (cfg.types[tri] != 0).any(axis=1)
    colours = np.where(soft[:, None], SOFT, HARD) * shade[:, None]

    # Painter's order among the front faces: culling alone fails where the shell folds.
    order = np.flatnonzero(front)[np.argsort(corners[front, :, 2].mean(axis=1))]
    fig = Figure(figsize=(6, 6.3))
    ax = fig.add_subplot()
    ax.add_collection(PolyCollection(corners[order, :, :2], facecolors=colours[order],
                                     edgecolors=colours[order] * 0.85, linewidths=0.2))

    # A defect is drawn if its (area-weighted) vertex normal faces the viewer and no
    # front face covers it (the second test matters only where the shell is concave).
    vnormal = np.zeros_like(x)
    for k in range(3):
        np.add.at(vnormal, tri[:, k], normals)
    d = cfg.defects[vnormal[cfg.defects, 2] > 0]
    d = d[~occluded(x, tri, order, d)]
    ax.scatter(x[d, 0], x[d, 1], s=22, c="red", edgecolors="darkred", linewidths=0.5, zorder=3)

    r = np.abs(x[:, :2]).max() * 1.03
    ax.set_xlim(-r, r)
    ax.set_ylim(-r, r)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title, fontsize=10)
    return _save(fig, out, 200)


# ---------------------------------------------------------------------------------
# Time series

def run_series(run, out=None):
    """Time series of a run against /samples/step.

    Panels, top to bottom: total energy per vertex (every slot), each energy term per
    vertex (slot 0), slot temperatures, move acceptance (displacement solid, swap
    dashed), and |drift| of the incremental energy against a fresh recomputation.
    """
    s = run.sample_arrays()
    a = run.attrs
    terms = run.terms
    n = int(a.get("n_vertices") or run.n_vertices)
    status = a.get("status", "?")
    missing = [k for k in ("temperature", "energy/total", "acceptance/displacement", "drift") if k not in s]
    if missing:
        raise VesicaError(f"{run.path}: missing /samples/{missing[0]}")
    if len(s["step"]) == 0:
        raise VesicaError(f"{run.path}: no samples stored yet")
    step = s["step"]
    n_slots = s["energy/total"].shape[1]
    # Slot 0 is the coldest: blue, up to red for the hottest.
    colour = colormaps["coolwarm"](np.linspace(0, 1, n_slots)) if n_slots > 1 else ["C0"]

    fig = Figure(figsize=(8, 11), layout="constrained")
    ax = fig.subplots(5, 1, sharex=True)
    for r in range(n_slots):
        ax[0].plot(step, s["energy/total"][:, r] / n, color=colour[r], label=f"slot {r}")
        ax[2].plot(step, s["temperature"][:, r], color=colour[r])
        ax[3].plot(step, s["acceptance/displacement"][:, r], color=colour[r])
        if "acceptance/swap" in s:
            ax[3].plot(step, s["acceptance/swap"][:, r], color=colour[r], ls="--")
        # Log scale needs positive values; exact zeros (e.g. right after a resync) are left out.
        d = np.abs(s["drift"][:, r])
        ax[4].plot(step, np.where(d > 0, d, np.nan), color=colour[r], marker=".", ms=3)
    ax[0].set_ylabel("E_total / N")
    if n_slots <= 10:
        ax[0].legend(fontsize=7, ncol=min(n_slots, 5))

    for t in terms:
        if f"energy/{t}" in s:
            ax[1].plot(step, s[f"energy/{t}"][:, 0] / n, label=t)
    ax[1].set_ylabel("E_term / N (slot 0)")
    ax[1].legend(fontsize=7)

    ax[2].set_ylabel("temperature")
    if (s["temperature"] > 0).all():
        ax[2].set_yscale("log")

    ax[3].set_ylabel("acceptance")
    ax[3].set_ylim(0, 1)
    if "acceptance/swap" in s:
        ax[3].plot([], [], "k-", label="displacement")
        ax[3].plot([], [], "k--", label="swap")
        ax[3].legend(fontsize=7)

    ax[4].set_ylabel("|drift|")
    if (np.abs(s["drift"]) > 0).any():
        ax[4].set_yscale("log")
    else:
        ax[4].text(0.5, 0.5, "drift identically zero", transform=ax[4].transAxes, ha="center")
    ax[4].set_xlabel("step (sweeps)")

    for x in ax:
        x.grid(alpha=0.3)
    fig.suptitle(f"{os.path.basename(run.path)}   N = {n}   slots = {n_slots}   status: {status}", fontsize=10)
    return _save(fig, out, 150)


# ---------------------------------------------------------------------------------
# Parallel tempering

def tempering(run, out=None):
    """Diagnostics of a parallel-tempering run (a vesica file with an /exchange group).
    
    Panels:
      pair acceptance   accepts / attempts of each neighbouring pair (slot s, s+1), with the
                        0.2-0.3 guide band; the worst pair in red; bars of pairs never
                        attempted are hatched. With an adaptive ladder these counts restart
                        at the end of the burn-in (they describe the frozen ladder).
      f(T)              the up-fraction against each slot's base temperature (/exchange/ladder),
                        with the feedback-optimal reference f = 1 - s/(R-1), linear in the slot
                        index (Katzgraber et al. 2006); below it, round trips per replica.
      replica flow      the slot of every replica at each sample (inverted /samples/replica):
                        the random walk in temperature. Exchanges between two samples are not
                        stored, so the walk is seen only at the sample cadence.
      ladder            slot temperatures against sweep (/samples/temperature), and the ladder's
                        shape with the schedule's common factor divided out:
                        log(T_s/T_0) / log(T_{R-1}/T_0), which is s/(R-1) for a geometric ladder
                        and moves only during an adaptive burn-in.
    """
    a = run.attrs
    with run._file() as f:
        if "exchange" not in f:
            if a.get("sampler") == "tempering":
                raise VesicaError(f"{run.path}: no /exchange group yet (status "
                                  f"\"{a.get('status', '?')}\"; it is written at the end of the run)")
            raise VesicaError(f"{run.path}: not a tempering run (no /exchange group)")
        for k in ("attempts", "accepts", "acceptance", "round_trips", "up_fraction", "ladder"):
            if f"exchange/{k}" not in f:
                raise VesicaError(f"{run.path}: missing /exchange/{k}")
        x = {k: f[f"exchange/{k}"][()] for k in
             ("attempts", "accepts", "acceptance", "round_trips", "up_fraction", "ladder")}
        g = f["exchange"]
        rounds = int(g.attrs.get("rounds", 0))
        exchange_every = int(g.attrs.get("exchange_every", 0))
        mean_rt = float(g.attrs.get("mean_round_trip_sweeps", np.nan))
    s = run.sample_arrays()
    try:
        scene = run.scene
    except Exception:  # an unreadable scene only loses the burn-in marker
        scene = {}
    n = int(a.get("n_vertices", 0))
    status = a.get("status", "?")
    for k in ("temperature", "replica"):
        if k not in s:
            raise VesicaError(f"{run.path}: missing /samples/{k}")
    if len(s["step"]) == 0:
        raise VesicaError(f"{run.path}: no samples stored yet")

    ladder = np.asarray(x["ladder"], float)
    r = len(ladder)
    acc = np.asarray(x["acceptance"], float)
    up = np.asarray(x["up_fraction"], float)
    trips = np.asarray(x["round_trips"])
    step = s["step"]
    temp = s["temperature"]
    slots, bad_rows = slot_of_replica(s["replica"])
    shown = highlighted(slots, trips)
    colours = replica_colours(r, shown)

    sampler, output = scene.get("sampler", {}), scene.get("output", {})
    kind = sampler.get("ladder")
    adaptive = kind == "adaptive"
    burnin = int(sampler.get("burnin", 0)) if adaptive else 0
    sample_every = output.get("sample_every")
    if sample_every is None and len(step) > 1:
        sample_every = int(np.min(np.diff(step)))

    fig = Figure(figsize=(13, 12), layout="constrained")
    outer = fig.add_gridspec(3, 1, height_ratios=[1.15, 1.0, 0.9])
    top = outer[0].subgridspec(1, 2, width_ratios=[1.25, 1.0])
    right = top[1].subgridspec(2, 1, height_ratios=[2.3, 1.0])
    ax_acc = fig.add_subplot(top[0])
    ax_f = fig.add_subplot(right[0])
    ax_rt = fig.add_subplot(right[1])
    ax_flow = fig.add_subplot(outer[1])
    bottom = outer[2].subgridspec(1, 2)
    ax_t = fig.add_subplot(bottom[0])
    ax_shape = fig.add_subplot(bottom[1], sharex=ax_t)

    note = f", since burn-in at sweep {burnin}" if adaptive and burnin else ""
    panel_acceptance(ax_acc, acc, x["attempts"], ladder, note)
    panel_up_fraction(ax_f, up, ladder)
    total = int(trips.sum())
    rt = (f"mean round trip {mean_rt:.4g} sweeps ({total} trip{'s' if total != 1 else ''})"
          if np.isfinite(mean_rt) else "no completed round trip yet")
    ax_f.set_title(f"f(T)   {rt}", fontsize=9)
    panel_round_trips(ax_rt, trips, colours)
    panel_flow(ax_flow, step, slots, ladder, colours, shown, sample_every, exchange_every, bad_rows, burnin)
    panel_ladder(ax_t, ax_shape, step, temp, ladder, burnin)
    for ax in (ax_acc, ax_f, ax_rt, ax_flow, ax_t, ax_shape):
        ax.grid(alpha=0.3)
    ax_acc.grid(axis="x", visible=False)
    ax_rt.grid(axis="x", visible=False)

    ladder_desc = kind if isinstance(kind, str) else "explicit"
    fig.suptitle(f"{os.path.basename(run.path)}   N = {n}   R = {r} slots   ladder: {ladder_desc}"
                 f"   {rounds} exchange rounds (every {exchange_every} sweeps)   status: {status}",
                 fontsize=10)
    return _save(fig, out, 130)


GUIDE = (0.2, 0.3)


def temp_scale(t):
    """(divisor, suffix) giving compact tick labels for temperatures t."""
    pos = np.abs(t[np.isfinite(t) & (t != 0)])
    if pos.size == 0:
        return 1.0, ""
    e = int(np.floor(np.log10(pos.min())))
    if -2 <= e <= 3:
        return 1.0, ""
    return 10.0 ** e, f"  (\u00d7 1e{e})"


def fmt(x):
    return f"{x:.3g}"


def slot_of_replica(rep):
    """Invert the (S,R) slot -> replica permutations; rows that are not one become NaN."""
    s, r = rep.shape
    out = np.full((s, r), np.nan)
    ok = (np.sort(rep, axis=1) == np.arange(r)).all(axis=1)
    rows = np.flatnonzero(ok)
    out[rows[:, None], rep[rows]] = np.arange(r)[None, :]
    return out, int((~ok).sum())


MAX_DRAWN = 10   # above this many replicas only a few are drawn in colour


def highlighted(slots, trips):
    """Replicas drawn in colour: all of them, or for a long ladder the ones that start in
    the coldest and the hottest slot and the two with the most round trips."""
    r = slots.shape[1]
    if r <= MAX_DRAWN:
        return list(range(r))
    first = slots[np.flatnonzero(np.isfinite(slots).all(axis=1))[:1]]
    pick = []
    if first.size:
        pick += [int(np.argmin(first[0])), int(np.argmax(first[0]))]
    for k in np.argsort(-trips, kind="stable"):
        if len(pick) >= 4:
            break
        if trips[k] > 0 and int(k) not in pick:
            pick.append(int(k))
    return pick


def replica_colours(r, shown):
    """One colour per replica: tab10 for the shown ones, grey for the rest."""
    colours = [(0.72, 0.72, 0.72, 1.0)] * r
    for i, k in enumerate(shown):
        colours[k] = colormaps["tab10"](i % 10)
    return colours


def panel_acceptance(ax, acc, attempts, ladder, burnin_note):
    npair = len(acc)
    div, suffix = temp_scale(ladder)
    x = np.arange(npair)
    if npair == 0:
        ax.text(0.5, 0.5, "one slot: no pairs", transform=ax.transAxes, ha="center")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title("pair acceptance", fontsize=9)
        return
    ax.axhspan(*GUIDE, color="tab:green", alpha=0.15, lw=0, label=f"guide {GUIDE[0]}-{GUIDE[1]}")
    finite = np.isfinite(acc)
    worst = int(np.nanargmin(acc)) if finite.any() else None
    colours = ["tab:red" if i == worst else "tab:blue" for i in range(npair)]
    top = np.nanmax(acc) if finite.any() else 0.0
    ylim = min(1.05, max(0.4, top + 0.1)) if top < 0.95 else 1.08
    ax.bar(x[finite], acc[finite], color=[colours[i] for i in x[finite]], width=0.75)
    for i in x[~finite]:
        ax.bar(i, ylim, width=0.75, color="none", edgecolor="0.6", hatch="//", lw=0.8)
        ax.text(i, ylim / 2, "never\ntried", ha="center", va="center", fontsize=7, color="0.3",
                bbox=dict(facecolor="white", edgecolor="none", pad=1))
    small = npair <= 16
    for i in x[finite]:
        if small:
            ax.text(i, acc[i] + 0.015, f"{acc[i]:.2f}", ha="center", va="bottom", fontsize=7)
    every = int(np.ceil(npair / 16))
    labels = [f"{fmt(ladder[i] / div)}\u2013{fmt(ladder[i + 1] / div)}"
              if i % every == 0 or i == worst else "" for i in range(npair)]
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=45 if npair > 4 else 0, ha="right" if npair > 4 else "center",
                       rotation_mode="anchor", fontsize=7)
    if worst is not None:
        ax.get_xticklabels()[worst].set_color("tab:red")
    ax.set_xlim(-0.6, npair - 0.4)
    ax.set_ylim(0, ylim)
    ax.set_xlabel("pair T_s\u2013T_s+1 (base temperatures)" + suffix, fontsize=8)
    ax.set_ylabel("acceptance")
    a_tot = int(np.sum(attempts))
    title = "pair acceptance"
    if worst is not None:
        title += f"   worst {worst}\u2013{worst + 1}: {acc[worst]:.3f}"
    elif a_tot == 0:
        title += "   no exchange attempted"
    title += f"   ({a_tot} attempts{burnin_note})"
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")


def panel_up_fraction(ax, up, ladder):
    r = len(up)
    div, suffix = temp_scale(ladder)
    ideal = 1.0 - np.arange(r) / (r - 1) if r > 1 else np.ones(1)
    logx = r > 0 and (ladder > 0).all() and ladder[-1] > ladder[0]
    ax.plot(ladder, ideal, color="0.5", ls="--", lw=1, label="ideal: 1 - s/(R-1)")
    ax.plot(ladder, up, "o-", color="tab:purple", ms=4, label="f(T)")
    bad = ~np.isfinite(up)
    if bad.any():
        ax.plot(ladder[bad], np.full(bad.sum(), -0.04), "x", color="tab:red", ms=6, clip_on=False,
                label="no labelled visit yet")
    if logx:
        ax.set_xscale("log")
        ax.minorticks_off()
    ticks = ladder if r <= 12 else ladder[:: int(np.ceil(r / 12))]
    ax.set_xticks(ticks)
    ax.set_xticklabels([fmt(t / div) for t in ticks], fontsize=7, rotation=45 if r > 6 else 0)
    ax.set_xlabel("slot base temperature" + suffix, fontsize=8)
    ax.set_ylabel("f(T) (up-fraction)")
    ax.set_ylim(-0.06, 1.06)
    ax.legend(fontsize=7, loc="upper right")


def panel_round_trips(ax, trips, colours):
    r = len(trips)
    ax.bar(np.arange(r), trips, color=colours, width=0.75)
    ax.set_xticks(np.arange(r) if r <= 20 else np.arange(0, r, int(np.ceil(r / 20))))
    ax.tick_params(labelsize=7)
    ax.set_xlim(-0.6, r - 0.4)
    ax.set_xlabel("replica", fontsize=8)
    ax.set_ylabel("round trips", fontsize=8)
    ax.yaxis.get_major_locator().set_params(integer=True)
    if not np.any(trips):
        ax.set_ylim(0, 1)
        ax.text(0.5, 0.5, "no completed round trip", transform=ax.transAxes, ha="center",
                va="center", fontsize=8, color="0.4")


def panel_flow(ax, step, slots, ladder, colours, shown, sample_every, exchange_every, bad_rows, burnin):
    s, r = slots.shape
    if burnin:
        ax.axvspan(step[0], min(burnin, step[-1]), color="0.85", alpha=0.5, lw=0, zorder=0)
        ax.axvline(burnin, color="0.4", ls="--", lw=0.8)
    marker = dict(marker="o", ms=2.2) if s <= 80 else {}
    for k in range(r):
        if k not in shown:
            ax.plot(step, slots[:, k], color=colours[k], lw=0.6, zorder=1)
    for k in shown:
        ax.plot(step, slots[:, k], color=colours[k], lw=1.3 if r <= MAX_DRAWN else 1.6, zorder=2,
                label=f"{k}", **marker)
    ax.set_ylim(-0.5, r - 0.5)
    ax.set_yticks(np.arange(r) if r <= 16 else np.arange(0, r, int(np.ceil(r / 16))))
    ax.set_ylabel("slot (0 = coldest)")
    ax.set_xlabel("step (sweeps)")
    div, suffix = temp_scale(ladder)
    right = ax.twinx()
    right.set_ylim(ax.get_ylim())
    right.set_yticks(ax.get_yticks())
    right.set_yticklabels([fmt(ladder[int(i)] / div) for i in ax.get_yticks()], fontsize=7)
    right.set_ylabel("base T" + suffix, fontsize=8)
    title = "replica flow: slot of each replica"
    if len(shown) < r:
        extra = len(shown) - 2
        title += (" (in colour: the replicas starting coldest and hottest"
                  + (f", and the {extra} with most round trips" if extra > 0 else "") + ")")
    if sample_every and exchange_every:
        k = sample_every / exchange_every
        title += (f"   (seen every {sample_every} sweeps, exchanges every {exchange_every}: "
                  f"{k:.3g} round{'s' if k != 1 else ''} per interval)")
    if bad_rows:
        title += f"   [{bad_rows} samples not a permutation: left out]"
    ax.set_title(title, fontsize=9)
    if shown:
        ax.legend(title="replica", fontsize=7, title_fontsize=7,
                  loc="upper left", bbox_to_anchor=(1.06, 1.0), borderaxespad=0)


def ladder_shape(temp, ladder):
    """Each slot's position in the ladder, with the common schedule factor divided out.

    Logarithmic if the base ladder is positive; samples where the schedule has reached
    T = 0 (the ladder collapsed) come out NaN and are left out.
    """
    t0, t1 = temp[:, :1], temp[:, -1:]
    with np.errstate(divide="ignore", invalid="ignore"):
        if (ladder > 0).all():
            return np.log(temp / t0) / np.log(t1 / t0), "log(T_s/T_0) / log(T_R-1/T_0)"
        return (temp - t0) / (t1 - t0), "(T_s - T_0) / (T_R-1 - T_0)"


def panel_ladder(ax, ax2, step, temp, ladder, burnin):
    s, r = temp.shape
    colour = colormaps["coolwarm"](np.linspace(0, 1, r)) if r > 1 else ["C0"]
    positive = (temp > 0).all()
    for k in range(r):
        ax.plot(step, temp[:, k], color=colour[k], lw=1)
    if positive:
        ax.set_yscale("log")
    ax.set_ylabel("slot temperature")
    ax.set_xlabel("step (sweeps)")
    ax.set_title("slot temperatures (schedule x ladder)" + ("" if positive else "   [linear: some T = 0]"),
                 fontsize=9)

    # Rows where the ladder has collapsed (T_0 = T_R-1, e.g. a schedule ending at 0) are NaN.
    shape, what = ladder_shape(temp, ladder)
    shape[~np.isfinite(shape)] = np.nan
    for k in range(r):
        ax2.plot(step, shape[:, k], color=colour[k], lw=1)
    if r > 1:
        for k in range(r):
            ax2.axhline(k / (r - 1), color="0.5", lw=0.7, ls=":", zorder=0)
    if r == 1:
        ax2.text(0.5, 0.5, "one slot: no ladder", transform=ax2.transAxes, ha="center")
    ax2.set_ylim(-0.03, 1.03)
    ax2.set_ylabel(what, fontsize=8)
    ax2.set_xlabel("step (sweeps)")
    dropped = np.isnan(shape).all(axis=1).sum() if r > 1 else 0
    note = f"   [{dropped} sample{'s' if dropped != 1 else ''} at T = 0 left out]" if dropped else ""
    ref = "geometric" if what.startswith("log") else "evenly spaced"
    ax2.set_title(f"ladder shape, schedule divided out (dotted: {ref})" + note, fontsize=9)
    for a in (ax, ax2):
        if burnin:
            a.axvspan(step[0], min(burnin, step[-1]), color="0.85", alpha=0.5, lw=0, zorder=0)
            a.axvline(burnin, color="0.4", ls="--", lw=0.8)
    if burnin:
        ax2.text(min(burnin, step[-1]), 1.0, " end of burn-in", fontsize=7, color="0.3", va="top")
