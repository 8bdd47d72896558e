#!/usr/bin/env python3
"""Diagnostics of a parallel-tempering run (a vesica file with an /exchange group).

Panels:
  pair acceptance   accepts / attempts of each neighbouring pair (slot s, s+1), with the
                    0.2-0.3 guide band; the worst pair in red; bars of pairs never
                    attempted are hatched. With an adaptive ladder these counts restart
                    at the end of the burn-in (they describe the frozen ladder).
  f(T)              the up-fraction against each slot's base temperature (/exchange/ladder),
                    with the feedback-optimal reference f = 1 - s/(R-1), linear in the slot
                    index (Katzgraber et al. 2006); below it, round trips per replica.
  replica flow      the slot of every replica at each sample (inverted /samples/replica):
                    the random walk in temperature. Exchanges between two samples are not
                    stored, so the walk is seen only at the sample cadence.
  ladder            slot temperatures against sweep (/samples/temperature), and the ladder's
                    shape with the schedule's common factor divided out:
                    log(T_s/T_0) / log(T_{R-1}/T_0), which is s/(R-1) for a geometric ladder
                    and moves only during an adaptive burn-in.

(A command line over vesica.Run.plot_tempering of the Python package in python/.)
"""
import argparse
import os

import matplotlib
matplotlib.use("Agg")

import vesica  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="OUT.h5", help="vesica output file of a tempering run")
    p.add_argument("-o", "--output", required=True, help="image to write, .png or .pdf")
    a = p.parse_args()
    if os.path.splitext(a.output)[1].lower() not in (".png", ".pdf"):
        p.error("-o must end in .png or .pdf")
    vesica.open(a.file).plot_tempering(out=a.output)
    return 0


if __name__ == "__main__":
    vesica.run_main(main)
