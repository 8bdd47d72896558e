#!/usr/bin/env python3
"""Equal wall time on 2 cores (issue 20): one anneal on both cores (the colour order)
against the ways vesica used the second core before, on the ground-state benchmark's
scenes (lab/scripts/ground_states.py: the same scene texts, scoring and quench).

At budget S (sweeps of one chain of best2), every method costs 2 S sweep-equivalents:

  colour2   one anneal of 2 S sweeps, sampler.order = "colour", --threads 2
  anneal1   the same 2 S-sweep anneal in the benchmark's random order, --threads 1
            (the chain colour2 replaces: same length, one core; its wall is the reference)
  best2     two independent anneals of S sweeps (replicas = 2), --threads 2
  temper2   tempering, 2 slots of S sweeps (the benchmark's ladder rule), --threads 2
  pop8      population annealing, 8 replicas of S / 4 sweeps, --threads 2

Runs one at a time (each takes both cores): run it on an otherwise idle machine, since
wall time is what it measures. Results are cached one JSON line per run in
WORK/results.jsonl, so an interrupted benchmark resumes.

    python3 lab/scripts/equal_wall.py --vesica target/release/vesica --work WORK \\
        [--scenes critical large] [--budgets 1250 3536 10000] [--seeds 8]
    python3 lab/scripts/equal_wall.py --work WORK --analyze-only
    python3 lab/scripts/equal_wall.py --vesica ... --work WORK --quick     # ~1 min smoke run

The report: per scene, method and budget the median wall seconds, the median excess
(E - E_best)/N over the best energy any run of the scene found, the fraction of runs
within the benchmark's target (delta = 0.5% of |E_best/N|), the wall time to reach it
with 99% probability by repeats, and the speed-up over colour2 with a bootstrap 95%
interval (lab/scripts/ground_states_report.py's definitions, wall seconds in place of CPU).
"""
import argparse
import json
import os
import sys

import numpy as np

import ground_states as gs  # lab/scripts/ground_states.py, beside this file
import ground_states_report as rep

METHODS = ["colour2", "anneal1", "best2", "temper2", "pop8"]


def scene_text(scene, method, s, seed):
    """(scene text, threads) of one run at budget s."""
    reps = gs.REPS
    try:
        if method == "colour2":
            return gs.scene_text(scene, "anneal", 2 * s, seed).replace('order = "random"', 'order = "colour"'), 2
        if method == "anneal1":
            return gs.scene_text(scene, "anneal", 2 * s, seed), 1
        gs.REPS = 2  # best2 and temper2: two replicas, the ladder rule for two slots
        if method == "best2":
            return gs.scene_text(scene, "best4", s, seed), 2
        if method == "temper2":
            return gs.scene_text(scene, "temper4", s, seed), 2
        if method == "pop8":
            return gs.scene_text(scene, "pop8", max(1, s // 4), seed), 2
    finally:
        gs.REPS = reps
    raise ValueError(method)


def run_all(a, done):
    os.makedirs(os.path.join(a.work, "runs"), exist_ok=True)
    out = open(os.path.join(a.work, "results.jsonl"), "a")
    for scene in a.scenes:
        for b in a.budgets:
            for seed in range(1, a.seeds + 1):
                # Methods alternate within a seed, so a change of the machine's load hits all.
                for m in METHODS:
                    key = f"{scene}/{m}/{b}/{seed}"
                    if key in done:
                        continue
                    text, threads = scene_text(scene, m, b, seed)
                    path = os.path.join(a.work, "runs", key.replace("/", "_"))
                    cpu, wall, h5 = gs.run_vesica(a.vesica, text, path, threads=threads)
                    row = gs.read_result(h5, gs.SCENES[scene]["n"])
                    os.remove(h5)
                    row.update(key=key, scene=scene, method=m, budget=b, seed=seed, cpu=cpu, wall=wall,
                               threads=threads, load=os.getloadavg()[0])
                    out.write(json.dumps(row) + "\n")
                    out.flush()
                    done[key] = row
                    print(f"{key}: E/N {row['e']:.6e}, wall {wall:.2f} s, cpu {cpu:.2f} s", flush=True)


def report(rows):
    rng = np.random.default_rng(1)
    print("| scene | budget S | method | runs | wall s (median) | excess/N (median) | p(target) | TTT99 wall s | speed-up over colour2 [95%] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scene in sorted({r["scene"] for r in rows}):
        sr = [r for r in rows if r["scene"] == scene]
        eb = min(r["e"] for r in sr)
        delta = rep.DELTA_REL * abs(eb)
        for b in sorted({r["budget"] for r in sr}):
            ref = [r for r in sr if r["budget"] == b and r["method"] == "colour2"]
            for m in METHODS:
                cell = [r for r in sr if r["budget"] == b and r["method"] == m]
                if not cell:
                    continue
                ex = [r["e"] - eb for r in cell]
                wall = [r["wall"] for r in cell]
                p, t, ttt, med = rep.cell_stats(ex, wall, delta)
                sp = ""
                if m != "colour2" and ref:
                    kind, est, lo, hi = rep.speedup(ex, wall, [r["e"] - eb for r in ref], [r["wall"] for r in ref], delta, rng)
                    # speedup() gives TTT(ref) / TTT(m): > 1 means m beats colour2.
                    sp = f"{est:.2f} [{lo:.2f}, {hi:.2f}] ({kind})"
                print(f"| {scene} | {b} | {m} | {len(cell)} | {np.median(wall):.2f} | {med:.3e} | {p:.2f} | "
                      f"{rep.fmt(ttt)} | {sp} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vesica", default="target/release/vesica")
    ap.add_argument("--work", required=True)
    ap.add_argument("--scenes", nargs="+", default=["critical", "large"], choices=list(gs.SCENES))
    ap.add_argument("--budgets", type=int, nargs="+", default=[1250, 3536, 10000])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="critical only, budgets 100 300, 2 seeds")
    ap.add_argument("--analyze-only", action="store_true")
    a = ap.parse_args()
    if a.quick:
        a.scenes, a.budgets, a.seeds = ["critical"], [100, 300], 2
    a.vesica = os.path.abspath(a.vesica)
    path = os.path.join(a.work, "results.jsonl")
    done = {}
    if os.path.exists(path):
        for line in open(path):
            if line.strip():
                r = json.loads(line)
                done[r["key"]] = r
    if not a.analyze_only:
        run_all(a, done)
    report(list(done.values()))


if __name__ == "__main__":
    main()
