#!/usr/bin/env python3
"""Executes a notebook with nbclient, as a test does.

    python3 python/tests/run_notebook.py NOTEBOOK.ipynb OUTDIR

The notebook runs with its own directory as the working directory and
VESICA_NOTEBOOK_OUT=OUTDIR (where it writes its run file and pictures); the executed
copy is saved as OUTDIR/<name>.executed.ipynb. Fails (exit 1, the cell's traceback
printed) if a cell raises; checks that the pictures came out as PNG outputs.
"""
import os
import sys

import nbformat
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError


def main():
    path, out = sys.argv[1:3]
    os.environ["VESICA_NOTEBOOK_OUT"] = os.path.abspath(out)
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": os.path.dirname(os.path.abspath(path))}})
    try:
        client.execute()
    except CellExecutionError as e:
        print(f"{path}: a cell failed:\n{e}", file=sys.stderr)
        return 1
    finally:
        name = os.path.splitext(os.path.basename(path))[0]
        nbformat.write(nb, os.path.join(out, f"{name}.executed.ipynb"))
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", []))
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]
    if errors:
        print(f"{path}: error outputs: {errors}", file=sys.stderr)
        return 1
    cells = sum(c.cell_type == "code" for c in nb.cells)
    print(f"{path}: {cells} code cells executed, {images} PNG outputs")
    return 0 if images >= 3 else 1


if __name__ == "__main__":
    sys.exit(main())
