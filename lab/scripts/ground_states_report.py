"""The ground-state benchmark's report: from the cached runs (WORK/results.jsonl) to
OUT.csv, the tables and the figures (ground_states_<scene>.png). Called by
lab/scripts/ground_states.py (also as `--analyze-only`), which passes itself as `gs` for the
scenes, the methods, the HMC and population settings and the results store.
"""
import csv
import json
import math
import os

import numpy as np

DELTA_REL = 0.005  # target: E <= E_best + delta, delta/N = 0.5 % of |E_best/N| (fixed before any result)
BOOT = 2000


def cell_stats(excess, cpu, delta):
    excess = np.asarray(excess, float)
    p = float(np.mean(excess <= delta))
    t = float(np.mean(cpu))
    return p, t, ttt99(p, t), float(np.median(excess))


def ttt99(p, t):
    """Time to reach the target with 99 % probability by independent repeats."""
    if p <= 0:
        return math.inf
    if p >= 1:
        return t
    return t * math.log(0.01) / math.log(1 - p)


def speedup(ex_m, cpu_m, ex_a, cpu_a, delta, rng):
    """Point estimate and bootstrap 95 % interval (seeds resampled within each cell) of
    the speed-up over the anneal: TTT99(anneal) / TTT99(method) when both cells reach the
    target at least once, else median excess (anneal) / median excess (method). Returns
    (kind, estimate, lo, hi)."""
    ex_m, cpu_m, ex_a, cpu_a = (np.asarray(x, float) for x in (ex_m, cpu_m, ex_a, cpu_a))

    def stat(em, cm, ea, ca, kind):
        if kind == "ttt":
            tm = ttt99(float(np.mean(em <= delta)), float(np.mean(cm)))
            ta = ttt99(float(np.mean(ea <= delta)), float(np.mean(ca)))
            if math.isinf(tm):
                return 0.0 if not math.isinf(ta) else 1.0
            return ta / tm
        mm, ma = float(np.median(em)), float(np.median(ea))
        if mm <= 0:
            return math.inf if ma > 0 else 1.0
        return ma / mm

    pm, pa = np.mean(ex_m <= delta), np.mean(ex_a <= delta)
    kind = "ttt" if (pm > 0 and pa > 0) else "excess"
    est = stat(ex_m, cpu_m, ex_a, cpu_a, kind)
    bs = np.empty(BOOT)
    for k in range(BOOT):
        im = rng.integers(0, len(ex_m), len(ex_m))
        ia = rng.integers(0, len(ex_a), len(ex_a))
        bs[k] = stat(ex_m[im], cpu_m[im], ex_a[ia], cpu_a[ia], kind)
    lo, hi = np.quantile(bs, [0.025, 0.975], method="inverted_cdf")
    return kind, est, float(lo), float(hi)


def over_budget(r, steps):
    """A run whose one HMC trajectory (`steps` leapfrog steps) does not fit in the budget per replica: the plan's
    floor (plan_sweeps), over budget. Decided from the row, so cached rows count too."""
    if not r.get("trajectories") or r.get("kind") not in ("run", "long"):
        return False
    return r["budget"] / r["replicas"] - steps * r["step_cost"] < 0.5


def fmt(x, d=3):
    if x is None:
        return ""
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    if isinstance(x, float) and math.isnan(x):
        return "nan"
    return f"{x:.{d}g}"


def analyze(a, gs):
    import csv

    rows = list(gs.Store(os.path.join(a.work, "results.jsonl")).rows.values())
    rng = np.random.default_rng(20130307)
    out_dir = os.path.dirname(os.path.abspath(a.out))
    fig_dir = a.figures or (os.path.join(out_dir, "figures") if os.path.basename(out_dir) in ("docs", "lab") else out_dir)
    os.makedirs(fig_dir, exist_ok=True)
    scenes = [s for s in gs.SCENES if any(r.get("scene") == s and r.get("kind") == "run" for r in rows)]
    table = ["# Ground-state benchmark: tables", ""]
    summary = []
    csv_rows = []
    for scene in scenes:
        n = gs.SCENES[scene]["n"]
        scored = [r for r in rows if r.get("scene") == scene and r.get("kind") in ("run", "long", "pilot")]
        e_best = min(r["e"] for r in scored)
        delta = DELTA_REL * abs(e_best)
        runs = [r for r in scored if r["kind"] == "run"]
        for r in sorted(scored, key=lambda r: (r["kind"], r.get("method", ""), r.get("budget", 0), r.get("seed", 0))):
            acc = r.get("pair_acceptance")
            csv_rows.append(
                dict(
                    scene=scene,
                    kind=r["kind"],
                    method=r.get("method", "plad4" if r["kind"] == "pilot" else ""),
                    budget=r.get("budget", ""),
                    seed=r.get("seed", ""),
                    n=n,
                    replicas=r.get("replicas", ""),
                    sweeps=r.get("sweeps", ""),
                    trajectories=r.get("trajectories", ""),
                    step_cost_sweeps=fmt(r.get("step_cost"), 4),
                    sweep_eq=fmt(r.get("sweep_eq"), 6),
                    over_budget="1" if over_budget(r, gs.HMC["steps"]) else "",
                    cpu_s=f"{r['cpu']:.3f}",
                    wall_s=f"{r['wall']:.3f}",
                    e_per_n=repr(r["e"]),
                    excess_per_n=repr(r["e"] - e_best),
                    quench_iterations=r.get("quench_iterations", ""),
                    pair_acceptance=";".join(f"{x:.3f}" for x in acc) if acc else "",
                    round_trips=r.get("round_trips", ""),
                    families_end=r.get("families_end", ""),
                    resamplings=r.get("resamplings", ""),
                    ladder=";".join(f"{x:.6g}" for x in r["ladder"]) if r.get("ladder") else "",
                )
            )
        budgets = sorted({r["budget"] for r in runs})
        methods = [m for m in gs.methods_for(scene) + ["anneal_sa"] if any(r["method"] == m for r in runs)]
        table += [
            f"## {gs.SCENES[scene]['title']} (`{scene}`, N = {n})",
            "",
            f"E_best/N = {e_best:.7g} (lowest of {len(scored)} runs, including "
            f"{sum(r['kind'] == 'long' for r in scored)} long anneals); delta/N = {delta:.3g}.",
            "",
            "| method | budget (sweep-eq) | seeds | CPU s | median (E-E_best)/N | IQR | p | TTT99 s | speed-up vs anneal [95%] |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        cells = {}
        for b in budgets:
            for m in methods:
                c = [r for r in runs if r["method"] == m and r["budget"] == b]
                if c:
                    cells[(m, b)] = c
        for m in methods:
            for b in budgets:
                c = cells.get((m, b))
                if not c:
                    continue
                ex = [r["e"] - e_best for r in c]
                cpu = [r["cpu"] for r in c]
                p, t, ttt, med = cell_stats(ex, cpu, delta)
                q1, q3 = np.percentile(ex, [25, 75])
                sp = ""
                spd = None
                if m != "anneal" and ("anneal", b) in cells:
                    an = cells[("anneal", b)]
                    spd = speedup(ex, cpu, [r["e"] - e_best for r in an], [r["cpu"] for r in an], delta, rng)
                    kind, est, lo, hi = spd
                    sp = f"{fmt(est)} [{fmt(lo)}, {fmt(hi)}] ({'TTT' if kind == 'ttt' else 'excess'})"
                table.append(
                    f"| {m} | {b} | {len(c)} | {t:.2f} | {med:.3g} | {q1:.3g} .. {q3:.3g} | {p:.2f} | {fmt(ttt)} | {sp} |"
                )
                summary.append(
                    dict(scene=scene, method=m, budget=b, seeds=len(c), cpu=t, median=med, q1=q1, q3=q3, p=p,
                         ttt=ttt, speedup=spd, sweep_eq=float(np.mean([r["sweep_eq"] for r in c])))
                )
        # diagnostics
        diag = []
        for m in methods:
            c = [r for r in runs if r["method"] == m]
            if any(r.get("pair_acceptance") for r in c):
                for b in budgets:
                    cb = [r for r in c if r["budget"] == b and r.get("pair_acceptance")]
                    if cb:
                        acc = np.array([r["pair_acceptance"] for r in cb])
                        rt = sum(r.get("round_trips", 0) for r in cb)
                        diag.append(f"| {m} | {b} | pair acceptance {', '.join(f'{x:.3f}' for x in acc.mean(0))} | round trips {rt} |")
            if any("families_end" in r for r in c):
                for b in budgets:
                    cb = [r for r in c if r["budget"] == b and "families_end" in r]
                    if cb:
                        fam = [r["families_end"] for r in cb]
                        res = [r["resamplings"] for r in cb]
                        diag.append(f"| {m} | {b} | families at the end {min(fam)}..{max(fam)} of {gs.POP['replicas']} | resamplings {int(np.mean(res))} |")
        if diag:
            table += ["", "| method | budget | exchange / population | |", "|---|---|---|---|"] + diag
        ladder = next((r["ladder"] for r in runs if r.get("ladder")), None)
        pilots = [r for r in rows if r.get("scene") == scene and r.get("kind") == "pilot"]
        if pilots:
            table += ["", f"Parameter-ladder pilots ({gs.SCENES[scene]['param'][0]}), {len(pilots)} runs, "
                      f"{sum(r['cpu'] for r in pilots):.1f} CPU s in all:", ""]
            for r in pilots:
                table.append(f"- values {', '.join(f'{x:.4g}' for x in r['ladder'])}: pair acceptance "
                             f"{', '.join(f'{x:.2f}' for x in r['pair_acceptance'])} ({r['cpu']:.1f} CPU s)")
            if ladder:
                table.append(f"- used: {', '.join(f'{x:.4g}' for x in ladder)}")
        calib = [r for r in runs if r.get("step_cost")]
        if calib:
            table += ["", f"One HMC leapfrog step = {calib[0]['step_cost']:.3f} sweeps (measured)."]
        for (m, b), c in sorted(cells.items()):
            over = [r for r in c if over_budget(r, gs.HMC["steps"])]
            if over:
                r0 = over[0]
                table.append(
                    f"- OVER BUDGET: {m} at {b}: one trajectory ({gs.HMC['steps']} steps = "
                    f"{gs.HMC['steps'] * r0['step_cost']:.1f} sweeps) costs more than the budget per replica "
                    f"({b / r0['replicas']:.1f} sweeps); its runs cost {r0['sweep_eq']:.1f} sweep-equivalents"
                )
        longs = [r for r in scored if r["kind"] == "long"]
        for lb in sorted({r["budget"] for r in longs}):
            lr = [r for r in longs if r["budget"] == lb]
            table.append(
                f"Long anneals ({lb} sweeps): (E - E_best)/N "
                + ", ".join(f"{r['e'] - e_best:.3g}" for r in lr)
                + f", {np.mean([r['cpu'] for r in lr]):.1f} CPU s each."
            )
        # verdict: methods whose interval excludes 1 at the two largest budgets
        top2 = budgets[-2:]
        for m in methods:
            if m == "anneal":
                continue
            sp = [x["speedup"] for x in summary if x["scene"] == scene and x["method"] == m and x["budget"] in top2]
            if len(sp) == 2 and all(x and x[2] > 1 for x in sp):
                table.append(f"- BEATS the anneal at budgets {top2}: {m}")
            elif len(sp) == 2 and all(x and x[3] < 1 for x in sp):
                table.append(f"- LOSES to the anneal at budgets {top2} (interval below 1): {m}")
        table.append("")
        plot_scene(scene, gs.SCENES[scene]["title"], [x for x in summary if x["scene"] == scene], e_best, delta, fig_dir, longs)
    with open(a.out + ".csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(csv_rows[0].keys()))
        w.writeheader()
        w.writerows(csv_rows)
    tpath = a.table or os.path.join(a.work, "ground_states_table.md")
    with open(tpath, "w") as f:
        f.write("\n".join(table) + "\n")
    with open(os.path.join(a.work, "summary.json"), "w") as f:
        json.dump(summary, f, default=lambda x: None if isinstance(x, float) and not math.isfinite(x) else x)
    print("\n".join(table))
    print(f"wrote {a.out}.csv, {tpath}, figures in {fig_dir}")


def plot_scene(scene, title, cells, e_best, delta, fig_dir, longs=()):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    pos = [c["median"] for c in cells if c["median"] > 0] + [c["q1"] for c in cells if c["q1"] > 0]
    pos += [r["e"] - e_best for r in longs if r["e"] > e_best]
    floor = (min(pos) / 3) if pos else delta / 10
    colours = {}
    for m in dict.fromkeys(c["method"] for c in cells):
        cs = sorted((c for c in cells if c["method"] == m), key=lambda c: c["budget"])
        base = m.split("+")[0]
        col = colours.setdefault(base, f"C{len(colours)}")
        x = [c["cpu"] for c in cs]
        y = [max(c["median"], floor) for c in cs]
        lo = [y[i] - max(cs[i]["q1"], floor) for i in range(len(cs))]
        hi = [max(cs[i]["q3"], floor) - y[i] for i in range(len(cs))]
        ax.errorbar(x, y, yerr=[lo, hi], color=col, ls="--" if m.endswith("+hmc") else "-",
                    marker="s" if m.endswith("+hmc") else "o", capsize=3, label=m)
    if longs:
        ax.plot([r["cpu"] for r in longs], [max(r["e"] - e_best, floor) for r in longs], "k*", ms=9,
                label="long anneals (" + ", ".join(str(b) for b in sorted({r["budget"] for r in longs})) + " sweeps)")
    ax.axhline(delta, color="grey", lw=0.8, ls=":", label="delta (target)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("CPU seconds per run (one thread, quench included)")
    ax.set_ylabel("median (E - E_best)/N  (bars: IQR; floor = 0)")
    ax.set_title(f"{title}\nE_best/N = {e_best:.6g}", fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    fig.savefig(os.path.join(fig_dir, f"ground_states_{scene}.png"), dpi=110)
    plt.close(fig)

