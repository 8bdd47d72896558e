"""Interactive 3-D view of one configuration, with pyvista (preferred) or k3d.

Neither is a dependency of the package: install one (``pip install pyvista`` or
``pip install k3d``) to use ``run.view()``. Without them ``run.view()`` raises
NoViewer, whose message says what to install; ``run.snapshot()`` needs neither.
"""
import importlib.util

import numpy as np


class NoViewer(ImportError):
    """Neither pyvista nor k3d is installed."""


MESSAGE = ("run.view() needs pyvista (pip install pyvista) or k3d (pip install k3d), and "
           "neither is installed; for a static picture use run.snapshot()")


def available():
    """The viewer backends installed, in order of preference: a subset of ["pyvista", "k3d"]."""
    return [m for m in ("pyvista", "k3d") if importlib.util.find_spec(m) is not None]


def polydata(cfg):
    """A pyvista.PolyData of a configuration (run.config()) with point arrays
    "type" and "defect" (1 at the twelve five-fold vertices)."""
    import pyvista as pv

    tri = np.asarray(cfg.triangles, np.int64)
    faces = np.hstack([np.full((len(tri), 1), 3, np.int64), tri]).ravel()
    mesh = pv.PolyData(np.asarray(cfg.positions, float), faces)
    mesh.point_data["type"] = np.asarray(cfg.types, np.int32)
    flag = np.zeros(len(cfg.positions), np.int32)
    flag[cfg.defects] = 1
    mesh.point_data["defect"] = flag
    return mesh


def view(run, slot=0, frame=None, backend=None, scalars="type", **kw):
    """Show slot `slot` (final state, or stored frame `frame`) interactively.

    backend: "pyvista", "k3d" or None (the first installed). scalars: "type" or
    "defect", the per-vertex colouring. Extra keywords go to pyvista's Plotter.add_mesh.
    Returns the pyvista Plotter (already shown) or the k3d Plot (display it in Jupyter).
    """
    have = available()
    if backend is None:
        if not have:
            raise NoViewer(MESSAGE)
        backend = have[0]
    if backend not in ("pyvista", "k3d"):
        raise ValueError(f"backend {backend!r}: expected 'pyvista' or 'k3d'")
    if backend not in have:
        raise NoViewer(f"backend {backend!r} is not installed (pip install {backend})")
    if scalars not in ("type", "defect"):
        raise ValueError(f"scalars {scalars!r}: expected 'type' or 'defect'")
    cfg = run.config(slot, frame)
    if backend == "pyvista":
        import pyvista as pv

        p = pv.Plotter()
        p.add_mesh(polydata(cfg), scalars=scalars, show_edges=kw.pop("show_edges", True),
                   cmap=kw.pop("cmap", "cividis"), **kw)
        p.add_title(cfg.title(), font_size=10)
        p.show()
        return p
    import k3d

    values = cfg.types if scalars == "type" else np.isin(np.arange(len(cfg.positions)), cfg.defects)
    plot = k3d.plot()
    plot += k3d.mesh(np.asarray(cfg.positions, np.float32), np.asarray(cfg.triangles, np.uint32),
                     attribute=np.asarray(values, np.float32), color_range=[0, max(1, int(np.max(values)))],
                     wireframe=False)
    return plot
