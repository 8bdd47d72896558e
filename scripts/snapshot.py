#!/usr/bin/env python3
"""Shaded 3-D snapshot of one vesicle configuration from a vesica HDF5 file.

Faces of type-0 vertices are blue-grey, faces touching a soft vertex (type != 0)
yellow, and the twelve five-fold defects are red dots. (A command line over
vesica.Run.snapshot of the Python package in python/.)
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
    p.add_argument("--slot", type=int, default=0, help="temperature slot (0 = coldest; default 0)")
    p.add_argument("--frame", type=int, help="use /frames entry F (negative counts from the end) "
                                             "instead of the final configuration")
    p.add_argument("--elev", type=float, default=20.0, help="view elevation in degrees (default 20)")
    p.add_argument("--azim", type=float, default=-60.0, help="view azimuth in degrees (default -60)")
    a = p.parse_args()
    if os.path.splitext(a.output)[1].lower() not in (".png", ".pdf"):
        p.error("-o must end in .png or .pdf")
    vesica.open(a.file).snapshot(a.slot, a.frame, out=a.output, elev=a.elev, azim=a.azim)
    return 0


if __name__ == "__main__":
    vesica.run_main(main)
