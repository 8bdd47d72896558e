#!/usr/bin/env python3
"""The speed-accuracy trade: annealing, annealing + quench, tempering, tempering + quench
at equal CPU budgets, over several seeds, on bundled scenes.

A budget is a number of sweeps summed over all chains (one sweep = N attempted moves), so
every method gets the same number of attempted moves; every run uses one thread, and the
CPU seconds reported are each run's measured wall time on one core. Annealing cools
linearly from the scene's t_start to 0; tempering runs `--replicas` chains on a geometric
ladder from t_start/100 to t_start, scaled linearly to 0 over the run (tempering while
annealing), and reports its best slot.

    python3 lab/scripts/trade.py --out lab/trade            # ~10 min on 2 cores
    python3 lab/scripts/trade.py --budgets 4000 --seeds 1 --out /tmp/trade   # a quick look

Writes OUT.csv (one row per run), OUT_table.md (the summary table) and OUT.png.
"""
import argparse
import concurrent.futures as cf
import csv
import os
import subprocess
import sys
import tempfile

import numpy as np
import vesica

SYSTEMS = {
    # name: (scene, t_start of the anneal / top of the ladder)
    "buckled (12,3), gamma 3500": ("runs/quickstart.toml", 1e-3),
    "two-component (12,3), 5% soft": ("runs/two_component.toml", 1e-3),
}
METHODS = ["anneal", "anneal + quench", "tempering", "tempering + quench"]


def run_one(binary, system, method, budget, seed, replicas, workdir):
    scene, t_top = SYSTEMS[system]
    out = os.path.join(workdir, f"{abs(hash((system, method, budget, seed)))}.h5")
    tempering = method.startswith("tempering")
    sets = [
        f"sampler.quench={'true' if method.endswith('quench') else 'false'}",
        "output.sample_every=1000000", "output.frame_every=1000000",
        "output.checkpoint_every=1000000",
        "sampler.schedule.kind=\"linear\"", "sampler.schedule.t_end=0.0",
    ]
    if tempering:
        sets += [
            "sampler.kind=\"tempering\"", f"sampler.replicas={replicas}",
            f"sampler.sweeps={budget // replicas}", f"sampler.t_min={t_top / 1.3}",
            f"sampler.t_max={t_top}", "sampler.exchange_every=10",
            "sampler.schedule.t_start=1.0",
        ]
    else:
        sets += ["sampler.kind=\"anneal\"", f"sampler.sweeps={budget}",
                 f"sampler.schedule.t_start={t_top}"]
    # lab/trade.md was measured with the random sweep order (the default until
    # lab/performance.md's measurements): pinned so that it remakes.
    sets.append('sampler.order="random"')
    cmd = [binary, "run", scene, "-o", out, "--force", "-q", "--threads", "1", "--seed", str(seed)]
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    run = vesica.open(out)
    attrs = run.attrs
    n = int(attrs["n_vertices"])
    best = min(run.final(k).energy["total"] for k in range(run.n_slots)) / n
    wall = float(attrs["wall_seconds"])
    ex = run.exchange()
    acc = ex["pairs"]["acceptance"].tolist() if ex is not None else []
    os.remove(out)
    return dict(system=system, method=method, budget=budget, seed=seed, energy_per_vertex=best,
                cpu_seconds=wall, exchange_acceptance=" ".join(f"{a:.2f}" for a in acc))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="output prefix (writes .csv, .md, .png)")
    ap.add_argument("--budgets", type=int, nargs="+", default=[16000, 64000], help="sweeps summed over chains")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--replicas", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--vesica", default="target/release/vesica")
    a = ap.parse_args()
    if not os.path.exists(a.vesica):
        sys.exit(f"trade.py: {a.vesica} not found: build with cargo build --release")
    rows = []
    with tempfile.TemporaryDirectory() as work, cf.ThreadPoolExecutor(a.jobs) as pool:
        jobs = [pool.submit(run_one, a.vesica, s, m, b, seed, a.replicas, work)
                for s in SYSTEMS for m in METHODS for b in a.budgets for seed in a.seeds]
        for j in cf.as_completed(jobs):
            rows.append(j.result())
            r = rows[-1]
            print(f"{r['system']:32s} {r['method']:20s} budget {r['budget']:7d} seed {r['seed']}: "
                  f"E/N {r['energy_per_vertex']:.9f}  {r['cpu_seconds']:.1f} s", flush=True)
    rows.sort(key=lambda r: (r["system"], METHODS.index(r["method"]), r["budget"], r["seed"]))
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with open(a.out + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    lines = ["| system | method | budget (sweeps) | CPU s (mean) | E/N mean | E/N best | E/N spread (max-min) |",
             "|---|---|---|---|---|---|---|"]
    for s in SYSTEMS:
        for b in a.budgets:
            for m in METHODS:
                sel = [r for r in rows if r["system"] == s and r["method"] == m and r["budget"] == b]
                e = np.array([r["energy_per_vertex"] for r in sel])
                t = np.mean([r["cpu_seconds"] for r in sel])
                lines.append(f"| {s} | {m} | {b} | {t:.1f} | {e.mean():.9f} | {e.min():.9f} | {e.max() - e.min():.2e} |")
    with open(a.out + "_table.md", "w") as f:
        f.write("\n".join(lines) + "\n")
    print("\n".join(lines))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(SYSTEMS), figsize=(6 * len(SYSTEMS), 4.5), squeeze=False)
    for ax, s in zip(axes[0], SYSTEMS):
        e_ref = min(r["energy_per_vertex"] for r in rows if r["system"] == s)
        for k, m in enumerate(METHODS):
            sel = [r for r in rows if r["system"] == s and r["method"] == m]
            t = np.array([r["cpu_seconds"] for r in sel])
            e = np.array([r["energy_per_vertex"] for r in sel]) - e_ref
            ax.scatter(t, e + 1e-12, s=18, color=f"C{k}", alpha=0.6)
            means = [(np.mean([r["cpu_seconds"] for r in sel if r["budget"] == b]),
                      np.mean([r["energy_per_vertex"] for r in sel if r["budget"] == b]) - e_ref)
                     for b in a.budgets]
            ax.plot(*zip(*means), "-o", color=f"C{k}", label=m)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU seconds per run (one core)")
        ax.set_ylabel("E/N above the best found")
        ax.set_title(s)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(a.out + ".png", dpi=120)


if __name__ == "__main__":
    main()
