"""The exports of vesica read by the programs they are for, compared with the HDF5 file
(h5py). Run by tests/io/export/readers.rs:

    check_readers.py DIR

DIR holds run.h5 (complete, 2 slots) with its exports (see readers.rs) and killed.h5, a
run stopped by SIGKILL part-way. Checks, each printing one line:

- meshio: .vtu binary (raw), base64, zlib (raw and base64), ascii; .ply binary and
  ascii: points bit for bit, triangles, point data type/defect/distance;
- the .vtp files (meshio reads no .vtp): decoded here from the VTK XML appended layout
  (UInt64 headers, zlib blocks), the same values;
- ASE: ase.io.read("all.xyz", index=":") and the final-state .xyz: positions bit for
  bit, vertex_type, defect, the step of each frame;
- MDAnalysis: Universe(run.psf, run.slot<K>.h5md, convert_units=False) for both slots:
  every frame's positions (float32, as MDAnalysis holds them), steps, bonds = edges,
  defect names; the same for killed.h5 (the frames written before the kill);
- gsd: vesica.to_gsd of all frames of slot 1 and of the final state of slot 0: positions
  (float32), typeid, types, bonds, the box holds every vertex.

A module that is not installed fails the check unless VESICA_ALLOW_MISSING=1 (then one
"notice" line says what was skipped).
"""
import base64
import importlib
import os
import re
import sys
import warnings
import zlib

import h5py
import numpy as np

d = sys.argv[1]
H5 = os.path.join(d, "run.h5")
allow_missing = os.environ.get("VESICA_ALLOW_MISSING") == "1"
failures = []


def have(module):
    try:
        importlib.import_module(module)
        return True
    except ImportError:
        if not allow_missing:
            failures.append(f"python module {module} is not installed (scripts/setup.sh installs it)")
        else:
            print(f"notice: {module} not installed: its checks skipped")
        return False


def check(cond, what):
    if not cond:
        failures.append(what)


with h5py.File(H5, "r") as f:
    tri = f["mesh/triangles"][()]
    edges = f["mesh/edges"][()]
    defects = f["mesh/defects"][()]
    fx = f["final/positions"][()]
    ft = f["final/types"][()]
    X = f["frames/positions"][()]
    T = f["frames/types"][()]
    steps = f["frames/step"][()]
    names = f.attrs["type_names"]
    names = (names.decode() if isinstance(names, bytes) else str(names)).split(",")
flag = np.zeros(fx.shape[1], np.int64)
flag[defects] = 1


def distance(x):
    c = x.mean(axis=0)
    return np.sqrt(((x - c) ** 2).sum(axis=1))


def same_config(what, points, cells, data, x, t):
    check(np.array_equal(np.asarray(points, float), x), f"{what}: points differ")
    check(np.array_equal(np.asarray(cells), tri), f"{what}: triangles differ")
    check(np.array_equal(np.ravel(data["type"]).astype(int), t.astype(int)), f"{what}: type")
    check(np.array_equal(np.ravel(data["defect"]).astype(int), flag), f"{what}: defect")
    check(np.allclose(np.ravel(data["distance"]), distance(x), rtol=1e-12, atol=0),
          f"{what}: distance")


# --- meshio: .vtu (every encoding) and .ply ---------------------------------------
if have("meshio"):
    import meshio

    for name in ["bin.vtu", "b64.vtu", "zlib.vtu", "b64zlib.vtu", "ascii.vtu", "bin.ply", "ascii.ply"]:
        m = meshio.read(os.path.join(d, name))
        same_config(f"meshio {name}", m.points, m.cells_dict["triangle"], m.point_data, fx[1], ft[1])
        print(f"meshio read {name}: equal to /final slot 1")


# --- .vtp: the appended layout decoded here ----------------------------------------
def read_vtp(path):
    raw = open(path, "rb").read()
    head_end = raw.index(b"<AppendedData")
    head = raw[:head_end].decode()
    enc = re.search(r'<AppendedData encoding="(\w+)">', raw[head_end:].decode("latin-1")).group(1)
    start = raw.index(b"_", head_end) + 1
    stop = raw.rindex(b"\n", 0, raw.rindex(b"</AppendedData>"))
    blob = raw[start:stop]
    compressed = "vtkZLibDataCompressor" in head
    types = {"Int32": "<i4", "Float64": "<f8", "UInt8": "u1"}
    out = {}
    for m in re.finditer(r'<DataArray type="(\w+)" Name="(\w+)"(?: NumberOfComponents="(\d)")? '
                         r'format="appended" offset="(\d+)"/>', head):
        typ, name, comps, off = m.group(1), m.group(2), m.group(3), int(m.group(4))
        if enc == "base64":
            text = blob[off:].decode()
            n_head = 8 if not compressed else 8 * (3 + int(np.frombuffer(
                base64.b64decode(text[:12])[:8], "<u8")[0]))
            hchars = 4 * ((n_head + 2) // 3)
            header = np.frombuffer(base64.b64decode(text[:hchars]), "<u8")
            nbytes = int(header[0]) if not compressed else int(header[3:].sum())
            body = base64.b64decode(text[hchars:hchars + 4 * ((nbytes + 2) // 3)])[:nbytes]
        else:
            n_head = 8 if not compressed else 8 * (3 + int(np.frombuffer(blob[off:off + 8], "<u8")[0]))
            header = np.frombuffer(blob[off:off + n_head], "<u8")
            nbytes = int(header[0]) if not compressed else int(header[3:].sum())
            body = blob[off + n_head:off + n_head + nbytes]
        if compressed:
            sizes = header[3:].astype(int)
            parts, at = [], 0
            for s in sizes:
                parts.append(zlib.decompress(body[at:at + s]))
                at += s
            body = b"".join(parts)
        a = np.frombuffer(body, types[typ])
        out[name] = a.reshape(-1, int(comps)) if comps else a
    return out


for name in ["bin.vtp", "b64.vtp", "zlib.vtp", "b64zlib.vtp"]:
    a = read_vtp(os.path.join(d, name))
    same_config(f"vtp {name}", a["Points"], a["connectivity"].reshape(-1, 3), a, fx[0], ft[0])
    check(np.array_equal(a["offsets"], 3 * np.arange(1, len(tri) + 1)), f"vtp {name}: offsets")
    print(f"decoded {name}: equal to /final slot 0")


# --- ASE: extended XYZ ---------------------------------------------------------------
if have("ase"):
    import ase.io

    frames = ase.io.read(os.path.join(d, "all.xyz"), index=":")
    check(len(frames) == len(steps), f"ase: {len(frames)} frames, expected {len(steps)}")
    for k, a in enumerate(frames):
        check(np.array_equal(a.positions, X[k, 1]), f"ase all.xyz frame {k}: positions")
        check(np.array_equal(a.arrays["vertex_type"], T[k, 1].astype(int)), f"ase frame {k}: type")
        check(np.array_equal(a.arrays["defect"], flag), f"ase frame {k}: defect")
        check(int(a.info["step"]) == int(steps[k]), f"ase frame {k}: step {a.info['step']}")
        check(not a.pbc.any(), f"ase frame {k}: pbc")
        check(a.info["type_names"] == ",".join(names), f"ase frame {k}: type_names")
    one = ase.io.read(os.path.join(d, "final.xyz"))
    check(np.array_equal(one.positions, fx[0]), "ase final.xyz: positions")
    check(np.array_equal(one.arrays["vertex_type"], ft[0].astype(int)), "ase final.xyz: types")
    print(f"ase read all.xyz ({len(frames)} frames, slot 1) and final.xyz: equal")


# --- MDAnalysis: the H5MD view through OUT.psf + OUT.slot<K>.h5md --------------------
if have("MDAnalysis"):
    import MDAnalysis as mda

    warnings.simplefilter("ignore")

    def mda_check(stem, slots):
        with h5py.File(os.path.join(d, stem + ".h5"), "r") as f:
            x = f["frames/positions"][()]
            st = f["frames/step"][()]
            e = f["mesh/edges"][()]
            dfl = f["mesh/defects"][()]
        for k in slots:
            u = mda.Universe(os.path.join(d, stem + ".psf"),
                             os.path.join(d, f"{stem}.slot{k}.h5md"), convert_units=False)
            check(len(u.trajectory) == len(st), f"MDAnalysis {stem} slot {k}: "
                  f"{len(u.trajectory)} frames, expected {len(st)}")
            for i, ts in enumerate(u.trajectory):
                check(np.array_equal(ts.positions, x[i, k].astype(np.float32)),
                      f"MDAnalysis {stem} slot {k} frame {i}: positions")
                check(int(ts.data["step"]) == int(st[i]), f"MDAnalysis {stem} slot {k} frame {i}: step")
            b = np.sort(np.sort(u.bonds.indices, axis=1), axis=0)
            check(np.array_equal(b, np.sort(np.sort(e, axis=1), axis=0)), f"MDAnalysis {stem}: bonds")
            check(sorted(u.select_atoms("name D").indices) == sorted(dfl.tolist()),
                  f"MDAnalysis {stem}: defects named D")
            print(f"MDAnalysis read {stem}.slot{k}.h5md: {len(u.trajectory)} frames, "
                  f"{len(u.bonds)} bonds, equal")
        return len(st)

    mda_check("run", [0, 1])
    n = mda_check("killed", [1])
    check(0 < n < len(steps), f"killed.h5 should hold some frames but not all ({n})")


# --- gsd: vesica.to_gsd ------------------------------------------------------------------
if have("gsd"):
    import gsd.hoomd
    import vesica

    out = vesica.to_gsd(vesica.open(H5), os.path.join(d, "all.gsd"), slot=1, all_frames=True)
    one = vesica.to_gsd(H5, os.path.join(d, "final.gsd"))
    try:
        vesica.to_gsd(H5, one)
        failures.append("to_gsd overwrote an existing file without force")
    except vesica.VesicaError:
        pass
    with gsd.hoomd.open(out, "r") as t:
        check(len(t) == len(steps), f"gsd: {len(t)} frames")
        for k, fr in enumerate(t):
            check(fr.configuration.step == steps[k], f"gsd frame {k}: step")
            check(np.array_equal(fr.particles.position, X[k, 1].astype(np.float32)), f"gsd frame {k}: position")
            check(np.array_equal(fr.particles.typeid, T[k, 1]), f"gsd frame {k}: typeid")
            check(list(fr.particles.types) == names, f"gsd frame {k}: types {fr.particles.types}")
            check(np.array_equal(fr.bonds.group, edges), f"gsd frame {k}: bonds")
            half = fr.configuration.box[0] / 2
            check(np.all(np.abs(fr.particles.position) < half), f"gsd frame {k}: box too small")
            check(np.array_equal(fr.log["particles/defect"], flag), f"gsd frame {k}: defect")
    with gsd.hoomd.open(one, "r") as t:
        check(len(t) == 1 and np.array_equal(t[0].particles.position, fx[0].astype(np.float32)),
              "gsd final.gsd: position")
    print(f"gsd read all.gsd ({len(steps)} frames, slot 1) and final.gsd: equal")

if failures:
    print("FAILED:\n  " + "\n  ".join(failures))
    sys.exit(1)
print("all readers agree")
