#!/usr/bin/env python3
"""Whole sweep points (anneal + quench) by two binaries, alternated, with each child's CPU.

    python3 lab/scripts/whole_points.py --sweep runs/fig6_paper.toml --old OLD/vesica \
        --new ./target/release/vesica --out whole.csv 92 16 101 [--set KEY=VALUE ...]

Each point I runs as `BINARY sweep SWEEP -o whole_<name> --task-index I -q --force`. To
compare quenches on a sweep file that pins one (runs/fig6_paper.toml pins
`sampler.quench_method = "fire"`), give a copy without the pin.
"""

import argparse
import csv
import resource
import subprocess
import time


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("points", nargs="+")
    ap.add_argument("--sweep", required=True)
    ap.add_argument("--old", required=True)
    ap.add_argument("--new", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    with open(a.out, "a", newline="") as fh:
        w = csv.writer(fh)
        for idx in a.points:
            for name, binary in (("old", a.old), ("new", a.new)):
                c0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
                r = subprocess.run([binary, "sweep", a.sweep, "-o", f"whole_{name}",
                                    "--task-index", idx, "-q", "--force"],
                                   capture_output=True, text=True)
                c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                cpu = c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime
                w.writerow([idx, name, f"{time.perf_counter() - t0:.2f}", f"{cpu:.2f}", r.returncode])
                fh.flush()
                print(idx, name, f"{cpu:.1f} s CPU", "exit", r.returncode, flush=True)


if __name__ == "__main__":
    main()
