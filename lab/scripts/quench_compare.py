#!/usr/bin/env python3
"""Quenches side by side: the same annealed states relaxed by several quench set-ups.

Each point file of DIR (e.g. a `vesica sweep` run with `sampler.quench = false`) is
quenched by every CASE in turn, alternated point by point, one process at a time:

    vesica run SCENE --set initial.from=POINT --set sampler.sweeps=1 \
        --set sampler.schedule.kind=constant --set sampler.schedule.t_start=0 \
        --set sampler.quench=true [the case's --set values]

(one sweep at T = 0 from the annealed state, identical for every case since the Monte
Carlo is the same code, then the quench). A CASE is NAME=BINARY[,KEY=VALUE...], e.g.

    python3 lab/scripts/quench_compare.py /tmp/anneal -o lab/quench_compare.csv \
        --case fire=/tmp/old/vesica \
        --case lbfgs=./target/release/vesica,sampler.quench_method=lbfgs

Written per point and case: the process's wall and CPU seconds (run with --threads 1,
so CPU seconds are the cost on a loaded machine; a case with sampler.quench=false measures what is not the quench),
E/N before and after, the cost, the stopping criterion and the force measures. Resumes: a
(point, case) row already in the CSV is not run again.

    python3 lab/scripts/quench_compare.py --report CSV BASE NEW   # the summary, in Markdown
"""

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
import tomllib

import vesica

FIELDS = [
    "point", "fvk", "theta_c_deg", "case", "wall_seconds", "cpu_seconds", "energy_before_per_vertex",
    "energy_after_per_vertex", "iterations", "criterion", "max_force", "max_subgradient",
    "converged", "edges_beyond_theta_c",
]


def beyond_theta_c(run):
    """Fraction of edges whose dihedral exceeds theta_c in /final slot 0 (run: vesica.Run)."""
    import numpy as np

    energy = run.scene.get("energy", {})
    if energy.get("bend") != "critical":
        return ""
    cos_c = np.cos(np.radians(energy["theta_c_deg"]))
    x = run.final(0).positions
    mesh = run.mesh()
    tri = mesh.triangles
    n = np.cross(x[tri[:, 1]] - x[tri[:, 0]], x[tri[:, 2]] - x[tri[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    # The two triangles of each edge: match the directed edges.
    owner = {}
    for t, (a, b, c) in enumerate(tri):
        for u, v in ((a, b), (b, c), (c, a)):
            owner[(u, v)] = t
    cos = [n[owner[(a, b)]] @ n[owner[(b, a)]] for a, b in mesh.edges]
    return float(np.mean(np.array(cos) < cos_c))


def report(path, base, new):
    """Markdown summary of a CSV: case `new` against case `base`, point by point."""
    import statistics as st

    rows = list(csv.DictReader(open(path)))
    by = {}
    for r in rows:
        by.setdefault(r["point"], {})[r["case"]] = r
    pairs = [(p, c[base], c[new]) for p, c in sorted(by.items()) if base in c and new in c]
    cpu = [float(n["cpu_seconds"]) / float(b["cpu_seconds"]) for _, b, n in pairs]
    e = [float(n["energy_after_per_vertex"]) / float(b["energy_after_per_vertex"]) for _, b, n in pairs]
    small = [x for (_, b, _), x in zip(pairs, e) if float(b["theta_c_deg"]) <= 5]
    crit = {}
    for _, b, n in pairs:
        crit.setdefault(base, []).append(b["criterion"])
        crit.setdefault(new, []).append(n["criterion"])
    print(f"{len(pairs)} points, {new} against {base}:")
    print(f"- CPU seconds per point (whole process), ratio: median {st.median(cpu):.3f}, "
          f"range {min(cpu):.3f}-{max(cpu):.3f}; total {sum(float(n['cpu_seconds']) for _, _, n in pairs):.0f} s "
          f"against {sum(float(b['cpu_seconds']) for _, b, _ in pairs):.0f} s")
    print(f"- final E/N ratio: median {st.median(e):.3f}, range {min(e):.3f}-{max(e):.3f}; "
          f"at or below {base} at {sum(x <= 1 + 1e-9 for x in e)}/{len(e)}, more than 1% above at "
          f"{sum(x > 1.01 for x in e)}")
    if small:
        print(f"- theta_c <= 5 deg ({len(small)} points): median E/N ratio {st.median(small):.3f}")
    for c, v in crit.items():
        print(f"- {c} stopped by: " + ", ".join(f"{k} {v.count(k)}" for k in sorted(set(v))))
    print()
    print(f"| point | gamma | theta_c | E/N {base} | E/N {new} | ratio | CPU s {base} | CPU s {new} | stop {base} / {new} | edges beyond theta_c {base} / {new} |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for (p, b, n), x in zip(pairs, e):
        def frac(r):
            return f"{float(r['edges_beyond_theta_c']):.0%}" if r["edges_beyond_theta_c"] else ""
        print(f"| {p[6:9]} | {b['fvk']} | {b['theta_c_deg']} | {float(b['energy_after_per_vertex']):.4e} | "
              f"{float(n['energy_after_per_vertex']):.4e} | {x:.3f} | {float(b['cpu_seconds']):.1f} | "
              f"{float(n['cpu_seconds']):.1f} | {b['criterion']} / {n['criterion']} | {frac(b)} / {frac(n)} |")


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--report":
        # quench_compare.py --report CSV BASE NEW
        report(*sys.argv[2:5])
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir")
    ap.add_argument("-o", "--out", required=True)
    ap.add_argument("--case", action="append", required=True)
    ap.add_argument("--limit", type=int, default=0, help="first N points only")
    ap.add_argument("--keep", help="keep each quenched file as KEEP/<point>_<case>.h5")
    a = ap.parse_args()

    cases = []
    for c in a.case:
        name, rest = c.split("=", 1)
        parts = rest.split(",")
        cases.append((name, parts[0], parts[1:]))
    points = sorted(p for p in os.listdir(a.dir) if p.startswith("point_") and p.endswith(".h5"))
    if a.limit:
        points = points[: a.limit]
    done = set()
    if os.path.exists(a.out):
        with open(a.out) as fh:
            done = {(r["point"], r["case"]) for r in csv.DictReader(fh)}
    new = not os.path.exists(a.out)
    out = open(a.out, "a", newline="")
    w = csv.DictWriter(out, FIELDS)
    if new:
        w.writeheader()
    tmp = tempfile.mkdtemp(prefix="quench_compare_")
    for p in points:
        src = os.path.join(a.dir, p)
        run = vesica.open(src)
        scene = run.attrs["scene"]
        n = run.n_vertices
        sc = tomllib.loads(scene)
        scene_path = os.path.join(tmp, "scene.toml")
        # Without the quench keys, so that binaries from before them read it too; each
        # case sets the ones it means.
        with open(scene_path, "w") as fh:
            fh.writelines(l + "\n" for l in scene.splitlines()
                          if not l.startswith(("quench_method", "quench_energy_tolerance")))
        for name, binary, sets in cases:
            if (p, name) in done:
                continue
            res = os.path.join(a.keep or tmp, f"{p[:-3]}_{name}.h5")
            if a.keep:
                os.makedirs(a.keep, exist_ok=True)
            cmd = [binary, "run", scene_path, "-o", res, "--force", "-q", "--threads", "1",
                   "--set", f"initial.from={os.path.abspath(src)}",
                   "--set", "sampler.sweeps=1",
                   "--set", "sampler.schedule.kind=constant",
                   "--set", "sampler.schedule.t_start=0.0",
                   "--set", "sampler.quench=true"]
            for s in sets:
                cmd += ["--set", s]
            t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
            r = subprocess.run(cmd, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
            if r.returncode != 0:
                sys.exit(f"{p} {name}: exit {r.returncode}\n{r.stderr}")
            done_run = vesica.open(res)
            q = done_run.quench()
            crit = ""
            if "criterion" in q:
                crit = str(q["criterion_names"]).split()[int(q["criterion"][0])]
            row = {
                "point": p,
                "fvk": sc["material"].get("fvk", ""),
                "theta_c_deg": sc["energy"].get("theta_c_deg", ""),
                "case": name,
                "wall_seconds": f"{wall:.3f}",
                "cpu_seconds": f"{cpu:.3f}",
                "energy_before_per_vertex": q["energy_before/total"][0] / n,
                "energy_after_per_vertex": done_run.final(0).energy["total"] / n,
                "iterations": int(q["iterations"][0]),
                "criterion": crit or ("force" if q["converged"][0] else "cap"),
                "max_force": q["max_force"][0],
                "max_subgradient": q["max_subgradient"][0] if "max_subgradient" in q else "",
                "converged": int(q["converged"][0]),
                "edges_beyond_theta_c": beyond_theta_c(done_run),
            }
            w.writerow(row)
            out.flush()
            print(f"{p} {name}: {wall:.1f} s wall, {cpu:.1f} s CPU, E/N {row['energy_before_per_vertex']:.4e} -> "
                  f"{row['energy_after_per_vertex']:.4e}, {row['iterations']} it, {row['criterion']}",
                  flush=True)


if __name__ == "__main__":
    main()
