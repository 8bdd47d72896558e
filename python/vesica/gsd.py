"""HOOMD-blue's GSD format (through the ``gsd`` package) for OVITO, freud, MDAnalysis
and HOOMD itself: ``vesica.to_gsd(run, "shape.gsd")``.

Each GSD frame holds the vertices as particles (position, float32 as GSD stores it;
typeid = the vertex type index, types = the file's type names), the mesh's edges as
bonds (one bond type "edge"), ``configuration.step`` = the sweep count, and a cubic
box (dimensions = 3) large enough to hold every written configuration with one rest
length to spare; the shell is not periodic. The defect flag (1 on the twelve
five-fold vertices) is the per-particle log quantity ``particles/defect``.
"""
import os

import numpy as np

from . import _h5
from ._h5 import VesicaError, VesicaValueError


def to_gsd(run, out, slot=0, frame=None, all_frames=False, force=False):
    """Write `slot` of `run` (a vesica.Run or the path of a vesica file) to the GSD file
    `out` and return its path.

    As ``vesica export``: by default the final state; ``frame=k`` the stored frame k
    (negative from the end); ``all_frames=True`` every stored frame, one GSD frame each.
    An existing `out` is refused unless ``force=True``; the file is written beside its
    target and renamed into place, so an error leaves no partial file.
    """
    try:
        import gsd.hoomd
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise VesicaError("to_gsd needs the gsd package: pip install gsd") from e
    if all_frames and frame is not None:
        raise VesicaValueError("choose one of frame=k and all_frames=True")
    path = os.fspath(run.path if hasattr(run, "path") else run)
    out = os.fspath(out)
    if os.path.isdir(out):
        raise _h5.VesicaIsADirectoryError(f"{out}: is a directory")
    if os.path.exists(out) and not force:
        raise VesicaError(f"{out}: already exists (force=True overwrites); nothing written")
    swmr = bool(getattr(run, "swmr", False))
    f = _h5.open_file(path, swmr=swmr)
    try:
        r = _h5.n_slots(f)
        slot = _h5.check_index("slot", slot, r, allow_negative=False)
        names = [s for s in _h5.attr_str(f, "type_names", "").split(",") if s]
        edges = _h5.dataset(f, "mesh/edges")[()].astype(np.uint32)
        defects = _h5.dataset(f, "mesh/defects")[()]
        configs = []  # (step, positions, types)
        if all_frames:
            k = _h5.frame_count(f)
            steps = f["frames/step"][:k]
            for i in range(k):
                configs.append((int(steps[i]), f["frames/positions"][i, slot],
                                f["frames/types"][i, slot]))
        else:
            c = _h5.read_config(f, slot, frame)
            configs.append((c.step, c.positions, c.types))
    finally:
        f.close()
    n = len(configs[0][1]) if configs else 0
    flag = np.zeros(n, np.uint8)
    flag[defects] = 1
    ntypes = max([len(names)] + [int(t.max()) + 1 for _, _, t in configs if len(t)])
    types = names + [f"type{i}" for i in range(len(names), ntypes)]
    # One box for every frame: twice the largest |coordinate|, plus one rest length.
    reach = max([float(np.abs(x).max()) for _, x, _ in configs if len(x)] + [0.0])
    box = 2.0 * reach + 1.0

    tmp = f"{out}.tmp{os.getpid()}"
    try:
        with gsd.hoomd.open(name=tmp, mode="w") as traj:
            for step, x, t in configs:
                fr = gsd.hoomd.Frame()
                fr.configuration.step = int(step or 0)
                fr.configuration.dimensions = 3
                fr.configuration.box = [box, box, box, 0.0, 0.0, 0.0]
                fr.particles.N = n
                fr.particles.types = types
                fr.particles.typeid = np.asarray(t, np.uint32)
                fr.particles.position = np.asarray(x, np.float32)
                fr.bonds.N = len(edges)
                fr.bonds.types = ["edge"]
                fr.bonds.typeid = np.zeros(len(edges), np.uint32)
                fr.bonds.group = edges
                fr.log["particles/defect"] = flag
                traj.append(fr)
        os.replace(tmp, out)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    return out
