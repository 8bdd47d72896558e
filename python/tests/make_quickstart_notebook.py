#!/usr/bin/env python3
"""Writes docs/examples/quickstart.ipynb (without outputs) from the cells below: edit
here, run `python3 python/tests/make_quickstart_notebook.py`, commit both."""
import os

import nbformat as nbf
nb = nbf.v4.new_notebook()
md, code = nbf.v4.new_markdown_cell, nbf.v4.new_code_cell
cells = [
md("""# vesica quickstart in Python

Runs a small version of `runs/quickstart.toml` (a (12,3) icosadeltahedron, N = 1892, annealed at
Foppl-von Karman number 3500; 2 000 sweeps instead of 50 000, a few seconds) with the `vesica`
binary, then explores the output file with the `vesica` Python package (`pip install ./python`
from the repository root, or `scripts/setup.sh`).

The binary is taken from the environment variable `VESICA`, else `target/release/vesica` of the
repository, else `vesica` on the PATH. The output goes to `$VESICA_NOTEBOOK_OUT` (default: the
current directory)."""),
code("""import os, pathlib, shutil, subprocess

here = pathlib.Path.cwd()
repo = pathlib.Path(os.environ.get("VESICA_REPO") or
                    next(p for p in [here, *here.parents] if (p / "runs" / "quickstart.toml").exists()))
exe = os.environ.get("VESICA") or next(
    (str(p) for p in [repo / "target" / "release" / "vesica"] if p.exists()), shutil.which("vesica"))
out_dir = pathlib.Path(os.environ.get("VESICA_NOTEBOOK_OUT", here))
out = out_dir / "quickstart.h5"
cmd = [exe, "run", str(repo / "runs" / "quickstart.toml"), "-o", str(out), "--force",
       "--set", "sampler.sweeps=2000", "--set", "output.frame_every=200"]
print(" ".join(cmd))
print(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)"""),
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
md("## Shape analysis\n\n`vesica analyze` stores its report in the file; `run.analysis(slot)` reads it back."),
code("""subprocess.run([exe, "analyze", str(out)], check=True, capture_output=True)
rep = run.analysis(0)
{k: rep[k] for k in ("shape_class", "asphericity", "reduced_volume", "facet_count")}"""),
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
nbf.write(nb, os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, os.pardir,
                           "docs", "examples", "quickstart.ipynb"))
