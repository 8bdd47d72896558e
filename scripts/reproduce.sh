#!/usr/bin/env bash
# Reproduces the paper's figures as documented in docs/reproduce.md: runs the bundled
# scenes (scaled down where the full run would take days here) and renders them into
# docs/figures/. About 6 minutes on 2 cores. Usage: scripts/reproduce.sh [FIGURE...]
# with FIGURE among fig1 fig3 fig4 fig6 fig7 curve (default: all of these), or
# fig6_paper: the paper-scale Fig. 6 ((18,10), N = 6042; hours here, see
# docs/reproduce.md), which is never part of the default. Its sweeps live in
# FIG6_DIR (default $OUT/fig6_paper); every point already complete there is skipped, so
# on a finished directory it only redraws; NORUN=1 never runs a point (it fails if the
# sweeps are not complete).
set -euo pipefail
cd "$(dirname "$0")/.."
V=target/release/vesica
# The committed figures were drawn with the random sweep order, the default until the
# measurements of lab/performance.md: pinned, so that they remake byte for byte.
# ORDER=sequential draws the single runs (fig1, fig3, fig4, fig7) with today's default;
# the sweeps (curve, fig6, fig6_paper) pin the order in their sweep files.
ORDER=${ORDER:-random}
OUT=${OUT:-/tmp/vesica-reproduce}
FIG=docs/figures
mkdir -p "$OUT" "$FIG"
[ -x "$V" ] || cargo build --release
figs=("$@")
has() { [ ${#figs[@]} -eq 0 ] && [ "$1" != fig6_paper ] && return 0; for f in "${figs[@]}"; do [ "$f" = "$1" ] && return 0; done; return 1; }
snap() { python3 scripts/snapshot.py "$1" -o "$2"; }
timed() { local t0=$SECONDS; "$@"; echo "  ($((SECONDS - t0)) s: $*)"; }

if has fig1; then
  timed $V run runs/buckling.toml -o "$OUT/fig1_g170.h5" --force -q --set sampler.quench=true --set sampler.order=$ORDER
  timed $V run runs/buckling.toml -o "$OUT/fig1_g3500.h5" --force -q --set material.fvk=3500 --set sampler.quench=true --set sampler.order=$ORDER
  snap "$OUT/fig1_g170.h5" "$FIG/fig1_gamma170.png"
  snap "$OUT/fig1_g3500.h5" "$FIG/fig1_gamma3500.png"
fi
if has fig3; then
  timed $V run runs/two_component.toml -o "$OUT/fig3.h5" --force -q --set sampler.order=$ORDER
  snap "$OUT/fig3.h5" "$FIG/fig3_two_component.png"
fi
if has fig4; then
  timed $V run runs/line_tension.toml -o "$OUT/fig4.h5" --force -q --set sampler.order=$ORDER
  snap "$OUT/fig4.h5" "$FIG/fig4_line_tension.png"
fi
if has fig7; then
  timed $V run runs/critical_angle.toml -o "$OUT/fig7.h5" --force -q --set sampler.order=$ORDER
  snap "$OUT/fig7.h5" "$FIG/fig7_critical_angle.png"
fi
if has curve; then
  timed python3 scripts/buckling_curve.py -o "$FIG/buckling_curve.png"
fi
if has fig6 && [ -f runs/fig6_sweep.toml ]; then
  timed $V sweep runs/fig6_sweep.toml -o "$OUT/fig6" --force
  python3 scripts/phase_diagram.py "$OUT/fig6" -o "$FIG/fig6_phase_diagram.png"
  # Four of the points side by side.
  for i in 0 3 6 8; do snap "$OUT/fig6/point_00$i.h5" "$OUT/fig6/point_00$i.png"; done
  python3 - "$OUT/fig6" "$FIG/fig6_examples.png" <<'PY'
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.image as im
import matplotlib.pyplot as plt
d, out = sys.argv[1], sys.argv[2]
titles = ["fvk 100, 3 deg", "fvk 500, 3 deg", "fvk 2500, 3 deg", "fvk 2500, 20 deg"]
fig, ax = plt.subplots(1, 4, figsize=(16, 4.5))
for a, i, t in zip(ax, [0, 3, 6, 8], titles):
    a.imshow(im.imread(f"{d}/point_00{i}.png"))
    a.set_title(t)
    a.axis("off")
fig.tight_layout()
fig.savefig(out, dpi=80)
PY
fi
if has fig6_paper; then
  D=${FIG6_DIR:-$OUT/fig6_paper}
  sweep() { # sweep FILE DIR: run the missing points (all skipped on a finished directory)
    if [ "${NORUN:-0}" = 1 ]; then
      [ -f "$2/summary.csv" ] || { echo "NORUN=1 but $2/summary.csv is missing" >&2; exit 2; }
    else
      timed $V sweep "$1" -o "$2"
    fi
  }
  sweep runs/fig6_paper.toml "$D/main"
  sweep runs/fig6_paper_seeds.toml "$D/seeds"
  sweep runs/fig6_paper_budget.toml "$D/budget"
  sweep runs/fig6_paper_25_0.toml "$D/achiral"
  cp "$D/main/summary.csv" "$FIG/fig6_paper.csv"
  cp "$D/achiral/summary.csv" "$FIG/fig6_paper_25_0.csv"
  python3 scripts/fig6_paper.py diagram "$D/main" -o "$FIG/fig6_paper.png" \
    --title "(18,10), N = 6042: 195 points, anneal 20 000 sweeps + quench"
  python3 scripts/fig6_paper.py diagram "$D/achiral" -o "$FIG/fig6_paper_25_0.png" \
    --title "(25,0), N = 6252: 35 points, anneal 20 000 sweeps + quench"
  python3 scripts/fig6_paper.py montage "$D/main" -o "$FIG/fig6_paper_montage.png"
  python3 scripts/fig6_paper.py checks "$D/main" --seeds "$D/seeds" --budget "$D/budget" \
    --achiral "$D/achiral" > "$FIG/fig6_paper_checks.md"
  # The same two points on the chiral and the achiral shell (gamma 10 000, theta_c 25 and 6).
  python3 - "$D" "$FIG/fig6_paper_chirality.png" <<'PY'
import os, sys, tempfile
import matplotlib
matplotlib.use("Agg")
import matplotlib.image as im
import matplotlib.pyplot as plt
import vesica
d, out = sys.argv[1], sys.argv[2]
items = [("main/point_162.h5", "(18,10), gamma 10000, theta_c 25: sharp icosahedron"),
         ("achiral/point_029.h5", "(25,0), gamma 10000, theta_c 25: sharp icosahedron"),
         ("main/point_156.h5", "(18,10), gamma 10000, theta_c 6: irregular polyhedron"),
         ("achiral/point_027.h5", "(25,0), gamma 10000, theta_c 6: irregular polyhedron")]
fig, ax = plt.subplots(1, 4, figsize=(16, 4.6))
with tempfile.TemporaryDirectory() as t:
    for a, (f, title) in zip(ax, items):
        p = os.path.join(t, "x.png")
        vesica.open(os.path.join(d, f)).snapshot(out=p, title="")
        a.imshow(im.imread(p))
        a.set_title(title, fontsize=9)
        a.axis("off")
fig.tight_layout()
fig.savefig(out, dpi=80, bbox_inches="tight")
PY
fi
echo "figures in $FIG"
