#!/usr/bin/env python3
"""Time series of a vesica run against /samples/step.

Panels, top to bottom: total energy per vertex (every slot), each energy term per
vertex (slot 0), slot temperatures, move acceptance (displacement solid, swap
dashed), and |drift| of the incremental energy against a fresh recomputation.
(A command line over vesica.Run.plot of the Python package in python/.)
"""
import argparse
import os

import matplotlib
matplotlib.use("Agg")

import vesica  # noqa: E402


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file", metavar="OUT.h5", help="vesica output file")
    p.add_argument("-o", "--output", required=True, help="image to write, .png or .pdf")
    a = p.parse_args()
    if os.path.splitext(a.output)[1].lower() not in (".png", ".pdf"):
        p.error("-o must end in .png or .pdf")
    vesica.open(a.file).plot(out=a.output)
    return 0


if __name__ == "__main__":
    vesica.run_main(main)
