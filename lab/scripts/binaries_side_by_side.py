#!/usr/bin/env python3
"""Two vesica binaries timed side by side: the same run, alternating A, B, A, B, ...

On a shared machine only a ratio measured this way means something: each round runs A
and then B back to back, and the median of the per-round ratios of CPU seconds (user +
system of the child process) is reported with its quartiles. Used to decide whether a
build option or a code change pays (lab/performance.md), after checking that both give
the same output (scripts/compare_runs.py).

    python3 lab/scripts/binaries_side_by_side.py A B [--rounds 7] -- run SCENE [ARGS...]

The output file is a temporary one; `-o` and `--force -q` are added.
"""
import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile


def cpu_seconds(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main():
    argv = sys.argv[1:]
    if "--" not in argv:
        sys.exit(__doc__)
    cut = argv.index("--")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--rounds", type=int, default=7)
    o = ap.parse_args(argv[:cut])
    args = argv[cut + 1:]
    ratios, ta, tb = [], [], []
    with tempfile.TemporaryDirectory() as d:
        out = os.path.join(d, "o.h5")
        for _ in range(o.rounds):
            a = cpu_seconds([o.a] + args + ["-o", out, "--force", "-q"])
            b = cpu_seconds([o.b] + args + ["-o", out, "--force", "-q"])
            ta.append(a)
            tb.append(b)
            ratios.append(a / b)
            print(f"A {a:.2f} s  B {b:.2f} s  A/B {a / b:.3f}", flush=True)
    q = statistics.quantiles(ratios, n=4) if len(ratios) > 1 else [ratios[0]] * 3
    print(f"median CPU s: A {statistics.median(ta):.2f}, B {statistics.median(tb):.2f}; "
          f"A/B median {statistics.median(ratios):.3f} (quartiles {q[0]:.3f} - {q[2]:.3f}, "
          f"{o.rounds} rounds)")


if __name__ == "__main__":
    main()
