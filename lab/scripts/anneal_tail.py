#!/usr/bin/env python3
"""The anneal's tail (issue 19 item 3): the paper's fixed step against the step adapted
per stage ([sampler.step_adapt]), from a ground-state benchmark's results.jsonl.

    python3 lab/scripts/ground_states.py --vesica target/release/vesica --work WORK \\
        --out WORK/gs --scenes critical two_component line_tension control large \\
        --methods anneal anneal_sa --large-method anneal_sa --budgets 1250 3536 10000
    python3 lab/scripts/anneal_tail.py WORK/results.jsonl [--markdown]

Per scene and budget (sweeps, equal for both methods): the median quenched E/N of each, and the ratio of their median excess
over the scene's best energy seen by any run of the benchmark (E - E_best)/N, fixed /
adapted, with a 95% bootstrap interval over the seeds (>1: the adapted step ends lower). The CPU columns are the medians as
recorded; they compare only when both methods ran side by side in one session.
"""
import argparse
import json
import random
import statistics as st


def bootstrap_ratio(a, b, n=4000, seed=1):
    rng = random.Random(seed)
    rs = []
    for _ in range(n):
        ra = [rng.choice(a) for _ in a]
        rb = [rng.choice(b) for _ in b]
        mb = st.median(rb)
        rs.append(st.median(ra) / mb if mb > 0 else float("inf"))
    rs.sort()
    return rs[int(0.025 * n)], rs[int(0.975 * n)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results")
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args()
    rows = [json.loads(l) for l in open(a.results) if l.strip()]
    rows = [r for r in rows if "e" in r and r.get("kind") in ("run", "long")]
    scenes = sorted({r["scene"] for r in rows if r["method"] == "anneal_sa"})
    print("| scene | sweeps | seeds | E/N fixed | E/N adapted | excess fixed / adapted [95%] | CPU s fixed | CPU s adapted |")
    print("|---|---|---|---|---|---|---|---|")
    for s in scenes:
        srows = [r for r in rows if r["scene"] == s]
        eb = min(r["e"] for r in srows)
        for b in sorted({r["budget"] for r in srows if r["method"] == "anneal_sa"}):
            fx = {r["seed"]: r for r in srows if r["kind"] == "run" and r["method"] == "anneal" and r["budget"] == b}
            ad = {r["seed"]: r for r in srows if r["kind"] == "run" and r["method"] == "anneal_sa" and r["budget"] == b}
            seeds = sorted(set(fx) & set(ad))
            if not seeds:
                continue
            ef = [fx[k]["e"] - eb for k in seeds]
            ea = [ad[k]["e"] - eb for k in seeds]
            ma = st.median(ea)
            ratio = st.median(ef) / ma if ma > 0 else float("inf")
            lo, hi = bootstrap_ratio(ef, ea)
            print(
                f"| {s} | {b} | {len(seeds)} | {st.median(fx[k]['e'] for k in seeds):.5e} | "
                f"{st.median(ad[k]['e'] for k in seeds):.5e} | {ratio:.2f} [{lo:.2f}, {hi:.2f}] | "
                f"{st.median(fx[k]['cpu'] for k in seeds):.2f} | {st.median(ad[k]['cpu'] for k in seeds):.2f} |"
            )


if __name__ == "__main__":
    main()
