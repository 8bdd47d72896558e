#!/usr/bin/env python3
"""The vesica package's own checks, without pytest, on real run files.

    python3 python/tests/check_package.py TEMPERING.h5 ANNEAL.h5 WORKDIR

TEMPERING.h5: a complete multi-type tempering run on which `vesica analyze --slot 0`
was run (so /analysis/slot0 exists); ANNEAL.h5: a complete single-chain anneal run.
WORKDIR: a scratch directory (pictures and a modified copy are written there).
Every value the package returns is compared with what h5py reads from the file.
Prints "N passed, 0 failed" and exits 0, or raises at the first failed check.
"""
import os
import shutil
import sys
import tomllib

import h5py
import numpy as np

import vesica

PASSED = 0


def check(cond, what):
    global PASSED
    if not cond:
        raise AssertionError(what)
    PASSED += 1


def same(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    check(a.shape == b.shape, f"{what}: shape {a.shape} != {b.shape}")
    check(a.dtype.kind == b.dtype.kind or {a.dtype.kind, b.dtype.kind} <= {"i", "u"},
          f"{what}: dtype {a.dtype} vs {b.dtype}")
    check(np.array_equal(a, b, equal_nan=a.dtype.kind == "f"), f"{what}: values differ")


def raises(exc, fn, what, contains=None):
    try:
        fn()
    except exc as e:
        check(contains is None or contains in str(e), f"{what}: message {e!s} lacks {contains!r}")
        return
    raise AssertionError(f"{what}: no {exc.__name__} raised")


def check_run(path, tempering):
    run = vesica.open(path)
    with h5py.File(path, "r") as f:
        a = run.attrs
        for k in ("format", "status", "sampler", "terms", "type_names", "scene"):
            check(a[k] == f.attrs[k], f"attrs[{k}]")
        for k in ("seed", "n_vertices", "n_triangles", "slots", "mesh_p", "mesh_q"):
            check(a[k] == f.attrs[k] and isinstance(a[k], int), f"attrs[{k}] = {a[k]!r}")
        same(a["type_eps"], f.attrs["type_eps"], "attrs[type_eps]")
        check(run.scene == tomllib.loads(f.attrs["scene"]), "scene")
        check(run.scene["seed"] == f.attrs["seed"], "scene seed = seed")
        check(run.status == "complete", "status")
        terms = [t for t in f.attrs["terms"].split(",") if t]
        check(run.terms == terms, f"terms {run.terms} vs {terms}")
        r = f["final/positions"].shape[0]
        n = f.attrs["n_vertices"]
        check(run.n_slots == r and run.n_vertices == n, "n_slots, n_vertices")

        # samples(): long form, one row per (step, slot), step-major.
        df = run.samples()
        s = f["samples/step"].shape[0]
        want = ["step", "slot", "temperature"] + terms + ["total", "acceptance_displacement"]
        if "samples/acceptance/swap" in f:
            want.append("acceptance_swap")
        want += ["drift", "replica"]
        check(list(df.columns) == want, f"samples columns {list(df.columns)} != {want}")
        check(len(df) == s * r, f"samples rows {len(df)} != {s} x {r}")
        same(df["step"].to_numpy(), np.repeat(f["samples/step"][()], r), "samples step")
        same(df["slot"].to_numpy(), np.tile(np.arange(r), s), "samples slot")
        for k in range(r):
            rows = df[df["slot"] == k]
            same(rows["temperature"].to_numpy(), f["samples/temperature"][:, k], f"temperature slot {k}")
            for t in terms + ["total"]:
                same(rows[t].to_numpy(), f[f"samples/energy/{t}"][:, k], f"energy {t} slot {k}")
            same(rows["acceptance_displacement"].to_numpy(), f["samples/acceptance/displacement"][:, k],
                 f"acceptance slot {k}")
            same(rows["drift"].to_numpy(), f["samples/drift"][:, k], f"drift slot {k}")
            same(rows["replica"].to_numpy(), f["samples/replica"][:, k], f"replica slot {k}")
        wide = df.pivot(index="step", columns="slot", values="total")
        same(wide.to_numpy(), f["samples/energy/total"][()], "pivoted total")
        check(tempering == ("acceptance_swap" in df.columns), "swap acceptance column for the multi-type run")

        # frames(), final(), config()
        kf = f["frames/step"].shape[0]
        for k in range(r):
            fr = run.frames(k)
            same(fr.steps, f["frames/step"][()], f"frames steps slot {k}")
            same(fr.positions, f["frames/positions"][:, k], f"frames positions slot {k}")
            same(fr.types, f["frames/types"][:, k], f"frames types slot {k}")
            check(fr.positions.shape == (kf, n, 3) and fr.types.shape == (kf, n), "frame shapes")
            fin = run.final(k)
            same(fin.positions, f["final/positions"][k], f"final positions slot {k}")
            same(fin.types, f["final/types"][k], f"final types slot {k}")
            check(fin.temperature == f["final/temperature"][k], "final temperature")
            check(fin.replica == f["final/replica"][k], "final replica")
            check(fin.step == f["final"].attrs["step"], "final step")
            check(set(fin.energy) == set(terms) | {"total"}, f"final energy terms {sorted(fin.energy)}")
            for t, v in fin.energy.items():
                check(v == f[f"final/energy/{t}"][k], f"final energy {t}")
            cfg = run.config(k, frame=-1)
            same(cfg.positions, f["frames/positions"][kf - 1, k], "config(frame=-1)")
            check(cfg.step == f["frames/step"][kf - 1], "config step")
        raises(vesica.VesicaError, lambda: run.frames(r), "frames(bad slot)", "out of range")
        raises(vesica.VesicaError, lambda: run.config(0, frame=kf), "config(bad frame)", "out of range")

        # mesh()
        m = run.mesh()
        same(m.triangles, f["mesh/triangles"][()], "triangles")
        same(m.edges, f["mesh/edges"][()], "edges")
        same(m.defects, f["mesh/defects"][()], "defects")
        same(m.initial_positions, f["mesh/initial_positions"][()], "initial positions")
        check("mesh/defect_flag" in f, "/mesh/defect_flag is written")
        same(m.defect_flag, f["mesh/defect_flag"][()], "defect_flag")
        check(m.defect_flag.sum() == 12 and (m.defect_flag[m.defects] == 1).all(), "defect flags on the defects")
        # Five-fold: each flagged vertex is in exactly five triangles, every other in six.
        deg = np.bincount(m.triangles.ravel(), minlength=n)
        same(deg == 5, m.defect_flag == 1, "defect_flag marks exactly the five-fold vertices")

        # exchange()
        x = run.exchange()
        if tempering:
            check(x is not None, "exchange present")
            same(x["pairs"]["acceptance"].to_numpy(), f["exchange/acceptance"][()], "pair acceptance")
            same(x["pairs"]["attempts"].to_numpy(), f["exchange/attempts"][()], "pair attempts")
            same(x["pairs"]["t_high"].to_numpy(), f["exchange/ladder"][1:], "pair t_high")
            same(x["slots"]["up_fraction"].to_numpy(), f["exchange/up_fraction"][()], "up fraction")
            same(x["replicas"]["round_trips"].to_numpy(), f["exchange/round_trips"][()], "round trips")
            check(x["rounds"] == f["exchange"].attrs["rounds"], "rounds")
            check(len(x["pairs"]) == r - 1, "one row per pair")
        else:
            check(x is None, "exchange absent on an anneal run")

        # analysis(), best(), population()
        if "analysis/slot0" in f:
            g = f["analysis/slot0"]
            rep = run.analysis(0)
            check(rep["shape_class"] == g.attrs["shape_class"], "analysis shape_class")
            check(rep["asphericity"] == g.attrs["asphericity"], "analysis asphericity")
            same(rep["defect_indices"], g["defect_indices"][()], "analysis defect_indices")
            same(rep["dihedral_counts"], g["dihedral_counts"][()], "analysis dihedral_counts")
        raises(IndexError, lambda: run.analysis(r + 5), "analysis of a slot the run lacks", "out of range")
        if "best" not in f:
            check(run.best() is None, "best absent -> None")
        if "population" not in f:
            check(run.population() is None, "population absent -> None")
    return run


def check_groups(path, work):
    """best()/population() on a copy given such groups (their layout is generic)."""
    copy = os.path.join(work, "groups.h5")
    shutil.copyfile(path, copy)
    with h5py.File(copy, "a") as f:
        # Every run now writes its own /best: replace it with a known one.
        for name in ("best", "population"):
            if name in f:
                del f[name]
        g = f.create_group("best")
        g.attrs["step"] = np.int64(1234)
        g.create_dataset("positions", data=np.arange(12.0).reshape(4, 3))
        g.create_dataset("energy/total", data=np.array([0.5]))
        p = f.create_group("population")
        p.create_dataset("ess", data=np.array([3.0, 2.5]))
        p.attrs["ln_z"] = -1.25
    run = vesica.open(copy)
    b = run.best()
    check(b["step"] == 1234 and isinstance(b["step"], int), "best step attribute")
    same(b["positions"], np.arange(12.0).reshape(4, 3), "best positions")
    same(b["energy/total"], [0.5], "best nested dataset")
    p = run.population()
    same(p["ess"], [3.0, 2.5], "population ess")
    check(p["ln_z"] == -1.25, "population attribute")


def check_errors(work):
    raises(vesica.VesicaError, lambda: vesica.open(os.path.join(work, "nope.h5")), "missing file", "no such file")
    txt = os.path.join(work, "text.h5")
    with open(txt, "w") as fh:
        fh.write("not hdf5\n")
    raises(vesica.VesicaError, lambda: vesica.open(txt), "text file", "not an HDF5 file")
    foreign = os.path.join(work, "foreign.h5")
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "other"
    raises(vesica.VesicaError, lambda: vesica.open(foreign), "foreign file", "not a vesica file")
    # Each error is also the matching builtin (issue 22, item 6).
    raises(FileNotFoundError, lambda: vesica.open(os.path.join(work, "nope.h5")), "FileNotFoundError")
    raises(IsADirectoryError, lambda: vesica.open(work), "a directory", "is a directory")
    raises(ValueError, lambda: vesica.open(txt), "ValueError for a text file")
    # A truncated vesica file: damaged, not "locked by a writer" (issue 21, item 14).
    with h5py.File(os.path.join(work, "whole.h5"), "w") as f:
        f.attrs["format"] = "vesica"
        f.create_dataset("x", data=np.arange(100000.0))
    with open(os.path.join(work, "whole.h5"), "rb") as fh:
        head = fh.read(4096)
    cut = os.path.join(work, "cut.h5")
    with open(cut, "wb") as fh:
        fh.write(head[:96])
    raises(vesica.VesicaError, lambda: vesica.open(cut), "truncated file", "cannot be read")
    try:
        vesica.open(cut)
    except vesica.VesicaError as e:
        check("locked" not in str(e), f"truncated file called locked: {e}")


def check_api(path, work):
    """Small promises of issue 22, item 6, on a one-slot run."""
    run = vesica.open(path)
    check(run.final(-1).positions.shape == run.final(0).positions.shape, "final(-1)")
    same(run.final(-1).positions, run.final(0).positions, "final(-1) is the last slot")
    raises(vesica.VesicaError, lambda: run.final("0"), "final('0')", "whole number")
    raises(ValueError, lambda: run.final("0"), "final('0') a ValueError")
    raises(IndexError, lambda: run.final(4), "final(4) an IndexError", "out of range")
    raises(IndexError, lambda: run.analysis(4), "analysis(4) on a one-slot run", "out of range")
    raises(IndexError, lambda: run.config(0, frame=10**6), "config(frame=1e6) an IndexError")


def check_pictures(run, work, tempering):
    def png(p):
        with open(p, "rb") as fh:
            data = fh.read()
        check(data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000, f"{p} is a picture")

    for name, fig in (("snap.png", lambda o: run.snapshot(0, out=o)),
                      ("frame.png", lambda o: run.snapshot(run.n_slots - 1, frame=0, out=o)),
                      ("series.png", lambda o: run.plot(out=o))):
        out = os.path.join(work, name)
        f = fig(out)
        check(type(f).__name__ == "Figure", f"{name}: returns a Figure")
        png(out)
    if tempering:
        out = os.path.join(work, "tempering.png")
        run.plot_tempering(out=out)
        png(out)
    else:
        raises(vesica.VesicaError, lambda: run.plot_tempering(), "plot_tempering on an anneal run",
               "not a tempering run")
    raises(vesica.VesicaError, lambda: run.snapshot(0, out=os.path.join(work, "x.jpg")), "bad picture name",
           ".png, .pdf or .svg")
    raises(ValueError, lambda: run.snapshot(0, out=os.path.join(work, "x.jpg")), "a ValueError too")
    svg = os.path.join(work, f"x{tempering}.svg")
    run.snapshot(0, out=svg)
    check(os.path.getsize(svg) > 0, "snapshot(out=x.svg)")
    if not vesica.view.available():
        raises(vesica.NoViewer, lambda: run.view(0), "view without a viewer", "pip install pyvista")
        check(isinstance(vesica.NoViewer("x"), ImportError), "NoViewer is an ImportError")


def check_quench(anneal_h5, work):
    """run.quench() on a real quenched run (the anneal's own scene, rerun with
    sampler.quench = true by the binary) against h5py; None on a run without /quench."""
    import subprocess

    check(vesica.open(anneal_h5).quench() is None, "quench() without /quench")
    scene = os.path.join(work, "quenched.toml")
    with open(scene, "w") as fh:
        fh.write(vesica.open(anneal_h5).attrs["scene"])
    out = os.path.join(work, "quenched.h5")
    subprocess.run([vesica.binary(), "run", scene, "-o", out, "-q", "--force",
                    "--set", "sampler.quench=true"], check=True, stdout=subprocess.DEVNULL)
    q = vesica.open(out).quench()
    with h5py.File(out, "r") as f:
        g = f["quench"]
        for k in ("iterations", "converged", "max_force", "energy_before/total"):
            same(q[k], g[k][()], f"quench()[{k!r}]")
        names = g.attrs["criterion_names"]
        check(q["criterion_names"] == (names.decode() if isinstance(names, bytes) else names),
              "quench() criterion_names decoded")
    check(str(q["criterion_names"]).split()[int(q["criterion"][0])] in
          ("force", "subgradient", "energy", "precision"), "quench stopped by a rule, not the cap")


def check_grid_keys(work):
    """vesica.grid_keys on summary.h5 files: the keys in order, None without one, a clear
    error for an HDF5 file that is not a sweep summary."""
    d = os.path.join(work, "sweep")
    os.makedirs(d, exist_ok=True)
    check(vesica.grid_keys(d) is None, "grid_keys without summary.h5")
    with h5py.File(os.path.join(d, "summary.h5"), "w") as f:
        f.attrs["format"] = "vesica-sweep-summary"
        f.attrs["grid_keys"] = np.array([b"material.fvk", b"energy.theta_c_deg"], dtype="S")
    check(vesica.grid_keys(d) == ["material.fvk", "energy.theta_c_deg"], "grid_keys in order")
    with h5py.File(os.path.join(d, "summary.h5"), "w") as f:
        f.attrs["format"] = "vesica"
    raises(vesica.VesicaError, lambda: vesica.grid_keys(d), "grid_keys of a run file", "not a vesica sweep summary")


def main():
    tempering_h5, anneal_h5, work = sys.argv[1:4]
    run = check_run(tempering_h5, tempering=True)
    check_pictures(run, work, tempering=True)
    run = check_run(anneal_h5, tempering=False)
    check_pictures(run, work, tempering=False)
    check_groups(anneal_h5, work)
    check_errors(work)
    check_api(anneal_h5, work)
    check_quench(anneal_h5, work)
    check_grid_keys(work)
    check(vesica.__version__ == os.environ.get("VESICA_CARGO_VERSION", vesica.__version__),
          f"package {vesica.__version__} against binary {os.environ.get('VESICA_CARGO_VERSION')}")
    print(f"{PASSED} passed, 0 failed")


if __name__ == "__main__":
    main()
