#!/usr/bin/env python3
"""A sweep's regimes over its two parameters, from DIR/summary.csv (vesica sweep).

    python3 scripts/phase_diagram.py DIR -o phase.png [--x material.fvk] [--y energy.theta_c_deg]

Each point is drawn at its (x, y) grid values, coloured by its shape class (the
summary's `shape_class` column: `vesica analyze` of the point's slot 0) and labelled
with its asphericity and its number of large facets (the `asphericity` and
`large_facet_count` columns). The two axes default to the first two grid keys (the
summary's `grid_keys`, from summary.h5; or the CSV columns between `index` and
`output`); an axis whose values are all positive and span more than a factor 20 is
drawn logarithmically. Points that are not complete are drawn hollow, labelled by status.
"""
import argparse
import csv
import os
import sys

import vesica

CLASSES = ["sphere", "smooth icosahedron", "sharp icosahedron", "irregular polyhedron", "crumpled"]
COLOURS = ["#4c72b0", "#55a868", "#c44e52", "#8172b2", "#ccb974"]


def fail(msg):
    print(f"phase_diagram.py: error: {msg}", file=sys.stderr)
    sys.exit(2)


def grid_keys(d, columns):
    """The grid's keys in the sweep file's order: summary.h5's (vesica.grid_keys), else
    guessed from the CSV's columns."""
    try:
        keys = vesica.grid_keys(d)
    except vesica.VesicaError as e:
        fail(str(e))
    if keys:
        return keys
    inner = columns[1:columns.index("output")] if "output" in columns else columns[1:]
    # Without summary.h5: a `seed` column right after `index` is the point's seed,
    # unless the grid varies it (then it is one of the keys; ambiguous only then).
    return [k for k in inner if k != "seed"] or inner


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="the sweep's output directory (holding summary.csv)")
    ap.add_argument("-o", "--output", required=True, help="PNG or PDF")
    ap.add_argument("--x")
    ap.add_argument("--y")
    a = ap.parse_args()
    path = os.path.join(a.dir, "summary.csv")
    if not os.path.exists(path):
        fail(f"{path}: no such file (run vesica sweep first)")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        fail(f"{path}: no points")
    keys = grid_keys(a.dir, list(rows[0]))
    x = a.x or (keys[0] if keys else None)
    y = a.y or (keys[1] if len(keys) > 1 else None)
    for k in (x, y):
        if k is None or k not in rows[0]:
            fail(f"{path}: need two grid columns (have {keys}); choose with --x and --y")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    xs = [float(r[x]) for r in rows]
    ys = [float(r[y]) for r in rows]
    cls = [r.get("shape_class", "") or "unclassified" for r in rows]
    fig, ax = plt.subplots(figsize=(8.5, 5))
    seen = set()
    for xi, yi, c, r in zip(xs, ys, cls, rows):
        done = r.get("status") == "complete"
        colour = COLOURS[CLASSES.index(c)] if c in CLASSES else "0.6"
        label = c if done else (r.get("status") or "missing")
        ax.scatter([xi], [yi], s=260, marker="s", color=colour if done else "none",
                   edgecolor="k" if done else "0.5", label=label if label not in seen else None)
        seen.add(label)
        text = []
        if r.get("asphericity"):
            text.append(f"A {float(r['asphericity']):.1e}")
        if r.get("large_facet_count"):
            n = int(r["large_facet_count"])
            text.append(f"{n} large facet{'' if n == 1 else 's'}")
        if text:
            ax.annotate("\n".join(text), (xi, yi), textcoords="offset points",
                        xytext=(0, -26), ha="center", fontsize=6)
    for axis, vals, setter in [("x", xs, ax.set_xscale), ("y", ys, ax.set_yscale)]:
        if min(vals) > 0 and max(vals) / min(vals) > 20:
            setter("log")
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{os.path.basename(os.path.abspath(a.dir))}: {len(rows)} points "
                 "(A: asphericity of the final shell)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), title="shape class")
    ax.margins(0.15)
    fig.tight_layout()
    fig.savefig(a.output, dpi=130)


if __name__ == "__main__":
    main()
