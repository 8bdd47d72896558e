#!/usr/bin/env python3
"""Fig. 6 rerun against the committed diagram (issue 19's checks): energies, quench
stopping rules and shape classes, point by point.

    python3 lab/scripts/fig6_compare.py DIR [--base lab/figures/fig6_paper_fire.csv] [--markdown]

DIR is a `vesica sweep` directory of runs/fig6_paper.toml (its summary.csv when the sweep
is complete; otherwise the complete points' files, classified by `vesica analyze --json
--no-write`). Prints: how many points end at or below the base energy and how many more
than 1% above; the median new / base E/N, overall and at theta_c <= 5 deg; what stopped
each quench; the class transitions and the list of points whose class changed.
"""
import argparse
import csv
import json
import os
import statistics as st
import subprocess
import sys

import vesica



def read_new(d, binary):
    summary = os.path.join(d, "summary.csv")
    rows = {}
    if os.path.exists(summary):
        for r in csv.DictReader(open(summary)):
            if r["status"] == "complete":
                rows[int(r["index"])] = dict(e=float(r["energy_per_vertex"]), cls=r["shape_class"],
                                             wall=float(r["wall_seconds"] or 0))
    else:
        for name in sorted(os.listdir(d)):
            if not (name.startswith("point_") and name.endswith(".h5")):
                continue
            p = os.path.join(d, name)
            if os.path.exists(p + ".checkpoint"):
                continue
            out = subprocess.run([binary, "analyze", p, "--json", "--no-write"], capture_output=True, text=True)
            if out.returncode != 0:
                continue
            a = json.loads(out.stdout)
            run = vesica.open(p)
            e = float(run.best()["lowest_total"]) / run.n_vertices
            rows[int(name[6:9])] = dict(e=e, cls=a["shape_class"], wall=None)
    for i, r in rows.items():
        r["criterion"] = str(vesica.open(os.path.join(d, f"point_{i:03d}.h5")).best()["quench_criterion"])
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir")
    ap.add_argument("--base", default="lab/figures/fig6_paper_fire.csv")
    ap.add_argument("--vesica", default="target/release/vesica")
    a = ap.parse_args()
    base = {int(r["index"]): r for r in csv.DictReader(open(a.base))}
    new = read_new(a.dir, a.vesica)
    pts = sorted(set(new) & set(base))
    if not pts:
        sys.exit("no complete point in both")
    ratio = {i: new[i]["e"] / float(base[i]["energy_per_vertex"]) for i in pts}
    small = [i for i in pts if float(base[i]["energy.theta_c_deg"]) <= 5]
    below = sum(ratio[i] <= 1 for i in pts)
    above1 = [i for i in pts if ratio[i] > 1.01]
    print(f"{len(pts)} points; at or below the base energy: {below} ({100 * below / len(pts):.1f}%); "
          f"more than 1% above: {len(above1)} {above1}")
    print(f"median new/base E/N: {st.median(ratio.values()):.3f} (range {min(ratio.values()):.3f}-"
          f"{max(ratio.values()):.3f}); at theta_c <= 5 deg ({len(small)} points): "
          f"{st.median(ratio[i] for i in small):.3f}" if small else "")
    crit = {}
    for i in pts:
        crit[new[i]["criterion"]] = crit.get(new[i]["criterion"], 0) + 1
    print("quench stopped by:", ", ".join(f"{k} {v}" for k, v in sorted(crit.items())))
    walls = [new[i]["wall"] for i in pts if new[i]["wall"]]
    if walls:
        print(f"wall per point: median {st.median(walls):.1f} s, sum {sum(walls) / 60:.1f} min")
    trans = {}
    for i in pts:
        k = (base[i]["shape_class"], new[i]["cls"])
        trans[k] = trans.get(k, 0) + 1
    print("\n| committed (FIRE) | rerun | points |\n|---|---|---|")
    for (o, n), c in sorted(trans.items()):
        print(f"| {o} | {n} | {c} |")
    print("\nclass changes (index, gamma, theta_c, old -> new, E/N ratio):")
    for i in pts:
        if base[i]["shape_class"] != new[i]["cls"]:
            print(f"  {i}: gamma {base[i]['material.fvk']}, theta_c {base[i]['energy.theta_c_deg']}: "
                  f"{base[i]['shape_class']} -> {new[i]['cls']} ({ratio[i]:.3f})")


if __name__ == "__main__":
    main()
