#!/usr/bin/env python3
"""Checks the H5MD view of a vesica file against the H5MD 1.1 rules, with h5py.

    python3 python/tests/check_h5md.py RUN.h5

RUN.h5: a complete vesica run to which vesica.io.h5md.add_h5md_view was applied.
Checks the structure H5MD 1.1 prescribes (/h5md metadata, particles groups with box,
time-dependent elements with step/time/value, observables, connectivity tuples with a
particles_group object reference), that every array equals the slice of the vesica
layout it stands for, and that nothing was copied (virtual datasets and hard links).
Where MDAnalysis is installed, its H5MD reader must read every frame bit for bit.
Prints "N passed, 0 failed" (and "MDAnalysis: ..." or "SKIPPED: ...").
"""
import sys

import h5py
import numpy as np

PASSED = 0


def check(cond, what):
    global PASSED
    if not cond:
        raise AssertionError(what)
    PASSED += 1


def fixed_string(obj, name):
    """An attribute that H5MD wants as a fixed-length string: its value as str."""
    tid = obj.attrs.get_id(name).get_type()
    check(isinstance(tid, h5py.h5t.TypeStringID) and not tid.is_variable_str(),
          f"{obj.name}@{name} is a fixed-length string")
    v = obj.attrs[name]
    return v.decode() if isinstance(v, bytes) else str(v)


def time_element(g, value_shape, source=None):
    """A time-dependent H5MD element: step Integer[variable] increasing, time of the same
    length, value [variable][...]; returns (step, value)."""
    for k in ("step", "time", "value"):
        check(k in g and isinstance(g[k], h5py.Dataset), f"{g.name}/{k}")
    step, time, value = g["step"], g["time"], g["value"]
    check(step.dtype.kind in "iu" and step.ndim == 1, f"{g.name}/step Integer[variable]")
    check(time.dtype.kind in "iuf" and time.shape == step.shape, f"{g.name}/time")
    s = step[()]
    check(np.all(np.diff(s) > 0), f"{g.name}/step increasing")
    check(value.shape == (len(s),) + tuple(value_shape), f"{g.name}/value shape {value.shape}")
    if source is not None:
        check(value.is_virtual, f"{g.name}/value is a virtual dataset (no copy)")
        names = {vs.dset_name for vs in value.virtual_sources()}
        check(names == {source}, f"{g.name}/value maps {names}, expected {source}")
        check(all(vs.file_name == "." for vs in value.virtual_sources()), "in the same file")
    return s, value[()]


def main():
    path = sys.argv[1]
    f = h5py.File(path, "r")

    # /h5md
    h = f["h5md"]
    v = h.attrs["version"]
    check(v.dtype.kind == "i" and v.shape == (2,) and list(v) == [1, 1], f"h5md version {v}")
    check(fixed_string(h["author"], "name") != "", "author name")
    check(fixed_string(h["creator"], "name") == "vesica", "creator name")
    check(fixed_string(h["creator"], "version") == f.attrs["program_version"], "creator version")

    n = int(f.attrs["n_vertices"])
    r = f["final/positions"].shape[0]
    frames_step = f["frames/step"][()]
    samples_step = f["samples/step"][()]
    check(sorted(f["particles"]) == sorted(f"slot{k}" for k in range(r)), "one particles group per slot")
    terms = sorted(f["samples/energy"])
    for k in range(r):
        p = f[f"particles/slot{k}"]
        b = p["box"]
        check(b.attrs["dimension"] == 3, "box dimension")
        bt = b.attrs.get_id("boundary").get_type()
        check(isinstance(bt, h5py.h5t.TypeStringID) and not bt.is_variable_str(), "boundary fixed-length")
        check([x.decode() for x in b.attrs["boundary"]] == ["none"] * 3, "boundary none")
        check("edges" not in b, "no edges for an open box")

        s, x = time_element(p["position"], (n, 3), "/frames/positions")
        check(np.array_equal(s, frames_step), "position step = /frames/step")
        check(np.array_equal(x, f["frames/positions"][:, k]), f"position of slot {k}")
        check(p["position/value"].dtype == np.float64, "position Float")
        s, t = time_element(p["species"], (n,), "/frames/types")
        check(p["species/value"].dtype.kind in "iu", "species Integer")
        check(np.array_equal(t, f["frames/types"][:, k]), f"species of slot {k}")
        # The step datasets are the vesica layout's own (hard links), not copies.
        for e in ("position", "species"):
            for d in ("step", "time"):
                check(p[f"{e}/{d}"].id == f["frames/step"].id, f"{e}/{d} is /frames/step")

        o = f[f"observables/slot{k}"]
        check(sorted(o) == sorted(terms + ["temperature"]), f"observables {sorted(o)}")
        for name in terms:
            s, e = time_element(o[name], (), f"/samples/energy/{name}")
            check(np.array_equal(s, samples_step), "observable step = /samples/step")
            check(np.array_equal(e, f[f"samples/energy/{name}"][:, k]), f"{name} of slot {k}")
        s, temp = time_element(o["temperature"], (), "/samples/temperature")
        check(np.array_equal(temp, f["samples/temperature"][:, k]), "temperature")

        c = f[f"connectivity/slot{k}"]
        for name, src, width in (("triangles", "mesh/triangles", 3), ("edges", "mesh/edges", 2)):
            d = c[name]
            check(d.dtype.kind in "iu" and d.ndim == 2 and d.shape[1] == width, f"{name} Integer[N,{width}]")
            check(np.array_equal(d[()], f[src][()]), f"{name} = /{src}")
            check(d.is_virtual, f"{name} virtual")
            ref = d.attrs["particles_group"]
            check(isinstance(ref, h5py.Reference), f"{name}@particles_group is an object reference")
            check(f[ref].name == f"/particles/slot{k}", f"{name} refers to {f[ref].name}")
            check(int(d[()].max()) < n, "indices within the group")

    # The view holds no data of its own: every dataset in it is virtual or a hard link
    # to a step series of the vesica layout.
    links = [f["frames/step"].id, f["samples/step"].id]

    def own_storage(name, obj):
        if isinstance(obj, h5py.Dataset) and not obj.is_virtual:
            check(any(obj.id == i for i in links), f"{name}: data of its own (a copy?)")

    for g in ("particles", "observables", "connectivity"):
        f[g].visititems(own_storage)
    f.close()
    print(f"{PASSED} passed, 0 failed")
    mdanalysis(path, r, n)


def mdanalysis(path, r, n):
    try:
        import MDAnalysis as mda
        from MDAnalysis.coordinates.H5MD import H5MDReader
    except ImportError:
        print("SKIPPED: MDAnalysis is not installed (pip install MDAnalysis)")
        return
    with h5py.File(path, "r") as f:
        want = f["frames/positions"][()]
        steps = f["frames/step"][()]
    # MDAnalysis reads the first particles group; positions are in units of l0.
    reader = H5MDReader(path, convert_units=False)
    check(reader.n_atoms == n and reader.n_frames == len(steps), "MDAnalysis: atoms and frames")
    u = mda.Universe.empty(n, trajectory=True)
    u.load_new(path, format="H5MD", convert_units=False)
    got = np.array([ts.positions.copy() for ts in u.trajectory])
    # MDAnalysis keeps positions as float32: equal to the stored float64 cast to float32.
    check(np.array_equal(got, want[:, 0].astype(np.float32)), "MDAnalysis: every frame of slot 0")
    check([ts.data.get("step") for ts in u.trajectory] == list(steps), "MDAnalysis: steps")
    print(f"MDAnalysis {mda.__version__}: read {len(steps)} frames of {n} particles, equal to /frames/positions[:, 0]")
    print(f"{PASSED} passed, 0 failed")


if __name__ == "__main__":
    main()
