"""The Run object: one vesica output file, read on demand.

Every method opens the file read-only, reads what it returns and closes it again, so
a Run never holds the file (vesica can resume or analyse it meanwhile) and each call
sees the file as it is now: on a live run written with ``output.swmr = true`` (open
with ``swmr=True``) every call returns the rows written so far.
"""
import contextlib
import os
from collections import namedtuple

import h5py
import numpy as np

from . import _h5
from ._h5 import VesicaError

try:
    import tomllib
except ImportError:  # Python < 3.11
    try:
        import tomli as tomllib
    except ImportError:
        tomllib = None

Frames = namedtuple("Frames", "steps positions types")
Frames.__doc__ = """Stored frames of one slot: steps (K,) int64, positions (K,N,3) float64, types (K,N) uint8."""

Final = namedtuple("Final", "positions types temperature replica energy step")
Final.__doc__ = """The final state of one slot: positions (N,3), types (N,), temperature,
replica (which replica ended there), energy {term: value} with "total", step (sweeps)."""

Mesh = namedtuple("Mesh", "triangles edges defects defect_flag initial_positions")
Mesh.__doc__ = """Topology: triangles (F,3) int32 (counter-clockwise seen from outside),
edges (E,2) int32, defects (12,) the five-fold vertices, defect_flag (N,) uint8 (1 at a
defect), initial_positions (N,3)."""


def open(path, swmr=False):  # noqa: A001 - the package's entry point, vesica.open
    """Open a vesica output file: returns a Run (checks that the file is one).

    swmr=True reads a file that a running vesica writes with ``output.swmr = true``.
    """
    return Run(path, swmr=swmr)


class Run:
    """A vesica output file. See the module doc and docs/users.md."""

    def __init__(self, path, swmr=False):
        self.path = os.fspath(path)
        self.swmr = bool(swmr)
        with self._file():
            pass  # checks the file now, so that vesica.open fails early

    @contextlib.contextmanager
    def _file(self):
        f = _h5.open_file(self.path, swmr=self.swmr)
        try:
            yield f
        finally:
            f.close()

    # Context-manager use (``with vesica.open(p) as run``) is accepted for symmetry with
    # h5py; there is nothing to close, the file is opened per call.
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def close(self):
        """Nothing to release: the file is opened and closed by each call."""

    def __repr__(self):
        a = self.attrs
        return (f"<vesica.Run {os.path.basename(self.path)!r}: status {a.get('status')!r}, "
                f"N = {a.get('n_vertices')}, {a.get('sampler')} with {a.get('slots')} slot(s)>")

    # ----------------------------------------------------------------------------
    # Header

    @property
    def attrs(self):
        """The root attributes as a dict (strings decoded, arrays as numpy)."""
        with self._file() as f:
            return {k: _h5.decode(v) for k, v in f.attrs.items()}

    @property
    def status(self):
        """"running", "complete" or "interrupted"."""
        with self._file() as f:
            return _h5.attr_str(f, "status")

    @property
    def scene(self):
        """The resolved scene (root attribute `scene`) parsed as TOML: a dict."""
        with self._file() as f:
            text = _h5.attr_str(f, "scene")
        if text is None:
            raise VesicaError(f"{self.path}: no `scene` attribute")
        if tomllib is None:
            raise VesicaError("reading the scene needs Python >= 3.11 or the tomli package")
        return tomllib.loads(text)

    @property
    def terms(self):
        """Energy terms present, without "total" (root attribute `terms`)."""
        with self._file() as f:
            return _h5.terms(f)

    @property
    def n_slots(self):
        with self._file() as f:
            return _h5.n_slots(f)

    @property
    def n_vertices(self):
        with self._file() as f:
            return int(_h5.dataset(f, "mesh/initial_positions").shape[0])

    # ----------------------------------------------------------------------------
    # Series

    def sample_arrays(self):
        """/samples as {path: array} ("step", "energy/total", ...), cut to equal length."""
        with self._file() as f:
            return _h5.samples(f)

    def samples(self):
        """/samples as a pandas DataFrame in long form: one row per (sample, slot).

        Columns: step, slot, temperature, one per energy term (stretch, bend,
        line_tension, pressure as present) and total (totals over the shell, not per
        vertex), acceptance_displacement, acceptance_swap (multi-type shells), drift,
        replica. Rows are ordered by step, then slot. For one column per slot:
        ``df.pivot(index="step", columns="slot", values="total")``.
        """
        import pandas as pd

        with self._file() as f:
            s = _h5.samples(f)
            names = _h5.terms(f)
        step = s["step"]
        n = len(step)
        r = s["temperature"].shape[1] if "temperature" in s else s["energy/total"].shape[1]
        cols = {"step": np.repeat(step.astype(np.int64), r),
                "slot": np.tile(np.arange(r, dtype=np.int64), n)}
        order = ["temperature"] + [f"energy/{t}" for t in names] + ["energy/total"]
        order += sorted(k for k in s if k.startswith("energy/") and k not in order)
        order += sorted(k for k in s if k.startswith("acceptance/"))
        order += ["drift", "replica"]
        order += sorted(k for k in s if k not in order and k != "step")
        for k in order:
            if k in s:
                name = k[len("energy/"):] if k.startswith("energy/") else k.replace("/", "_")
                cols[name] = s[k].reshape(n * r)
        return pd.DataFrame(cols)

    def frames(self, slot=0):
        """Every stored frame of `slot`: Frames(steps (K,), positions (K,N,3), types (K,N))."""
        with self._file() as f:
            r = _h5.n_slots(f)
            slot = _h5.check_index("slot", slot, r, allow_negative=False)
            if self.swmr:
                for k in ("step", "positions", "types"):
                    _h5.dataset(f, f"frames/{k}").refresh()
            k = _h5.frame_count(f)
            return Frames(f["frames/step"][:k].astype(np.int64),
                          f["frames/positions"][:k, slot],
                          f["frames/types"][:k, slot])

    def final(self, slot=0):
        """The final state of `slot` (a complete or interrupted-and-finished run): Final."""
        with self._file() as f:
            if "final/positions" not in f:
                raise VesicaError(f"{self.path}: no final state yet (status "
                                  f"\"{_h5.attr_str(f, 'status', '?')}\"): use frames()")
            # Negative from the end, like frame=-1.
            slot = _h5.check_index("slot", slot, _h5.n_slots(f), allow_negative=True)
            energy = {k: float(v[slot]) for k, v in f["final/energy"].items()}
            step = f["final"].attrs.get("step")
            return Final(f["final/positions"][slot], f["final/types"][slot],
                         float(f["final/temperature"][slot]), int(f["final/replica"][slot]),
                         energy, None if step is None else int(step))

    def config(self, slot=0, frame=None):
        """One configuration (final, or stored frame `frame`, negative from the end) with
        its triangles, defects, step, temperature and total energy where known."""
        with self._file() as f:
            return _h5.read_config(f, slot, frame)

    def mesh(self):
        """The topology: Mesh(triangles, edges, defects, defect_flag, initial_positions).

        defect_flag is /mesh/defect_flag where the file has it, else built from /mesh/defects.
        """
        with self._file() as f:
            tri = _h5.dataset(f, "mesh/triangles")[()]
            edges = _h5.dataset(f, "mesh/edges")[()]
            defects = _h5.dataset(f, "mesh/defects")[()]
            x0 = _h5.dataset(f, "mesh/initial_positions")[()]
            if "mesh/defect_flag" in f:
                flag = f["mesh/defect_flag"][()]
            else:
                flag = np.zeros(len(x0), np.uint8)
                flag[defects] = 1
        return Mesh(tri, edges, defects, flag, x0)

    def exchange(self):
        """Tempering statistics (/exchange), or None for a file without them.

        A dict: "pairs" (DataFrame: pair, slot_low, slot_high, t_low, t_high, attempts,
        accepts, acceptance), "slots" (DataFrame: slot, ladder, up_fraction),
        "replicas" (DataFrame: replica, round_trips), and the attributes rounds,
        exchange_every, mean_round_trip_sweeps.
        """
        import pandas as pd

        with self._file() as f:
            if "exchange" not in f:
                return None
            g = f["exchange"]
            x = {k: g[k][()] for k in g if isinstance(g[k], h5py.Dataset)}
            out = {k: _h5.decode(v) for k, v in g.attrs.items()}
        ladder = x["ladder"]
        npair = len(x["attempts"])
        out["pairs"] = pd.DataFrame({
            "pair": np.arange(npair), "slot_low": np.arange(npair), "slot_high": np.arange(1, npair + 1),
            "t_low": ladder[:npair], "t_high": ladder[1:npair + 1],
            "attempts": x["attempts"], "accepts": x["accepts"], "acceptance": x["acceptance"]})
        out["slots"] = pd.DataFrame({"slot": np.arange(len(ladder)), "ladder": ladder,
                                     "up_fraction": x["up_fraction"]})
        out["replicas"] = pd.DataFrame({"replica": np.arange(len(x["round_trips"])),
                                        "round_trips": x["round_trips"]})
        return out

    def _group(self, path):
        with self._file() as f:
            if path not in f:
                return None
            return _h5.group_dict(f[path])

    def analysis(self, slot=0):
        """The report `vesica analyze` stored for `slot` (/analysis/slot<K>) as a dict of
        its attributes and datasets, or None when the slot was not analysed. A slot the
        run does not have is an error (IndexError), not None."""
        with self._file() as f:
            slot = _h5.check_index("slot", slot, _h5.n_slots(f), allow_negative=False)
        return self._group(f"analysis/slot{slot}")

    def best(self):
        """/best (the lowest-energy configuration seen) as a flat dict, or None if absent."""
        return self._group("best")

    def population(self):
        """/population (population annealing statistics) as a flat dict, or None if absent."""
        return self._group("population")

    def quench(self):
        """/quench (the final quench of every slot, with ``sampler.quench = true``) as a
        flat dict, or None for a run without it: per-slot arrays "iterations",
        "converged", "max_force", ..., "energy_before/total", and the attribute
        "criterion_names". Files written before the L-BFGS quench lack "criterion",
        "max_subgradient" and "stages" (docs/format.md, "/quench")."""
        return self._group("quench")

    # ----------------------------------------------------------------------------
    # Pictures

    def snapshot(self, slot=0, frame=None, out=None, elev=20.0, azim=-60.0, title=None):
        """Shaded picture of one configuration (see vesica.plot.snapshot): a Figure,
        saved to `out` (.png or .pdf) when given."""
        from . import plot

        cfg = self.config(slot, frame)
        return plot.snapshot(cfg, out=out, elev=elev, azim=azim,
                             title=cfg.title() if title is None else title)

    def plot(self, out=None):
        """Time series of the run (see vesica.plot.run_series): a Figure."""
        from . import plot

        return plot.run_series(self, out=out)

    def plot_tempering(self, out=None):
        """Parallel-tempering diagnostics (see vesica.plot.tempering): a Figure."""
        from . import plot

        return plot.tempering(self, out=out)

    def view(self, slot=0, frame=None, **kw):
        """Interactive 3-D view (pyvista, else k3d). See vesica.view.view."""
        from . import view

        return view.view(self, slot=slot, frame=frame, **kw)


# --------------------------------------------------------------------------------
# The binary and the example scenes, for notebooks and scripts outside the repository


def binary():
    """The path of the vesica binary, as a string.

    In this order: the environment variable ``VESICA``; ``vesica`` on the PATH
    (``cargo install --path .`` from the repository root puts it in ~/.cargo/bin); the
    release build ``target/release/vesica`` of the repository this package was imported
    from (``pip install -e ./python``, or ``PYTHONPATH=python``). Raises VesicaError
    (also a FileNotFoundError) saying what to do when none exists.
    """
    import shutil

    env = os.environ.get("VESICA")
    if env:
        if not (os.path.isfile(env) and os.access(env, os.X_OK)):
            raise _h5.VesicaFileNotFoundError(f"VESICA={env!r} is not an executable file")
        return env
    found = shutil.which("vesica")
    if found:
        return found
    checkout = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, os.pardir,
                            "target", "release", "vesica")
    if os.path.isfile(checkout) and os.access(checkout, os.X_OK):
        return os.path.normpath(checkout)
    raise _h5.VesicaFileNotFoundError(
        "no vesica binary: set VESICA=/path/to/vesica, or put vesica on the PATH "
        "(`cargo install --path .` in the repository), or build it in the repository this "
        "package is imported from (`cargo build --release`)")


def grid_keys(sweep_dir):
    """The grid's keys of a `vesica sweep` directory, in the sweep file's order (a list
    of strings: the attribute ``grid_keys`` of DIR/summary.h5), or None when DIR has no
    summary.h5 yet (it is written with summary.csv once every point is complete). A
    summary.h5 that is not a vesica sweep summary raises VesicaError."""
    path = os.path.join(os.fspath(sweep_dir), "summary.h5")
    if not os.path.isfile(path):
        return None
    try:
        f = h5py.File(path, "r", **_h5._no_lock(True))
    except OSError as e:
        raise _h5.VesicaValueError(f"{path}: cannot be read ({' '.join(str(e).split())[:160]})") from None
    with f:
        if _h5.attr_str(f, "format") != "vesica-sweep-summary":
            raise _h5.VesicaValueError(
                f"{path}: not a vesica sweep summary (root attribute format != \"vesica-sweep-summary\")")
        keys = f.attrs.get("grid_keys")
        if keys is None:
            raise _h5.VesicaValueError(f"{path}: no grid_keys attribute")
        keys = np.atleast_1d(keys)
        return [k.decode() if isinstance(k, bytes) else str(k) for k in keys]


def example(name):
    """The path (a pathlib.Path) of an example scene shipped with the package, e.g.
    ``vesica.example("quickstart.toml")``: the repository's runs/<name>, installed with
    the package so that it is found from any directory."""
    import pathlib

    here = pathlib.Path(__file__).resolve().parent / "scenes"
    p = here / name
    if not p.is_file():
        have = sorted(x.name for x in here.glob("*.toml"))
        raise _h5.VesicaFileNotFoundError(
            f"no example scene {name!r} in the package (there are: {', '.join(have)})")
    return p
