#!/usr/bin/env python3
"""The ground-state benchmark (issue 8): which sampler finds the lowest energy at equal CPU?

Every run is one `vesica run --threads 1` of a scene this script writes, with
`sampler.quench = true`, scored by `/best` attribute `lowest_total` (the lowest total
energy among the quenched best-seen configuration and the quenched final target slots)
divided by N. Its cost is measured as the child's user + system CPU seconds (os.wait4),
two runs at a time on the two cores, and also counted in sweep-equivalents:
replicas x sweeps + HMC trajectories x leapfrog steps x c, with c the measured cost of one
leapfrog step in sweeps (calibrated per scene, below). Every method of a scene gets the
same budgets in sweep-equivalents.

Methods (each also with `[sampler.hmc]`, "+hmc"):
  anneal   the paper's single anneal, linear T = 1e-3 -> 0
  anneal_sa  the same anneal with the displacement step adapted per stage
           ([sampler.step_adapt], target acceptance 0.3, stages of 1% of the anneal);
           not in the default method list (--methods anneal anneal_sa)
  best4    kind = "anneal", replicas = 4 (independent restarts), budget/4 sweeps each
  temper4  tempering, 4 slots, geometric ladder t_max = 1e-3, ln(T_s+1/T_s) = 1.81/sqrt(1.5 N)
           (the spacing a Gaussian energy with heat capacity 3N/2 predicts for ~20 % pair
           acceptance), the whole ladder scaled linearly to 0 by the schedule, exchanges
           every 10 sweeps, budget/4 sweeps each
  pop8     population annealing, 8 replicas, budget/8 sweeps each, every = 10 sweeps per
           temperature step, ess_fraction = 0.5, systematic resampling
  plad4    parameter-ladder exchange at one (annealed) temperature, 4 slots, budget/4 each,
           over energy.theta_c_deg (critical scenes) or material.line_tension; spacing
           from pilot runs (see `pilot_ladder`)
HMC variant: one 100-step trajectory about every 40 sweeps (`plan_sweeps` sets every so
that the total sweep-equivalents equal the budget), dt = 0.05 adapted towards acceptance
0.7 during a burn-in of max(every, sweeps/10) sweeps.

Results are cached: one JSON line per finished run in WORK/results.jsonl; rerunning skips
finished runs, so an interrupted benchmark resumes.

    python3 lab/scripts/ground_states.py --vesica /tmp/vesica-bench/vesica \\
        --work /tmp/gs_bench --out lab/ground_states   # all scenes, ~1900 CPU s, 2 at a time
    python3 lab/scripts/ground_states.py ... --scenes critical --budgets 1250 3536 10000 40000
    python3 lab/scripts/ground_states.py --quick --work DIR --out DIR/gs   # ~20 CPU s
    python3 lab/scripts/ground_states.py --analyze-only --work DIR --out lab/ground_states

Writes OUT.csv (every scored run), the tables (--table, default WORK/ground_states_table.md,
with a verdict line per method that beats or loses to the anneal at the two largest
budgets) and ground_states_<scene>.png (--figures, default lab/figures/ for
lab/ground_states, else beside OUT).
"""
import argparse
import concurrent.futures as cf
import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np

T_START = 1e-3
HMC = dict(every=40, steps=100, dt=0.05, target_acceptance=0.7)
POP = dict(replicas=8, every=10, ess_fraction=0.5)
REPS = 4  # best-of-R, tempering and parameter-ladder slots

# ---------------------------------------------------------------------------- scenes


def mesh_n(p, q):
    return 10 * (p * p + p * q + q * q) + 2


SCENES = {
    # name: dict(text (TOML tables for mesh/material/energy), N, param (ladder key or None),
    #            hard (bool), large (bool))
    "critical": dict(
        title="critical angle (7,4), gamma 800, theta_c 4 deg",
        toml="""[mesh]
p = 7
q = 4
[material]
eps = 2.0
fvk = 800.0
[energy]
bend = "critical"
theta_c_deg = 4.0
""",
        n=mesh_n(7, 4),
        param=("energy.theta_c_deg", 4.0),
        hard=True,
    ),
    "two_component": dict(
        title="two-component (7,4), 5% soft, no line tension",
        toml="""[mesh]
p = 7
q = 4
[[material.types]]
name = "hard"
eps = 2.0
kappa = 0.2
fraction = 0.95
[[material.types]]
name = "soft"
eps = 2.0
kappa = 0.002
fraction = 0.05
[energy]
bend = "seung-nelson"
""",
        n=mesh_n(7, 4),
        param=None,
        hard=True,
    ),
    "line_tension": dict(
        title="two-component (7,4), 20% soft, line tension 5e-3",
        toml="""[mesh]
p = 7
q = 4
[material]
line_tension = 5e-3
[[material.types]]
name = "hard"
eps = 2.0
kappa = 0.05
fraction = 0.8
[[material.types]]
name = "soft"
eps = 2.0
kappa = 0.001
fraction = 0.2
[energy]
bend = "seung-nelson"
""",
        n=mesh_n(7, 4),
        param=("material.line_tension", 5e-3),
        hard=True,
    ),
    "control": dict(
        title="control: one-component buckled (7,4), gamma 3500",
        toml="""[mesh]
p = 7
q = 4
[material]
eps = 2.0
fvk = 3500.0
[energy]
bend = "seung-nelson"
""",
        n=mesh_n(7, 4),
        param=None,
        hard=False,
    ),
    "large": dict(
        title="critical angle (18,10), N = 6042, gamma 800, theta_c 4 deg",
        toml="""[mesh]
p = 18
q = 10
[material]
eps = 2.0
fvk = 800.0
[energy]
bend = "critical"
theta_c_deg = 4.0
""",
        n=mesh_n(18, 10),
        param=("energy.theta_c_deg", 4.0),
        hard=True,
        large=True,
    ),
}

BASE_METHODS = ["anneal", "best4", "temper4", "pop8", "plad4"]


def methods_for(scene):
    ms = [m for m in BASE_METHODS if m != "plad4" or SCENES[scene]["param"]]
    return [v for m in ms for v in (m, m + "+hmc")]


# ------------------------------------------------------------------------- the runs


def replicas_of(method):
    base = method.split("+")[0]
    return {"anneal": 1, "anneal_sa": 1, "best4": REPS, "temper4": REPS, "pop8": POP["replicas"], "plad4": REPS}[base]


def plan_sweeps(method, budget, c):
    """(local sweeps per replica, trajectories per replica, HMC `every`) for a budget in
    sweep-equivalents (replicas x (sweeps + trajectories x steps x c)). With HMC, k =
    round(per / (40 + steps c)) trajectories (at least 1), sweeps = per - k steps c, and
    every = sweeps // k (about 40), so that the cost matches the budget within about 1%
    (sweeps // every can exceed k by one; lab/ground_states.csv: 0.998 - 1.012). Where
    one trajectory costs more than the budget per replica, the plan is its floor, one
    sweep and one trajectory: over budget, and flagged so (`over_budget`)."""
    r = replicas_of(method)
    per = budget / r
    if not method.endswith("+hmc"):
        return int(round(per)), 0, None
    j = HMC["steps"] * c
    k = max(1, int(round(per / (HMC["every"] + j))))
    s = max(1, int(round(per - k * j)))
    every = max(1, s // k)
    return s, s // every, every


def scene_text(scene, method, sweeps, seed, ladder=None, hmc=True, every=None):
    """The whole scene file for one run."""
    n = SCENES[scene]["n"]
    base = method.split("+")[0]
    lines = [f"seed = {seed}", SCENES[scene]["toml"]]
    kind = {"anneal": "anneal", "anneal_sa": "anneal", "best4": "anneal", "temper4": "tempering", "pop8": "population", "plad4": "tempering"}[base]
    s = [
        "[sampler]",
        f'kind = "{kind}"',
        f"sweeps = {sweeps}",
        "step = 0.05",
        "quench = true",
        f"replicas = {replicas_of(method)}",
        # The committed benchmark (lab/ground_states.md) was measured with the random
        # order, the default until lab/performance.md's measurements: pinned so it remakes.
        'order = "random"',
    ]
    if base == "temper4":
        lnr = 1.81 / math.sqrt(1.5 * n)
        t_min = T_START * math.exp(-lnr * (REPS - 1))
        s += [f"t_min = {t_min!r}", f"t_max = {T_START!r}", "exchange_every = 10", 'ladder = "geometric"']
    if base == "plad4":
        s += [f"t_min = {T_START!r}", f"t_max = {T_START!r}", "exchange_every = 10", 'ladder = "geometric"']
    if method.endswith("+hmc") and hmc:
        e = every or HMC["every"]
        s.append(f"burnin = {min(sweeps, max(e, sweeps // 10))}")
    lines.append("\n".join(s))
    lines.append(f'[sampler.schedule]\nkind = "linear"\nt_start = {T_START!r}\nt_end = 0.0')
    if base == "anneal_sa":
        # Stages of 1% of the anneal, as the default's 1000 sweeps are of the 100 000 of
        # runs/ground_state.toml; the default target acceptance.
        lines.append(f"[sampler.step_adapt]\nevery = {max(1, sweeps // 100)}")
    if base == "pop8":
        lines.append(
            f'[sampler.population]\nevery = {POP["every"]}\n'
            + f'ess_fraction = {POP["ess_fraction"]}\nresampling = "systematic"'
        )
    if base == "plad4":
        key, _ = SCENES[scene]["param"]
        vals = ", ".join(repr(float(v)) for v in ladder)
        lines.append(f'[sampler.parameter_ladder]\nkey = "{key}"\nvalues = [{vals}]')
    if method.endswith("+hmc") and hmc:
        lines.append(
            "[sampler.hmc]\n"
            f"every = {every or HMC['every']}\nsteps = {HMC['steps']}\ndt = {HMC['dt']}\n"
            f"target_acceptance = {HMC['target_acceptance']}\nadapt = true"
        )
    big = sweeps + 1
    lines.append(
        f"[output]\nsample_every = {max(1, sweeps // 20)}\nframe_every = {big}\ncheckpoint_every = {big}"
    )
    return "\n".join(lines) + "\n"


def run_vesica(vesica, text, path, quench=True, threads=1):
    """Run one scene; returns (cpu seconds, wall seconds, h5 path)."""
    if not quench:
        text = text.replace("quench = true", "quench = false")
    toml = path + ".toml"
    h5 = path + ".h5"
    with open(toml, "w") as f:
        f.write(text)
    t0 = time.time()
    with open(path + ".log", "w") as log:
        p = subprocess.Popen(
            [vesica, "run", toml, "-o", h5, "--force", "--threads", str(threads)], stdout=log, stderr=subprocess.STDOUT
        )
        _, status, ru = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
    wall = time.time() - t0
    if p.returncode != 0:
        with open(path + ".log") as f:
            raise RuntimeError(f"vesica failed ({p.returncode}) on {toml}: {f.read()[-2000:]}")
    return ru.ru_utime + ru.ru_stime, wall, h5


def read_result(h5, n):
    import vesica

    run = vesica.open(h5)
    q = run.quench()
    out = dict(
        e=float(run.best()["lowest_total"]) / n,
        quench_iterations=int(np.sum(q["iterations"])),
        quench_converged=int(np.min(q["converged"])),
    )
    ex = run.exchange()
    if ex is not None:
        out["pair_acceptance"] = [float(x) for x in ex["pairs"]["acceptance"]]
        out["round_trips"] = int(np.sum(ex["replicas"]["round_trips"]))
    p = run.population()
    if p is not None:
        # A run shorter than one temperature step has no step records.
        out["families_end"] = int(np.unique(p["ancestors"]).size)
        out["resamplings"] = int(np.sum(p["resampled"]))
        ess = np.atleast_1d(p["ess"])
        out["ess_min"] = float(np.min(ess)) if ess.size else float(len(p["ancestors"]))
    return out


class Store:
    def __init__(self, path):
        self.path = path
        self.lock = threading.Lock()
        self.rows = {}
        if os.path.exists(path):
            with open(path) as f:
                for line in f:
                    line = line.strip()
                    if line:
                        r = json.loads(line)
                        self.rows[r["key"]] = r

    def get(self, key):
        return self.rows.get(key)

    def put(self, row):
        with self.lock:
            self.rows[row["key"]] = row
            with open(self.path, "a") as f:
                f.write(json.dumps(row) + "\n")
                f.flush()
                os.fsync(f.fileno())


class Bench:
    def __init__(self, args):
        self.a = args
        os.makedirs(os.path.join(args.work, "runs"), exist_ok=True)
        self.store = Store(os.path.join(args.work, "results.jsonl"))
        self.pool = cf.ThreadPoolExecutor(max_workers=args.jobs)

    def job(self, key, fn):
        """Run fn() -> dict unless `key` is cached; returns the row (a future)."""
        row = self.store.get(key)
        if row is not None:
            f = cf.Future()
            f.set_result(row)
            return f

        def go():
            r = fn()
            r["key"] = key
            self.store.put(r)
            print(f"[{time.strftime('%H:%M:%S')}] {key}: {json.dumps({k: v for k, v in r.items() if k != 'key'})}", flush=True)
            return r

        return self.pool.submit(go)

    def path(self, key):
        return os.path.join(self.a.work, "runs", key.replace("/", "_"))

    # -- the cost of a leapfrog step, in sweeps
    def calibrate(self, scene):
        """c = CPU of one leapfrog step / CPU of one sweep, from three runs without
        quench: S and 2S plain sweeps (their difference is S sweeps without the start-up
        cost) and S sweeps with one 100-step trajectory every 10 sweeps."""
        s = 1000 if (SCENES[scene].get("large") or self.a.quick) else 4000
        futs = {}
        for v, m, sw, every in (("plain", "anneal", s, 0), ("plain2", "anneal", 2 * s, 0), ("hmc", "anneal+hmc", s, 10)):
            key = f"calib/{scene}/{v}/{s}"
            text = scene_text(scene, m, sw, 7, every=every or None)

            def fn(text=text, key=key, sw=sw):
                cpu, wall, h5 = run_vesica(self.a.vesica, text, self.path(key), quench=False)
                os.remove(h5)
                return dict(kind="calib", scene=scene, cpu=cpu, wall=wall, sweeps=sw)

            futs[v] = self.job(key, fn)
        return futs

    def step_cost(self, scene, futs):
        s = futs["plain"].result()["sweeps"]
        plain, plain2, hmc = (futs[k].result()["cpu"] for k in ("plain", "plain2", "hmc"))
        steps = (s // 10) * HMC["steps"]
        per_sweep = max(plain2 - plain, 1e-9) / s
        c = max(1e-3, (hmc - plain) / steps / per_sweep)
        print(f"{scene}: one leapfrog step = {c:.3f} sweeps (sweep {per_sweep*1e3:.3f} ms CPU)", flush=True)
        return c

    # -- the parameter ladder's spacing, from pilot runs
    def pilot_ladder(self, scene, budget, c):
        """Rule: 4 values from the scene's own value. theta_c: geometric, theta_c * f^s,
        starting f = 1.25; line tension: Gamma (1 - s d), starting d = 1/3 (down to 0).
        A pilot run (plad4, smallest budget, one seed) measures the mean pair acceptance;
        below 0.1 the spread (ln f, or d) is halved, above 0.4 doubled (d at most 1/3),
        at most 4 pilots; the last pilot's ladder is used."""
        key, v0 = SCENES[scene]["param"]
        spread = 1.25 if key == "energy.theta_c_deg" else 1.0 / 3.0
        ladder = None
        history = []
        for it in range(1 if self.a.quick else 4):
            if key == "energy.theta_c_deg":
                ladder = [v0 * spread**s for s in range(REPS)]
            else:
                ladder = [v0 * (1 - s * spread) for s in range(REPS)]
                ladder[-1] = max(ladder[-1], 0.0)
            sweeps, _, _ = plan_sweeps("plad4", budget, c)
            k = f"pilot/{scene}/{it}/{spread:.6g}"
            text = scene_text(scene, "plad4", sweeps, 99, ladder=ladder)

            def fn(text=text, k=k, ladder=ladder):
                cpu, wall, h5 = run_vesica(self.a.vesica, text, self.path(k))
                r = read_result(h5, SCENES[scene]["n"])
                os.remove(h5)
                r.update(kind="pilot", scene=scene, cpu=cpu, wall=wall, ladder=ladder, sweeps=sweeps)
                return r

            r = self.job(k, fn).result()
            acc = float(np.mean(r["pair_acceptance"]))
            history.append((ladder, r["pair_acceptance"], r["cpu"]))
            if acc < 0.1:
                spread = math.sqrt(spread) if key == "energy.theta_c_deg" else spread / 2
            elif acc > 0.4 and not (key != "energy.theta_c_deg" and spread >= 1 / 3):
                spread = spread**2 if key == "energy.theta_c_deg" else min(1 / 3, spread * 2)
            else:
                break
        print(f"{scene}: parameter ladder {ladder} (pilots: {history})", flush=True)
        return ladder

    def one(self, scene, method, budget, seed, c, ladder, tag="run"):
        sweeps, traj, every = plan_sweeps(method, budget, c)
        r = replicas_of(method)
        key = f"{tag}/{scene}/{method}/{budget}/{seed}"
        text = scene_text(scene, method, sweeps, seed, ladder=ladder, every=every)

        def fn():
            cpu, wall, h5 = run_vesica(self.a.vesica, text, self.path(key))
            res = read_result(h5, SCENES[scene]["n"])
            if not self.a.keep:
                os.remove(h5)
            res.update(
                kind=tag,
                scene=scene,
                method=method,
                budget=budget,
                seed=seed,
                cpu=cpu,
                wall=wall,
                replicas=r,
                sweeps=sweeps,
                trajectories=traj * r,
                hmc_every=every,
                step_cost=c,
                sweep_eq=r * (sweeps + traj * HMC["steps"] * c),
                ladder=ladder if method.startswith("plad4") else None,
            )
            return res

        return self.job(key, fn)

    def run_scene(self, scene, budgets, seeds, methods, n_long, calib=None):
        c = self.step_cost(scene, calib or self.calibrate(scene))
        ladder = None
        if any(m.startswith("plad4") for m in methods):
            ladder = self.pilot_ladder(scene, budgets[0], c)
        futs = []
        for i in range(n_long):
            futs.append(self.one(scene, "anneal", 4 * budgets[-1], 500 + i, c, None, tag="long"))
        for b in budgets:
            for seed in seeds:
                for m in methods:
                    futs.append(self.one(scene, m, b, seed, c, ladder))
        return futs


def pick_large_method(rows, top_budget):
    """The best small-shell method other than the anneal: lowest mean (over the hard
    small scenes) of its median (E - E_best)/N at the top budget."""
    hard = [s for s, d in SCENES.items() if d["hard"] and not d.get("large")]
    scores = {}
    for s in hard:
        srows = [r for r in rows if r.get("scene") == s and r.get("kind") in ("run", "long")]
        if not srows:
            continue
        eb = min(r["e"] for r in srows)
        for m in {r["method"] for r in srows if r["kind"] == "run"}:
            es = [r["e"] - eb for r in srows if r["kind"] == "run" and r["method"] == m and r["budget"] == top_budget]
            if es:
                scores.setdefault(m, []).append(float(np.median(es)))
    cands = {m: np.mean(v) for m, v in scores.items() if m != "anneal" and len(v) == len(hard)}
    if not cands:
        return "best4"
    return min(cands, key=cands.get)


def run_all(a):
    b = Bench(a)
    if a.quick:
        plan = [("critical", [500, 2000], [1, 2], methods_for("critical"), 1)]
        large = None
    else:
        small_b = a.budgets
        plan = [
            (s, small_b, list(range(1, a.seeds + 1)), a.methods or methods_for(s), 3)
            for s in ("critical", "two_component", "line_tension", "control")
            if s in a.scenes
        ]
        large = (a.large_budgets, [1, 2, 3], 2) if "large" in a.scenes else None
    futs = []
    # scenes are queued one after another; the pool runs a.jobs runs at a time
    calib = {p[0]: b.calibrate(p[0]) for p in plan}
    for scene, budgets, seeds, methods, n_long in plan:
        futs += b.run_scene(scene, budgets, seeds, methods, n_long, calib[scene])
    for f in futs:
        f.result()
    if large is not None:
        budgets, seeds, n_long = large
        m = a.large_method or pick_large_method(list(b.store.rows.values()), a.budgets[-1])
        print(f"large shell: anneal and {m}", flush=True)
        for f in b.run_scene("large", budgets, seeds, ["anneal", m], n_long):
            f.result()
    b.pool.shutdown()
    return b.store


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vesica", default="target/release/vesica")
    ap.add_argument("--work", default="/tmp/ground_states")
    ap.add_argument("--out", default="lab/ground_states")
    ap.add_argument("--quick", action="store_true", help="one scene, 2 budgets, 2 seeds, all methods")
    ap.add_argument("--analyze-only", action="store_true", help="only tabulate and plot WORK/results.jsonl")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once (each one thread)")
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--budgets", type=int, nargs="+", default=[1250, 3536, 10000])
    ap.add_argument("--large-budgets", type=int, nargs="+", default=[1250, 3536, 10000])
    ap.add_argument("--large-method", default=None)
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=list(SCENES),
                    help="which scenes to run (default all)")
    ap.add_argument("--methods", nargs="+", default=None,
                    help="methods of the small scenes (default: every base method and its +hmc)")
    ap.add_argument("--keep", action="store_true", help="keep the .h5 files")
    ap.add_argument("--table", default=None, help="markdown tables (default WORK/ground_states_table.md)")
    ap.add_argument("--figures", default=None, help="figure directory (default lab/figures for lab/ground_states)")
    a = ap.parse_args()
    a.vesica = os.path.abspath(a.vesica)
    if not a.analyze_only:
        run_all(a)
    # The tables and figures: lab/scripts/ground_states_report.py.
    import ground_states_report

    ground_states_report.analyze(a, sys.modules[__name__])


if __name__ == "__main__":
    main()
