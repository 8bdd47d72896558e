"""Low-level reading of a vesica HDF5 file (layout: docs/format.md).

Every problem a user can cause (missing file, foreign file, slot or frame out of
range) raises VesicaError, which the command-line scripts turn into one line on
stderr and exit status 2.
"""
import os
import sys
from dataclasses import dataclass

import h5py
import numpy as np


class VesicaError(Exception):
    """A problem with the input that the user can fix. Each one raised is also the
    matching builtin (FileNotFoundError, IsADirectoryError, IndexError, ValueError),
    so `except FileNotFoundError` works as a Python user expects."""


class VesicaFileNotFoundError(VesicaError, FileNotFoundError):
    """No such file."""


class VesicaIsADirectoryError(VesicaError, IsADirectoryError):
    """A directory where a vesica file was expected."""


class VesicaIndexError(VesicaError, IndexError):
    """A slot or frame out of range."""


class VesicaValueError(VesicaError, ValueError):
    """A file or argument that is not what it must be (not HDF5, not vesica, damaged,
    locked, a bad picture name)."""


def run_main(main):
    """Run a script's main(), mapping VesicaError to one line on stderr and exit status 2."""
    prog = os.path.basename(sys.argv[0])
    try:
        sys.exit(main())
    except VesicaError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        sys.exit(2)


def open_file(path, swmr=False):
    """Open a vesica output file read-only (h5py.File), checking that it is one.

    A run that vesica is still writing opens as it is at the writer's last flush: a
    file in single-writer/multiple-reader mode (scene key output.swmr = true, or one
    killed hard before `vesica resume` cleared its mark) in SWMR-read mode, whatever
    `swmr` says, and any file that a writer holds with HDF5's file locking off
    (HDF5's lock would refuse the reader). swmr=True asks for SWMR-read mode from the
    start, for a run written with output.swmr = true. Nothing is ever written.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        raise VesicaIsADirectoryError(f"{path}: is a directory, not a vesica file")
    if not os.path.exists(path):
        raise VesicaFileNotFoundError(f"{path}: no such file")
    if not os.path.isfile(path):
        raise VesicaValueError(f"{path}: not a regular file")
    marked = swmr_marked(path)
    try:
        try:
            f = h5py.File(path, "r", swmr=swmr or marked, **_no_lock(marked))
        except OSError as e:
            if "unable to lock file" not in " ".join(str(e).split()).lower():
                raise
            # A writer holds HDF5's lock: read what it has flushed, without the lock.
            f = h5py.File(path, "r", swmr=swmr, **_no_lock(True))
    except OSError as e:
        msg = " ".join(str(e).split())
        low = msg.lower()
        # HDF5's own words; "lock" alone also matches "sblock" (a damaged superblock).
        if "unable to lock file" in low:
            raise VesicaValueError(
                f"{path}: locked by a writer (a running vesica?) and this h5py cannot open "
                "without HDF5's file locking (h5py >= 3.5 with HDF5 >= 1.10.7 can): set "
                "HDF5_USE_FILE_LOCKING=FALSE in the environment") from None
        if "h5clear" in low or "consistency flags" in low:
            raise VesicaValueError(
                f"{path}: marked open for writing in SWMR mode and not readable in SWMR "
                "mode: `vesica resume` clears the mark of a run killed hard (or "
                "`h5clear -s` from hdf5-tools)") from None
        if "signature" in low and os.path.getsize(path) > 0 and not _looks_hdf5(path):
            raise VesicaValueError(f"{path}: not an HDF5 file ({msg})") from None
        raise VesicaValueError(
            f"{path}: an HDF5 file that cannot be read (truncated or damaged: {msg[:160]}); "
            "if it is a run killed while it was written, run its scene again with "
            f"`vesica run SCENE -o {path} --force`") from None
    if attr_str(f, "format") != "vesica":
        f.close()
        raise VesicaValueError(f"{path}: not a vesica file (root attribute format != \"vesica\")")
    return f


def _no_lock(off):
    """h5py.File's keyword for HDF5's file locking off (h5py >= 3.5), when asked."""
    if not off:
        return {}
    import inspect
    try:
        if "locking" in inspect.signature(h5py.File.__init__).parameters:
            return {"locking": False}
    except (TypeError, ValueError):
        pass
    return {}


def swmr_marked(path):
    """Whether the file carries HDF5's SWMR open-for-writing mark: superblock version 2
    or 3 at offset 0 with its file-consistency flags set (a SWMR run being written, or
    one killed hard; `vesica resume` clears it)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(12)
    except OSError:
        return False
    return (len(head) == 12 and head[:8] == b"\x89HDF\r\n\x1a\n" and head[8] in (2, 3)
            and head[11] != 0)


def _looks_hdf5(path):
    """Whether the file starts with HDF5's signature (at offset 0: vesica's files)."""
    with open(path, "rb") as fh:
        return fh.read(8) == b"\x89HDF\r\n\x1a\n"


def decode(v):
    """An attribute value as plain Python: str for strings, int/float for scalars."""
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.ndarray):
        if v.dtype.kind in "OS":
            return [decode(x) for x in v.tolist()]
        return v
    if isinstance(v, np.generic):
        return v.item()
    return v


def attr_str(f, name, default=None):
    """A string attribute, whether stored as variable- or fixed-length (bytes)."""
    v = f.attrs.get(name, default)
    return v.decode() if isinstance(v, bytes) else v


def dataset(f, path):
    """A dataset that the format requires, with a clear error if it is absent."""
    if path not in f:
        raise VesicaError(f"{f.filename}: missing /{path} (truncated or older file?)")
    return f[path]


def terms(f):
    """Energy term names from the `terms` attribute; `total` is kept out of the list."""
    names = (attr_str(f, "terms") or "").split(",")
    return [t.strip() for t in names if t.strip() and t.strip() != "total"]


def n_slots(f):
    if "final/positions" in f:
        return f["final/positions"].shape[0]
    if "frames/positions" in f:
        return f["frames/positions"].shape[1]
    return int(f.attrs.get("slots", 1))


def samples(f):
    """All of /samples as {path: array}, e.g. "step", "energy/total", "acceptance/swap".

    A file with status "running" may have its datasets grown one after another, so
    every array is cut to the shortest length rather than failing on a half-written row.
    """
    g = dataset(f, "samples")
    dataset(f, "samples/step")
    out = {}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            if hasattr(obj, "refresh") and f.swmr_mode:
                obj.refresh()
            out[name] = obj[()]

    g.visititems(visit)
    s = min(len(a) for a in out.values())
    return {k: a[:s] for k, a in out.items()}


def group_dict(g):
    """A group's attributes and datasets, recursively, as one flat dict (datasets by
    their path below the group, e.g. "energy/total")."""
    out = {k: decode(v) for k, v in g.attrs.items()}

    def visit(name, obj):
        if isinstance(obj, h5py.Dataset):
            out[name] = decode(obj[()])
        else:
            for k, v in obj.attrs.items():
                out[f"{name}/{k}"] = decode(v)

    g.visititems(visit)
    return out


def frame_count(f):
    """Frames readable in full: the three /frames series cut to the shortest."""
    return min(dataset(f, "frames/step").shape[0], dataset(f, "frames/positions").shape[0],
               dataset(f, "frames/types").shape[0])


def check_index(what, i, n, allow_negative):
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
        raise VesicaValueError(f"{what} must be a whole number, not {i!r}")
    lo = -n if allow_negative else 0
    if not lo <= i < n:
        rng = f"{lo}..{n - 1}" if n else "none stored"
        raise VesicaIndexError(f"{what} {i} out of range ({rng})")
    return i % n


@dataclass
class Config:
    """One configuration of one temperature slot."""
    positions: np.ndarray   # (N,3)
    types: np.ndarray       # (N,)
    triangles: np.ndarray   # (F,3), outward normals
    defects: np.ndarray     # (12,)
    slot: int
    step: object            # int or None when unknown
    temperature: object     # float or None
    energy_total: object    # float or None

    def title(self):
        """The one-line caption the snapshot uses."""
        parts = [f"slot {self.slot}"]
        if self.temperature is not None:
            parts.append(f"T = {self.temperature:.4g}")
        if self.energy_total is not None:
            parts.append(f"E/N = {self.energy_total / len(self.positions):.6g}")
        if self.step is not None:
            parts.append(f"step {self.step}")
        return "   ".join(parts)


def read_config(f, slot=0, frame=None):
    """One configuration: the final one, or /frames entry `frame` (negative from the end).

    /final has its step in the attribute `step` (older files: the last sample's step).
    Frames carry no energy or temperature, so those are taken from the sample taken
    at the same step, if there is one.
    """
    slot = check_index("slot", slot, n_slots(f), allow_negative=False)
    s = samples(f) if "samples" in f else None
    if frame is None:
        if "final/positions" not in f:
            raise VesicaError(f"{f.filename}: no final state (status "
                              f"\"{attr_str(f, 'status', '?')}\"): choose a stored frame")
        pos = dataset(f, "final/positions")[slot]
        typ = dataset(f, "final/types")[slot]
        temp = float(dataset(f, "final/temperature")[slot])
        etot = float(dataset(f, "final/energy/total")[slot])
        step = f["final"].attrs.get("step")
        if step is not None:
            step = int(step)
        elif s is not None and len(s["step"]):
            step = int(s["step"][-1])
    else:
        k = frame_count(f)
        frame = check_index("frame", frame, k, allow_negative=True)
        pos = f["frames/positions"][frame, slot]
        typ = f["frames/types"][frame, slot]
        step = int(f["frames/step"][frame])
        temp = etot = None
        if s is not None:
            hit = np.flatnonzero(s["step"] == step)
            if hit.size:
                if "temperature" in s:
                    temp = float(s["temperature"][hit[0], slot])
                if "energy/total" in s:
                    etot = float(s["energy/total"][hit[0], slot])
    return Config(np.asarray(pos, float), np.asarray(typ), dataset(f, "mesh/triangles")[()],
                  dataset(f, "mesh/defects")[()], slot, step, temp, etot)
