#!/usr/bin/env python3
"""Buckling curve: asphericity of the annealed and quenched (12,3) shell against the
Foppl-von Karman number gamma, with the crossover located.

    python3 scripts/buckling_curve.py -o docs/figures/buckling_curve.png   # ~3 min here

The points run as one `vesica sweep` over runs/buckling.toml (a [[points]] list, one
point per gamma, `--jobs` at a time), each with material.fvk = GAMMA, a shorter anneal
(--sweeps, default 20000), the final quench, and the scene's own seed (so each point is
the run `vesica run SCENE --set material.fvk=GAMMA ...` would make). The asphericity
A = <(R_i - <R>)^2> / <R>^2 of the final vertex distances from the centroid and the
energy per vertex are the sweep summary's columns (summary.csv). The crossover is where
log A rises fastest against log gamma (the maximum of the finite-difference slope), and
is printed with the neighbouring values. Writes the PNG and a CSV of the points beside
it; --keep DIR keeps the sweep (point files and summary) in DIR.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import tomllib

import numpy as np


def scene_seed(scene):
    """The scene's seed as `vesica run` uses it (1 unless the scene gives one)."""
    with open(scene, "rb") as f:
        return int(tomllib.load(f).get("seed", 1))


def sweep_file(scene, gammas, sweeps, seed):
    lines = [
        f"base = {json.dumps(os.path.abspath(scene))}",
        "[set]",
        f'"sampler.sweeps" = {sweeps}',
        '"sampler.quench" = true',
        # docs/figures/buckling_curve.* were made with the random sweep order, the
        # default until lab/performance.md's measurements: pinned so that they remake.
        '"sampler.order" = "random"',
        '"output.frame_every" = 1000000',
        '"output.checkpoint_every" = 1000000',
        '"output.sample_every" = 1000',
    ]
    for g in gammas:
        lines += ["[[points]]", f'"material.fvk" = {float(g)!r}', f"seed = {seed}"]
    return "\n".join(lines) + "\n"


def run_sweep(vesica, scene, gammas, sweeps, seed, jobs, work):
    path = os.path.join(work, "buckling_sweep.toml")
    with open(path, "w") as f:
        f.write(sweep_file(scene, gammas, sweeps, seed))
    out = os.path.join(work, "sweep")
    subprocess.run([vesica, "sweep", path, "-o", out, "--jobs", str(jobs)], check=True,
                   stdout=subprocess.DEVNULL)
    with open(os.path.join(out, "summary.csv"), newline="") as f:
        rows = list(csv.DictReader(f))
    bad = [r for r in rows if r["status"] != "complete" or not r["asphericity"]]
    if bad:
        sys.exit(f"buckling_curve.py: points without a result: {bad}")
    # Each gamma as it was given (10, not 10.0, in the CSV).
    given = {float(g): g for g in gammas}
    return sorted((given[float(r["material.fvk"])], float(r["asphericity"]),
                   float(r["energy_per_vertex"])) for r in rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", required=True, help="PNG (or PDF) to write; a .csv goes beside it")
    ap.add_argument("--scene", default="runs/buckling.toml")
    ap.add_argument("--sweeps", type=int, default=20000)
    ap.add_argument("--gammas", type=float, nargs="+",
                    default=[10, 30, 60, 100, 150, 200, 300, 500, 1000, 2000, 5000, 10000])
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--vesica", default="target/release/vesica")
    ap.add_argument("--seed", type=int, help="seed of every point (default: the scene's)")
    ap.add_argument("--keep", help="run the sweep in this directory and keep it")
    a = ap.parse_args()
    if not os.path.exists(a.vesica):
        sys.exit(f"buckling_curve.py: {a.vesica} not found: build with cargo build --release")
    seed = a.seed if a.seed is not None else scene_seed(a.scene)
    if a.keep:
        os.makedirs(a.keep, exist_ok=True)
        rows = run_sweep(a.vesica, a.scene, a.gammas, a.sweeps, seed, a.jobs, a.keep)
    else:
        with tempfile.TemporaryDirectory() as work:
            rows = run_sweep(a.vesica, a.scene, a.gammas, a.sweeps, seed, a.jobs, work)
    g = np.array([r[0] for r in rows])
    A = np.array([r[1] for r in rows])
    slope = np.diff(np.log(A)) / np.diff(np.log(g))
    k = int(np.argmax(slope))
    cross = float(np.sqrt(g[k] * g[k + 1]))
    for r in rows:
        print(f"gamma {r[0]:8g}  asphericity {r[1]:.4e}  E/N {r[2]:.6e}")
    print(f"crossover: steepest rise of log A between gamma = {g[k]:g} and {g[k+1]:g} "
          f"(slope {slope[k]:.2f}); geometric midpoint {cross:.0f}")
    base = os.path.splitext(a.output)[0]
    os.makedirs(os.path.dirname(os.path.abspath(a.output)), exist_ok=True)
    with open(base + ".csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["gamma", "asphericity", "energy_per_vertex"])
        w.writerows(rows)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.loglog(g, A, "o-", color="C0")
    ax.axvspan(g[k], g[k + 1], color="C1", alpha=0.2, label=f"steepest rise, gamma ~ {cross:.0f}")
    for lo, hi, label in [(1, 150, "sphere"), (200, 1500, "buckled"), (2000, 1e5, "sharp")]:
        ax.axvspan(max(lo, g.min() * 0.8), min(hi, g.max() * 1.25), ymin=0.0, ymax=0.04, color="0.6", alpha=0.5)
        ax.text(np.sqrt(max(lo, g.min()) * min(hi, g.max())), A.min() * 1.1, label, ha="center", fontsize=8, color="0.3")
    ax.set_xlabel("Foppl-von Karman number gamma")
    ax.set_ylabel("asphericity A")
    ax.set_title(f"(12,3) shell, N = 1892: annealed {a.sweeps} sweeps + quench")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(a.output, dpi=130)


if __name__ == "__main__":
    main()
