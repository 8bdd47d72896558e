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

    python3 lab/scripts/anneal_orders.py [--sweeps 20000] [--seeds 4] [--first-seed 1] [--binary target/release/vesica]
        [--scene runs/X.toml ...] [--orders random,sequential] [--set key=value ...]

--scene replaces the three bundled scenes (any scene file, e.g. runs/fig6_paper.toml's
base with --set overrides); --set is passed to every run. Rows also give the median
final E/N and the fraction of seeds whose final shape class (vesica analyze) is the
most common one.
"""
import argparse
import collections
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile

import vesica

HERE = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES = ["quickstart.toml", "critical_angle.toml", "line_tension.toml"]
ORDERS = ["random", "sequential", "blocked"]


def run(binary, scene, order, seed, sweeps, out, sets):
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    extra = [a for kv in sets for a in ("--set", kv)]
    subprocess.run(
        [binary, "run", scene, "-o", out, "-q", "--force",
         "--seed", str(seed), "--set", f"sampler.order={order}",
         "--set", f"sampler.sweeps={sweeps}",
         "--set", f"output.frame_every={sweeps}", "--set", f"output.checkpoint_every={sweeps}"]
        + extra,
        check=True, stdout=subprocess.DEVNULL)
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before
    shape = subprocess.run([binary, "analyze", out, "--json", "--no-write"], check=True,
                           capture_output=True, text=True).stdout
    run = vesica.open(out)
    e = run.final(0).energy["total"] / run.n_vertices
    return e, cpu, json.loads(shape)


def shape_class(report):
    """The class of slot 0 in `vesica analyze --json` output."""
    if isinstance(report, list):
        report = report[0]
    for key in ("class", "shape_class"):
        if key in report:
            return report[key]
    slots = report.get("slots")
    if slots:
        return shape_class(slots[0])
    return "?"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweeps", type=int, default=20000)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--binary", default=os.path.join(HERE, "target/release/vesica"))
    ap.add_argument("--scene", action="append", help="a scene file (repeatable)")
    ap.add_argument("--orders", default=",".join(ORDERS))
    ap.add_argument("--set", action="append", default=[], dest="sets")
    o = ap.parse_args()
    scenes = o.scene or [os.path.join(HERE, "runs", s) for s in SCENES]
    sets = " ".join(o.sets)
    print(f"| scene ({o.sweeps} sweeps{', ' + sets if sets else ''}) | order | "
          f"final E/N (mean +- s.e., {o.seeds} seeds) | median E/N | shape class | CPU s per run |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as d:
        for scene in scenes:
            for order in o.orders.split(","):
                es, cpus, classes = [], [], collections.Counter()
                for seed in range(o.first_seed, o.first_seed + o.seeds):
                    e, cpu, shape = run(o.binary, scene, order, seed, o.sweeps,
                                        os.path.join(d, "o.h5"), o.sets)
                    es.append(e)
                    cpus.append(cpu)
                    classes[shape_class(shape)] += 1
                se = statistics.stdev(es) / len(es) ** 0.5 if len(es) > 1 else float("nan")
                top, count = classes.most_common(1)[0]
                print(f"| {os.path.basename(scene)} | {order} | {statistics.mean(es):.7f} +- "
                      f"{se:.7f} | {statistics.median(es):.7f} | {top} {count}/{len(es)} | "
                      f"{statistics.mean(cpus):.2f} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
