#!/usr/bin/env python3
"""Writes docs/examples/quickstart.ipynb from the cells below, executed, with its outputs
(so that its figures show where it is browsed, e.g. on GitHub): edit here, run

    python3 python/tests/make_quickstart_notebook.py          # needs target/release/vesica

and commit both. The notebook runs in a temporary directory with this tree's package
(PYTHONPATH=python) and binary (vesica.binary(): $VESICA, the PATH, target/release).

    python3 python/tests/make_quickstart_notebook.py --no-execute -o OUT.ipynb

writes it without outputs instead (the test compares its cells with the committed ones).
"""
import argparse
import os
import sys
import tempfile

import nbformat as nbf

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, os.pardir, os.pardir))
NOTEBOOK = os.path.join(ROOT, "docs", "examples", "quickstart.ipynb")

nb = nbf.v4.new_notebook()
md, code = nbf.v4.new_markdown_cell, nbf.v4.new_code_cell
cells = [
md("""# vesica quickstart in Python

Runs a small version of `runs/quickstart.toml` (a (12,3) icosadeltahedron, N = 1892, annealed at
Foppl-von Karman number 3500; 2 000 sweeps instead of 50 000, a few seconds) with the `vesica`
binary, then explores the output file with the `vesica` Python package.

It works from any directory: copy it anywhere. What it needs:

- the Python package: `pip install ./python` from the repository root (or `scripts/setup.sh`);
  the scene ships with it (`vesica.example("quickstart.toml")`);
- the binary, found by `vesica.binary()`: the environment variable `VESICA`, else `vesica` on
  the PATH (`cargo install --path .` in the repository), else `target/release/vesica` of the
  repository the package was imported from.

The output goes to `$VESICA_NOTEBOOK_OUT` (default: the notebook's working directory)."""),
code("""import os, pathlib, subprocess
import vesica

exe = vesica.binary()
scene = vesica.example("quickstart.toml")
out_dir = pathlib.Path(os.environ.get("VESICA_NOTEBOOK_OUT", "."))
out = out_dir / "quickstart.h5"
short = ["--set", "sampler.sweeps=2000", "--set", "output.frame_every=200"]
print("vesica run", scene.name, "-o", out.name, *short)
print(subprocess.run([exe, "run", scene, "-o", out, "--force", *short],
                     check=True, capture_output=True, text=True).stdout)"""),
md("## Open the file\n\n`vesica.open` checks that the file is a vesica file and returns a `Run`. "
   "Each method opens the file read-only and closes it again."),
code("""import numpy as np
import vesica

run = vesica.open(out)
run"""),
code("""a = run.attrs
print(f"status {a['status']}, N = {a['n_vertices']}, gamma = {a['gamma']:.0f}, terms: {run.terms}")
run.scene["material"], run.scene["sampler"]["schedule"]"""),
md("## Samples as a DataFrame\n\nOne row per (sample, temperature slot); energies are totals over the shell."),
code("""df = run.samples()
df["e_per_vertex"] = df["total"] / a["n_vertices"]
df.tail()"""),
code("""%matplotlib inline
import matplotlib.pyplot as plt

fig, ax = plt.subplots(1, 2, figsize=(10, 3.5), layout="constrained")
for term in run.terms + ["total"]:
    ax[0].plot(df["step"], df[term] / a["n_vertices"], label=term)
ax[0].set(xlabel="sweep", ylabel="E / N", title="energy per vertex")
ax[0].legend()
ax[1].plot(df["step"], df["acceptance_displacement"])
ax[1].set(xlabel="sweep", ylabel="accepted fraction", title="displacement acceptance")
fig.savefig(out_dir / "quickstart_energy.png", dpi=110)"""),
md("## Frames and the final state as numpy arrays\n\nThe asphericity "
   "<(R_i - <R>)^2> / <R>^2 of every stored frame: it grows as the shell buckles."),
code("""steps, x, types = run.frames(0)          # (K,), (K,N,3), (K,N)
r = np.linalg.norm(x - x.mean(axis=1, keepdims=True), axis=2)
asphericity = r.var(axis=1) / r.mean(axis=1) ** 2
fin = run.final(0)
print(x.shape, "final E/N =", fin.energy["total"] / a["n_vertices"])
dict(zip(steps.tolist(), asphericity.round(6).tolist()))"""),
md("## The mesh\n\nTriangles are counter-clockwise seen from outside; `defect_flag` marks the twelve "
   "five-fold vertices."),
code("""m = run.mesh()
valence = np.bincount(m.edges.ravel(), minlength=len(m.defect_flag))
print(m.triangles.shape, m.edges.shape, "defects:", m.defects)
assert (valence[m.defect_flag == 1] == 5).all() and (valence[m.defect_flag == 0] == 6).all()"""),
md("## Pictures\n\nThe same renderers as `scripts/snapshot.py` and `scripts/plot_run.py`; each returns "
   "a matplotlib Figure and saves it when given `out`."),
code("""run.snapshot(0, out=out_dir / "quickstart_snapshot.png")"""),
code("""run.plot()"""),
md("## Shape analysis\n\n`vesica analyze` prints its report and stores it in the file; `run.analysis(slot)` "
   "reads it back. An icosahedron has 20 faces: `large_facet_count` counts the facets of at least a "
   "quarter of a face, `facet_count` also the small regions that creases enclose, and a face whose "
   "ridge has a gap merges with its neighbour; the printed report says so in a note. The class "
   "rests on the defects, the ridges and `corner_sharpness`."),
code("""text = subprocess.run([exe, "analyze", out], check=True, capture_output=True, text=True).stdout
print("\\n".join(l for l in text.splitlines() if l.lstrip().startswith(("class:", "facets", "note:"))))
rep = run.analysis(0)
{k: rep[k] for k in ("shape_class", "corner_sharpness", "large_facet_count", "facet_count",
                     "asphericity", "reduced_volume")}"""),
md("## Interactive view\n\nWith pyvista or k3d installed, `run.view(0)` opens a 3-D view; otherwise it "
   "says what to install."),
code("""try:
    run.view(0)
except vesica.NoViewer as e:
    print(e)"""),
]
nb["cells"] = cells
nb["metadata"] = {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
                  "language_info": {"name": "python"}}


def execute(notebook):
    """Runs the notebook in a temporary directory with this tree's package and binary;
    fails (exit 1) on a cell that raises."""
    from nbclient import NotebookClient

    env = os.environ
    env["PYTHONPATH"] = os.pathsep.join([os.path.join(ROOT, "python"), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    env.pop("VESICA_NOTEBOOK_OUT", None)
    with tempfile.TemporaryDirectory() as work:
        NotebookClient(notebook, timeout=300, kernel_name="python3", record_timing=False,
                       resources={"metadata": {"path": work}}).execute()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-execute", action="store_true", help="write it without outputs")
    ap.add_argument("-o", "--output", default=NOTEBOOK, help="default: docs/examples/quickstart.ipynb")
    a = ap.parse_args()
    if not a.no_execute:
        execute(nb)
    nbf.write(nb, a.output)
    print(a.output)


if __name__ == "__main__":
    sys.exit(main())
