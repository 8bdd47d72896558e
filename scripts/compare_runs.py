#!/usr/bin/env python3
"""Compare two vesica output files dataset by dataset, bit for bit (NaN equal to NaN).

Used to check that a refactor leaves results unchanged: run one scene with the old and
the new binary and compare. Exit 0 if every dataset present in both is identical and
none is missing from either (attributes, which hold wall-clock figures, are ignored).

It walks the files with plain h5py on purpose: it compares every dataset whatever its
name, including ones the vesica package does not know (a newer or an older layout), so
it reads below the package's named readers (vesica.open checks each file first).

    python3 scripts/compare_runs.py old.h5 new.h5 [--ignore-missing]
"""
import argparse
import sys

import h5py
import numpy as np
import vesica


def datasets(path):
    vesica.open(path)  # a vesica file (the package's check and its error message)
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return out


def same(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.dtype.kind == "f" and b.dtype.kind == "f":
        return np.array_equal(a, b, equal_nan=True)
    return np.array_equal(a, b)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--ignore-missing", action="store_true",
                    help="compare only the datasets both files have (a newer version adds some)")
    o = ap.parse_args()
    a, b = datasets(o.a), datasets(o.b)
    missing = sorted(set(a) ^ set(b))
    differ = sorted(k for k in set(a) & set(b) if not same(a[k], b[k]))
    print(f"{o.a} vs {o.b}: {len(set(a) & set(b))} common datasets, "
          f"{len(differ)} differ {differ}, {len(missing)} in one only {missing}")
    sys.exit(1 if differ or (missing and not o.ignore_missing) else 0)


if __name__ == "__main__":
    vesica.run_main(main)
