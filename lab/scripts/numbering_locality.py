#!/usr/bin/env python3
"""How local is a vertex numbering for what one Monte Carlo move touches?

A displacement of vertex v reads the positions of v and its ring (24 bytes each) and the
cached normals of its star triangles and of the triangles beyond its rim (24 bytes
each). This counts the distinct 64-byte cache lines those reads fall on, averaged over
random vertices, for the builder's numbering (what vesica stores and uses), reverse
Cuthill-McKee on the vertex graph (scipy), a 3-D Morton curve of the positions, and the
lower bound of every read contiguous. Under another vertex numbering the triangles are
renumbered by their smallest new vertex, as a renumbering of the mesh would do.

    vesica run runs/quickstart.toml -o big.h5 --set mesh.p=100 --set mesh.q=0 --set sampler.sweeps=1
    python3 lab/scripts/numbering_locality.py big.h5 [--samples 20000]

(lab/performance.md, "Vertex numbering", has the figures for (100,0).)
"""
import argparse
import collections
import sys

import numpy as np
import vesica

LINE, ITEM = 64, 24


def lines(indices):
    return len({(i * ITEM) // LINE for i in indices})


def rcm(neighbours):
    """Reverse Cuthill-McKee: breadth first from a vertex of least degree, each vertex's
    unvisited neighbours in order of increasing degree, the whole order reversed."""
    n = len(neighbours)
    degree = [len(a) for a in neighbours]
    seen = np.zeros(n, dtype=bool)
    order = []
    for start in sorted(range(n), key=degree.__getitem__):
        if seen[start]:
            continue
        seen[start] = True
        queue = collections.deque([start])
        while queue:
            v = queue.popleft()
            order.append(v)
            for u in sorted((u for u in neighbours[v] if not seen[u]), key=degree.__getitem__):
                seen[u] = True
                queue.append(u)
    order.reverse()
    new = np.empty(n, dtype=np.int64)
    new[order] = np.arange(n)
    return new


def morton(x):
    q = ((x - x.min(0)) / np.ptp(x, 0).max() * (2**20 - 1)).astype(np.uint64)
    code = np.zeros(len(x), dtype=np.uint64)
    for bit in range(20):
        for axis in range(3):
            code |= ((q[:, axis] >> np.uint64(bit)) & np.uint64(1)) << np.uint64(3 * bit + axis)
    order = np.argsort(code, kind="stable")
    new = np.empty(len(x), dtype=np.int64)
    new[order] = np.arange(len(x))
    return new


def measure(tris, new_vertex, sample, neighbours, star, outer):
    """Mean position and normal lines per move under vertex numbering new_vertex."""
    if new_vertex is None:
        new_vertex = np.arange(len(neighbours))
        new_tri = np.arange(len(tris))
    else:
        key = new_vertex[tris].min(1)
        order = np.argsort(key, kind="stable")
        new_tri = np.empty(len(tris), dtype=np.int64)
        new_tri[order] = np.arange(len(tris))
    pos = [lines([new_vertex[v]] + [new_vertex[u] for u in neighbours[v]]) for v in sample]
    nor = [lines([new_tri[t] for t in star[v] + outer[v]]) for v in sample]
    return np.mean(pos), np.mean(nor)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("file")
    ap.add_argument("--samples", type=int, default=20000)
    o = ap.parse_args()
    mesh = vesica.open(o.file).mesh()
    tris = mesh.triangles.astype(np.int64)
    x = mesh.initial_positions
    n = len(x)
    neighbours = [set() for _ in range(n)]
    star = [[] for _ in range(n)]
    edge_tris = {}
    for t, (a, b, c) in enumerate(tris):
        for u, w in ((a, b), (b, c), (c, a)):
            neighbours[u].add(w)
            neighbours[w].add(u)
            edge_tris.setdefault((min(u, w), max(u, w)), []).append(t)
        for u in (a, b, c):
            star[u].append(t)
    # The triangle beyond each rim edge of v's star: the other triangle of that edge.
    outer = [[] for _ in range(n)]
    for v in range(n):
        for t in star[v]:
            u, w = [c for c in tris[t] if c != v]
            outer[v] += [s for s in edge_tris[(min(u, w), max(u, w))] if s != t]
    neighbours = [sorted(s) for s in neighbours]
    sample = np.random.default_rng(1).integers(0, n, o.samples)
    print(f"N = {n}, {o.samples} random vertices; 64-byte lines per move")
    print("| numbering | position lines per move | normal lines per move |")
    print("|---|---|---|")
    for name, new in [
        ("the builder's (what vesica uses)", None),
        ("reverse Cuthill-McKee", rcm(neighbours)),
        ("3-D Morton curve", morton(x)),
    ]:
        p, q = measure(tris, new, sample, neighbours, star, outer)
        print(f"| {name} | {p:.2f} | {q:.2f} |", flush=True)
    bound_p = np.mean([-(-(len(neighbours[v]) + 1) * ITEM // LINE) for v in sample])
    bound_n = np.mean([-(-(len(star[v]) + len(outer[v])) * ITEM // LINE) for v in sample])
    print(f"| lower bound (all contiguous) | {bound_p:.2f} | {bound_n:.2f} |")


if __name__ == "__main__":
    sys.exit(main())
