#!/usr/bin/env python3
"""The paper's Fig. 6 at scale, from the sweeps of runs/fig6_paper*.toml.

    python3 scripts/fig6_paper.py diagram DIR -o fig6_paper.png
        the phase diagram of DIR/summary.csv: one cell per point coloured by its shape
        class, black lines between neighbouring cells of different classes (the
        boundaries), a dot on points whose final quench stopped at its iteration cap.
    python3 scripts/fig6_paper.py montage DIR -o montage.png
        one typical snapshot per class (paper Fig. 8): the point of that class with the
        most neighbours of the same class (ties: nearest the class's centre on the grid).
    python3 scripts/fig6_paper.py budget-points DIR -o runs/fig6_paper_budget.toml [-n 10]
        writes a sweep file rerunning N boundary points of DIR at four times the budget
        (sweeps and quench cap), with the same seeds.
    python3 scripts/fig6_paper.py checks DIR --seeds SEEDS_DIR --budget BUDGET_DIR [--achiral A_DIR]
        agreement of the classes: the same points at other seeds, and at 4x the budget;
        prints Markdown tables (docs/reproduce.md).

Points are matched across sweeps by their (material.fvk, energy.theta_c_deg) values.
"""
import argparse
import csv
import math
import os
import sys
import tempfile

CLASSES = ["sphere", "smooth icosahedron", "sharp icosahedron", "irregular polyhedron", "crumpled"]
COLOURS = ["#4c72b0", "#55a868", "#c44e52", "#8172b2", "#ccb974"]
X, Y = "material.fvk", "energy.theta_c_deg"


def fail(msg):
    print(f"fig6_paper.py: error: {msg}", file=sys.stderr)
    sys.exit(2)


def read(d):
    path = os.path.join(d, "summary.csv")
    if not os.path.exists(path):
        fail(f"{path}: no such file (run the sweep first: its summary is written once every point is complete)")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or X not in rows[0] or Y not in rows[0]:
        fail(f"{path}: need columns {X} and {Y}")
    for r in rows:
        r["x"], r["y"] = float(r[X]), float(r[Y])
        r["cls"] = r.get("shape_class") or ""
        r["e"] = float(r["energy_per_vertex"]) if r.get("energy_per_vertex") else math.nan
    return rows


def grid(rows):
    xs = sorted({r["x"] for r in rows})
    ys = sorted({r["y"] for r in rows})
    at = {(xs.index(r["x"]), ys.index(r["y"])): r for r in rows}
    return xs, ys, at


def edges(v):
    """Cell edges at geometric midpoints (both axes are positive, drawn on log scales)."""
    mids = [math.sqrt(a * b) for a, b in zip(v, v[1:])]
    return [v[0] ** 2 / mids[0]] + mids + [v[-1] ** 2 / mids[-1]]


def quench_capped(d, r):
    """Whether the point's slot-0 quench stopped at its iteration cap (False for a point
    file that is missing or unreadable, or has no /quench)."""
    import vesica
    try:
        q = vesica.open(os.path.join(d, r["output"])).quench()
    except vesica.VesicaError:
        return False
    return q is not None and not bool(q["converged"][0])


def diagram(a):
    rows = read(a.dir)
    xs, ys, at = grid(rows)
    ex, ey = edges(xs), edges(ys)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle
    fig, ax = plt.subplots(figsize=(9, 6))
    capped = 0
    for (i, j), r in at.items():
        c = r["cls"]
        colour = COLOURS[CLASSES.index(c)] if c in CLASSES else "0.85"
        ax.add_patch(Rectangle((ex[i], ey[j]), ex[i + 1] - ex[i], ey[j + 1] - ey[j],
                               facecolor=colour, edgecolor="white", linewidth=0.4))
        if quench_capped(a.dir, r):
            capped += 1
            ax.plot([r["x"]], [r["y"]], ".", color="k", ms=2.5)
    # Boundaries: the shared edge of two neighbouring cells of different classes.
    for (i, j), r in at.items():
        right, up = at.get((i + 1, j)), at.get((i, j + 1))
        if right is not None and right["cls"] != r["cls"]:
            ax.plot([ex[i + 1]] * 2, [ey[j], ey[j + 1]], color="k", lw=1.6, solid_capstyle="butt")
        if up is not None and up["cls"] != r["cls"]:
            ax.plot([ex[i], ex[i + 1]], [ey[j + 1]] * 2, color="k", lw=1.6, solid_capstyle="butt")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(ex[0], ex[-1])
    ax.set_ylim(ey[0], ey[-1])
    ax.set_yticks(ys)
    ax.set_yticklabels([f"{y:g}" for y in ys])
    ax.minorticks_off()
    ax.set_xticks([x for x in xs if abs(math.log10(x) - round(math.log10(x))) < 1e-3 or x in xs[::2]])
    ax.set_xticklabels([f"{x:g}" for x in ax.get_xticks()], rotation=45)
    ax.set_xlabel("FvK number gamma")
    ax.set_ylabel("critical angle theta_c (degrees)")
    counts = {c: sum(r["cls"] == c for r in rows) for c in CLASSES}
    handles = [Patch(color=col, label=f"{c} ({counts[c]})") for c, col in zip(CLASSES, COLOURS)]
    if capped:
        handles.append(plt.Line2D([], [], marker=".", color="k", ls="", label=f"quench at its cap ({capped})"))
    ax.legend(handles=handles, fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="shape class")
    n = rows[0].get("n_vertices") or ""
    ax.set_title(a.title or f"{len(rows)} points, {os.path.basename(os.path.abspath(a.dir))}")
    fig.tight_layout()
    fig.savefig(a.output, dpi=130)
    print(f"{a.output}: {len(rows)} points, " + ", ".join(f"{c} {counts[c]}" for c in CLASSES) + n)


def typical(rows):
    """Per class, the point with the most same-class neighbours (8-neighbourhood), ties
    broken by distance to the class's mean grid position."""
    xs, ys, at = grid(rows)
    pick = {}
    for c in CLASSES:
        cells = [(ij, r) for ij, r in at.items() if r["cls"] == c]
        if not cells:
            continue
        ci = sum(ij[0] for ij, _ in cells) / len(cells)
        cj = sum(ij[1] for ij, _ in cells) / len(cells)

        def score(item):
            (i, j), _ = item
            same = sum(1 for di in (-1, 0, 1) for dj in (-1, 0, 1)
                       if (di or dj) and at.get((i + di, j + dj), {}).get("cls") == c)
            return (-same, (i - ci) ** 2 + (j - cj) ** 2)
        pick[c] = min(cells, key=score)[1]
    return pick


def montage(a):
    rows = read(a.dir)
    pick = typical(rows)
    import vesica
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.image as im
    import matplotlib.pyplot as plt
    shown = [c for c in CLASSES if c in pick]
    fig, axes = plt.subplots(1, len(shown), figsize=(3.6 * len(shown), 4.2))
    axes = [axes] if len(shown) == 1 else axes
    with tempfile.TemporaryDirectory() as tmp:
        for ax, c in zip(axes, shown):
            r = pick[c]
            png = os.path.join(tmp, f"{r['index']}.png")
            vesica.open(os.path.join(a.dir, r["output"])).snapshot(out=png, title="")
            ax.imshow(im.imread(png))
            ax.set_title(f"{c}\ngamma {r['x']:g}, theta_c {r['y']:g} deg\nE/N {r['e']:.3e} (point {r['index']})",
                         fontsize=9)
            ax.axis("off")
    fig.tight_layout()
    fig.savefig(a.output, dpi=90, bbox_inches="tight")
    print(f"{a.output}: " + "; ".join(f"{c}: point {pick[c]['index']}" for c in shown))


def boundary_points(rows, n):
    xs, ys, at = grid(rows)
    nb = []
    for (i, j), r in at.items():
        other = {at[k]["cls"] for k in [(i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1)] if k in at}
        other.discard(r["cls"])
        if other:
            nb.append(((i, j), r))
    # Spread: greedily take the boundary point farthest (on the grid) from those taken,
    # starting from the one of lowest index; one per pair of classes first.
    chosen = []
    pairs = {}
    for ij, r in sorted(nb, key=lambda t: int(t[1]["index"])):
        i, j = ij
        for k in [(i + 1, j), (i, j + 1)]:
            if k in at and at[k]["cls"] != r["cls"]:
                pairs.setdefault(tuple(sorted((r["cls"], at[k]["cls"]))), (ij, r))
    for p in sorted(pairs):
        if len(chosen) < n and pairs[p] not in chosen:
            chosen.append(pairs[p])
    while len(chosen) < min(n, len(nb)):
        best = max((t for t in nb if t not in chosen),
                   key=lambda t: min((t[0][0] - c[0][0]) ** 2 + (t[0][1] - c[0][1]) ** 2 for c in chosen)
                   if chosen else 0)
        chosen.append(best)
    return [r for _, r in sorted(chosen, key=lambda t: int(t[1]["index"]))]


def budget_points(a):
    rows = read(a.dir)
    pts = boundary_points(rows, a.n)
    out = ["# fig6_paper_budget.toml: %d points of runs/fig6_paper.toml on the boundaries between" % len(pts),
           "# classes, each at four times the budget (80 000 sweeps, quench cap 80 000 FIRE steps)",
           "# with the point's own seed, to test that a point's class is a property of the physics",
           "# and not of the budget. Written by",
           "#   python3 scripts/fig6_paper.py budget-points DIR -o runs/fig6_paper_budget.toml",
           "# from the finished sweep of fig6_paper.toml; compared by `fig6_paper.py checks`.",
           "#", "#   ./target/release/vesica sweep runs/fig6_paper_budget.toml -o DIR/budget", "",
           'base = "critical_angle.toml"', "", "[set]",
           '"mesh.p" = 18', '"mesh.q" = 10', '"sampler.sweeps" = 80000', '"sampler.quench" = true',
           '"sampler.quench_tolerance" = 1e-6', '"sampler.quench_max_iterations" = 80000',
           '"output.frame_every" = 20000', '"output.checkpoint_every" = 5000', ""]
    for r in pts:
        out += ["[[points]]  # point %s of fig6_paper.toml: %s" % (r["index"], r["cls"]),
                f'"{X}" = {r[X]}', f'"{Y}" = {r[Y]}', f"seed = {r['seed']}", ""]
    with open(a.output, "w") as f:
        f.write("\n".join(out))
    print(f"{a.output}: {len(pts)} points: " + ", ".join(r["index"] for r in pts))


def key(r):
    return (r["x"], r["y"])


def checks(a):
    main = {key(r): r for r in read(a.dir)}
    print(f"main sweep: {len(main)} points")
    if a.seeds:
        other = read(a.seeds)
        by = {}
        for r in other:
            by.setdefault(key(r), []).append(r)
        agree = sum(all(o["cls"] == main[k]["cls"] for o in v) for k, v in by.items())
        print(f"\n### Seeds: {len(by)} points at three seeds; the class agrees at all three on {agree} of {len(by)}\n")
        print("| gamma | theta_c | seed | class | E/N | other seeds: class, E/N |")
        print("|---|---|---|---|---|---|")
        for k in sorted(by):
            m = main[k]
            o = "; ".join(f"{r['seed']}: {r['cls']}{'' if r['cls'] == m['cls'] else ' (differs)'}, {r['e']:.4e}" for r in by[k])
            print(f"| {k[0]:g} | {k[1]:g} | {m['seed']} | {m['cls']} | {m['e']:.4e} | {o} |")
        spread = [max(abs(r["e"] - main[k]["e"]) for r in v) / main[k]["e"] for k, v in by.items()]
        spread.sort()
        print(f"\nlargest relative energy difference to the main seed: median {spread[len(spread) // 2]:.2e}, max {spread[-1]:.2e}")
    if a.budget:
        other = read(a.budget)
        agree = sum(r["cls"] == main[key(r)]["cls"] for r in other)
        print(f"\n### Budget: {len(other)} boundary points at 4x the budget; the class agrees on {agree} of {len(other)}\n")
        print("| gamma | theta_c | class (1x) | E/N (1x) | class (4x) | E/N (4x) |")
        print("|---|---|---|---|---|---|")
        for r in sorted(other, key=key):
            m = main[key(r)]
            print(f"| {r['x']:g} | {r['y']:g} | {m['cls']} | {m['e']:.4e} | {r['cls']}{'' if r['cls'] == m['cls'] else ' (differs)'} | {r['e']:.4e} |")
    if a.achiral:
        other = read(a.achiral)
        agree = sum(r["cls"] == main[key(r)]["cls"] for r in other if key(r) in main)
        print(f"\n### (25,0): {len(other)} points; the class agrees with (18,10) on {agree}\n")
        print("| gamma | theta_c | (18,10) | (25,0) |")
        print("|---|---|---|---|")
        for r in sorted(other, key=key):
            m = main.get(key(r))
            print(f"| {r['x']:g} | {r['y']:g} | {m['cls'] if m else '-'} | {r['cls']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("diagram")
    d.add_argument("dir")
    d.add_argument("-o", "--output", required=True)
    d.add_argument("--title")
    m = sub.add_parser("montage")
    m.add_argument("dir")
    m.add_argument("-o", "--output", required=True)
    b = sub.add_parser("budget-points")
    b.add_argument("dir")
    b.add_argument("-o", "--output", required=True)
    b.add_argument("-n", type=int, default=10)
    c = sub.add_parser("checks")
    c.add_argument("dir")
    c.add_argument("--seeds")
    c.add_argument("--budget")
    c.add_argument("--achiral")
    a = ap.parse_args()
    {"diagram": diagram, "montage": montage, "budget-points": budget_points, "checks": checks}[a.cmd](a)


if __name__ == "__main__":
    main()
