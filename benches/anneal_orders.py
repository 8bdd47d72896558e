#!/usr/bin/env python3
"""The bundled anneals with each sweep order: final energy per vertex and CPU seconds.

For the families whose energy never settles at a fixed temperature within reach (a
critical-angle shell facets, soft vertices gather on the defects), an integrated
autocorrelation time is not defined; what a user gets from an order is the energy an
anneal reaches and what it costs. This runs runs/quickstart.toml (one type,
Seung-Nelson, buckling), runs/critical_angle.toml (with its quench) and
runs/line_tension.toml (two types, swaps, line tension), shortened to SWEEPS sweeps,
with every order and SEEDS seeds, and prints one markdown row per scene and order:
mean final E/N with its standard error over the seeds, and the mean user CPU seconds
of a run (the whole process: setup, output and quench included).

    python3 benches/anneal_orders.py [--sweeps 20000] [--seeds 4] [--binary target/release/vesica]
"""
import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile

import h5py

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = ["quickstart.toml", "critical_angle.toml", "line_tension.toml"]
ORDERS = ["random", "sequential", "blocked"]


def run(binary, scene, order, seed, sweeps, out):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    subprocess.run(
        [binary, "run", os.path.join(HERE, "runs", scene), "-o", out, "-q", "--force",
         "--seed", str(seed), "--set", f"sampler.order={order}",
         "--set", f"sampler.sweeps={sweeps}",
         "--set", f"output.frame_every={sweeps}", "--set", f"output.checkpoint_every={sweeps}"],
        check=True, stdout=subprocess.DEVNULL)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
    with h5py.File(out) as f:
        e = float(f["final/energy/total"][0]) / int(f.attrs["n_vertices"])
    return e, cpu


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", type=int, default=20000)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--binary", default=os.path.join(HERE, "target/release/vesica"))
    o = ap.parse_args()
    print(f"| scene ({o.sweeps} sweeps) | order | final E/N (mean +- s.e., {o.seeds} seeds) | CPU s per run |")
    print("|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for scene in SCENES:
            for order in ORDERS:
                es, cpus = [], []
                for seed in range(1, o.seeds + 1):
                    e, cpu = run(o.binary, scene, order, seed, o.sweeps, os.path.join(d, "o.h5"))
                    es.append(e)
                    cpus.append(cpu)
                se = statistics.stdev(es) / len(es) ** 0.5 if len(es) > 1 else float("nan")
                print(f"| {scene} | {order} | {statistics.mean(es):.6f} +- {se:.6f} | "
                      f"{statistics.mean(cpus):.2f} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
