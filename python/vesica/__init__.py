"""vesica: read, plot and view the HDF5 output of the vesica program.

    import vesica
    run = vesica.open("run.h5")          # checks the file; returns a Run
    run.attrs, run.scene                 # root attributes, resolved scene (dict)
    df = run.samples()                   # pandas DataFrame, one row per (step, slot)
    steps, x, types = run.frames(slot=0) # (K,), (K,N,3), (K,N)
    fin = run.final(0)                   # positions, types, temperature, energy, ...
    mesh = run.mesh()                    # triangles, edges, defects, defect_flag
    run.exchange(), run.analysis(0), run.best(), run.population(), run.quench()   # None when absent
    run.snapshot(0, out="shape.png"); run.plot(out="run.png"); run.view(0)
    vesica.binary(), vesica.example("quickstart.toml")   # the binary, a shipped scene
    vesica.grid_keys("sweep_dir")        # a sweep's grid keys, from DIR/summary.h5
    vesica.to_gsd(run, "shape.gsd", slot=0, all_frames=True)   # HOOMD GSD (gsd package)

The layout of the file is docs/format.md in the vesica repository; this package is
described in docs/users.md. Errors a user can fix raise vesica.VesicaError.
"""
from ._h5 import Config, VesicaError, run_main
from .run import Final, Frames, Mesh, Run, binary, example, grid_keys, open
from .view import NoViewer
from .gsd import to_gsd

__version__ = "0.2.0"  # the binary's (Cargo.toml); tests/cli/python.rs checks
__all__ = ["open", "Run", "Frames", "Final", "Mesh", "Config", "VesicaError", "NoViewer",
           "run_main", "binary", "example", "grid_keys", "to_gsd", "__version__"]
