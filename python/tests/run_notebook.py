#!/usr/bin/env python3
"""Executes a notebook with nbclient, as a test does.

    python3 python/tests/run_notebook.py NOTEBOOK.ipynb [OUTDIR]

The notebook runs with its own directory as the working directory; with OUTDIR, with
VESICA_NOTEBOOK_OUT=OUTDIR (where it writes its run file and pictures), without it where
it is. The executed copy is saved as <OUTDIR or the notebook's directory>/<name>.executed.ipynb.
Fails (exit 1, the cell's traceback printed) if a cell raises; checks that the pictures
came out as PNG outputs.

    python3 python/tests/run_notebook.py --committed NOTEBOOK.ipynb FRESH.ipynb

checks a committed notebook instead: it has outputs (at least 3 PNG pictures, no error,
no absolute path of this machine) and the cells of FRESH (the generator's, unexecuted).
"""
import os
import sys

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError


def pictures(nb):
    return sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
               for o in c.get("outputs", []))


def errors(nb):
    return [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
            if o.get("output_type") == "error"]


def committed(path, fresh):
    nb, want = nbformat.read(path, as_version=4), nbformat.read(fresh, as_version=4)
    problems = []
    if [(c.cell_type, c.source) for c in nb.cells] != [(c.cell_type, c.source) for c in want.cells]:
        problems.append("its cells are not the generator's (run python/tests/make_quickstart_notebook.py)")
    if pictures(nb) < 3:
        problems.append(f"{pictures(nb)} PNG outputs, fewer than 3 (committed without outputs?)")
    if errors(nb):
        problems.append(f"error outputs: {errors(nb)}")
    if any(c.cell_type == "code" and not c.get("outputs") and c.get("execution_count") is None
           for c in nb.cells):
        problems.append("a code cell was not executed")
    text = nbformat.writes(nb)
    for p in ("/tmp/", "/home/", "/root/", os.path.abspath(os.path.join(os.path.dirname(__file__), os.pardir, os.pardir))):
        if p in text:
            problems.append(f"an absolute path ({p}) in its outputs")
    if problems:
        print(f"{path}: " + "; ".join(problems), file=sys.stderr)
        return 1
    print(f"{path}: committed with {pictures(nb)} PNG outputs, the generator's cells")
    return 0


def main():
    if sys.argv[1] == "--committed":
        return committed(*sys.argv[2:4])
    path = sys.argv[1]
    here = os.path.dirname(os.path.abspath(path))
    out = sys.argv[2] if len(sys.argv) > 2 else None
    if out:
        os.environ["VESICA_NOTEBOOK_OUT"] = os.path.abspath(out)
    else:
        os.environ.pop("VESICA_NOTEBOOK_OUT", None)
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": here}})
    try:
        client.execute()
    except CellExecutionError as e:
        print(f"{path}: a cell failed:\n{e}", file=sys.stderr)
        return 1
    finally:
        name = os.path.splitext(os.path.basename(path))[0]
        nbformat.write(nb, os.path.join(out or here, f"{name}.executed.ipynb"))
    if errors(nb):
        print(f"{path}: error outputs: {errors(nb)}", file=sys.stderr)
        return 1
    cells = sum(c.cell_type == "code" for c in nb.cells)
    print(f"{path}: {cells} code cells executed, {pictures(nb)} PNG outputs")
    return 0 if pictures(nb) >= 3 else 1


if __name__ == "__main__":
    sys.exit(main())
