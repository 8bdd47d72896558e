//! The ground-state benchmark script (lab/scripts/ground_states.py) in its `--quick` form,
//! on the binary built here: every method gets a row per budget with finite numbers,
//! every run costs its budget in sweep-equivalents, and a rerun finds every run cached.
//! It asserts nothing about which method wins. Skipped, with a message, when python3 or
//! its h5py / numpy / matplotlib are missing.

use std::path::Path;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The quick subset: one scene (`critical`), these budgets, these methods.
const BUDGETS: [u32; 2] = [500, 2000];
/// Leapfrog steps per trajectory (lab/scripts/ground_states.py, `HMC["steps"]`).
const HMC_STEPS: f64 = 100.0;
const METHODS: [&str; 10] = [
    "anneal",
    "anneal+hmc",
    "best4",
    "best4+hmc",
    "temper4",
    "temper4+hmc",
    "pop8",
    "pop8+hmc",
    "plad4",
    "plad4+hmc",
];

fn have_python() -> bool {
    match crate::common::command("python3")
        .args(["-c", "import h5py, numpy, matplotlib"])
        .output()
    {
        Ok(o) if o.status.success() => true,
        _ => {
            eprintln!(
                "SKIPPED: python3 with h5py, numpy and matplotlib is needed (scripts/setup.sh)"
            );
            false
        }
    }
}

fn quick(work: &Path) -> String {
    let o = crate::common::command("python3")
        .arg(Path::new(ROOT).join("lab/scripts/ground_states.py"))
        .args([
            "--quick",
            "--vesica",
            env!("CARGO_BIN_EXE_vesica"),
            "--work",
        ])
        .arg(work)
        .arg("--out")
        .arg(work.join("gs"))
        .arg("--table")
        .arg(work.join("table.md"))
        .arg("--figures")
        .arg(work)
        .env("MPLBACKEND", "Agg")
        .output()
        .expect("python3");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.status.success(),
        "ground_states.py --quick failed:\n{text}"
    );
    text
}

fn finite(s: &str, what: &str) -> f64 {
    let x: f64 = s
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("{what}: {s:?} is not a number"));
    assert!(x.is_finite(), "{what}: {x} is not finite");
    x
}

#[test]
fn quick_benchmark_tabulates_every_method_at_equal_cost() {
    if !have_python() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path();
    quick(work);

    // the table: one row per method and budget, finite CPU, median excess and p
    let table = std::fs::read_to_string(work.join("table.md")).unwrap();
    for m in METHODS {
        for b in BUDGETS {
            let row = table
                .lines()
                .find(|l| {
                    let c: Vec<&str> = l.split('|').map(str::trim).collect();
                    c.len() > 9 && c[1] == m && c[2] == b.to_string()
                })
                .unwrap_or_else(|| panic!("no row for {m} at budget {b} in\n{table}"));
            let c: Vec<&str> = row.split('|').map(str::trim).collect();
            assert_eq!(c[3], "2", "{m} {b}: seeds");
            assert!(finite(c[4], "CPU s") > 0.0, "{row}");
            assert!(finite(c[5], "median excess") >= 0.0, "{row}");
            let p = finite(c[7], "p");
            assert!((0.0..=1.0).contains(&p), "{row}");
            if m != "anneal" {
                assert!(!c[9].is_empty(), "{m} {b}: no speed-up column: {row}");
            }
        }
    }

    // the raw rows: every scored run finite, every benchmark run at its budget in
    // sweep-equivalents (replicas x sweeps + trajectories x steps x step cost)
    let csv = std::fs::read_to_string(work.join("gs.csv")).unwrap();
    let mut lines = csv.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (kind, method, budget, e, eq, cpu, ex) = (
        col("kind"),
        col("method"),
        col("budget"),
        col("e_per_n"),
        col("sweep_eq"),
        col("cpu_s"),
        col("excess_per_n"),
    );
    let (over, replicas, step_cost, sweeps, trajectories) = (
        col("over_budget"),
        col("replicas"),
        col("step_cost_sweeps"),
        col("sweeps"),
        col("trajectories"),
    );
    let mut runs = 0;
    let mut zero_excess = 0;
    for l in lines {
        let c: Vec<&str> = l.split(',').collect();
        let en = finite(c[e], "E/N");
        assert!(en > 0.0, "{l}");
        let x = finite(c[ex], "excess");
        assert!(x >= 0.0, "excess below the best: {l}");
        if x == 0.0 {
            zero_excess += 1;
        }
        assert!(finite(c[cpu], "cpu") > 0.0, "{l}");
        if c[kind] == "run" {
            runs += 1;
            let b = finite(c[budget], "budget");
            let q = finite(c[eq], "sweep_eq");
            if c[over] == "1" {
                // Only where one trajectory (HMC_STEPS leapfrog steps at the measured
                // step cost) does not fit in the budget per replica; then the run is the
                // plan's floor, one sweep and one trajectory per replica, and the table
                // says so.
                let r = finite(c[replicas], "replicas");
                let one = HMC_STEPS * finite(c[step_cost], "step cost");
                assert!(c[method].ends_with("+hmc"), "{l}");
                assert!(
                    b / r - one < 0.5 + 1e-3,
                    "flagged over budget, but fits: {l}"
                );
                assert_eq!(finite(c[sweeps], "sweeps"), 1.0, "{l}");
                assert_eq!(finite(c[trajectories], "trajectories"), r, "{l}");
                let note = format!("OVER BUDGET: {} at {}:", c[method], c[budget]);
                assert!(table.contains(&note), "no {note:?} in\n{table}");
            } else {
                assert!(
                    (q / b - 1.0).abs() < 0.05,
                    "{} at budget {b} cost {q} sweep-equivalents",
                    c[method]
                );
            }
        }
    }
    assert_eq!(runs, METHODS.len() * BUDGETS.len() * 2, "benchmark runs");
    assert!(zero_excess >= 1, "E_best is the lowest energy of some run");

    let png = std::fs::read(work.join("ground_states_critical.png")).unwrap();
    assert!(png.len() > 10_000 && png[..4] == *b"\x89PNG", "the plot");

    // a rerun finds every run in the results file and runs nothing again
    let before = std::fs::read_to_string(work.join("results.jsonl")).unwrap();
    quick(work);
    let after = std::fs::read_to_string(work.join("results.jsonl")).unwrap();
    assert_eq!(before, after, "a rerun repeated finished runs");
}

/// runs/ground_state.toml holds only the method: under any shell (here a two-type one
/// with a line tension) it runs, anneals and quenches; on its own it is refused.
#[test]
fn recommended_method_runs_as_a_base_under_a_shell() {
    let dir = tempfile::tempdir().unwrap();
    let method = Path::new(ROOT).join("runs/ground_state.toml");
    let scene = dir.path().join("shell.toml");
    let hard = crate::common::Type::new("hard", 2.0, 0.05);
    let soft = crate::common::Type::new("soft", 2.0, 0.001);
    crate::common::Scene::new()
        .set("base", method.to_str().unwrap())
        .mesh(3, 1)
        .line_tension(5e-3)
        .types(&[hard, soft], &[0.8, 0.2])
        .write(dir.path(), "shell.toml");
    let out = dir.path().join("o.h5");
    let o = crate::common::command(env!("CARGO_BIN_EXE_vesica"))
        .arg("run")
        .arg(&scene)
        .arg("-o")
        .arg(&out)
        .args(["--set", "sampler.sweeps=300", "--threads", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{text}");
    assert!(
        text.contains("quench slot 0"),
        "the method quenches: {text}"
    );
    assert!(out.exists());

    let o = crate::common::command(env!("CARGO_BIN_EXE_vesica"))
        .arg("run")
        .arg(&method)
        .arg("-o")
        .arg(dir.path().join("alone.h5"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "a method without a shell is refused"
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("mesh"));
}

/// The benchmark's plan where one HMC trajectory does not fit the budget per replica
/// (pop8+hmc at 500 sweep-equivalents is 62.5 sweeps per replica; 100 leapfrog steps at
/// 0.7 sweeps each are 70): its floor, one sweep and one trajectory, flagged over budget;
/// at 0.5 sweeps per step it fits and is not flagged. Decided by the script's own
/// functions, whatever this machine's measured step cost.
#[test]
fn a_trajectory_longer_than_the_budget_is_the_plans_floor_and_flagged() {
    if !have_python() {
        return;
    }
    let code = r#"
import sys
sys.path.insert(0, sys.argv[1])
import ground_states as gs, ground_states_report as rep
for c in (0.7, 0.5):
    s, t, every = gs.plan_sweeps("pop8+hmc", 500, c)
    r = gs.replicas_of("pop8+hmc")
    row = dict(kind="run", budget=500, replicas=r, trajectories=t * r, step_cost=c)
    print(c, s, t, rep.over_budget(row, gs.HMC["steps"]), r * (s + t * gs.HMC["steps"] * c))
"#;
    let o = crate::common::command("python3")
        .args(["-c", code])
        .arg(Path::new(ROOT).join("lab/scripts"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines,
        ["0.7 1 1 True 568.0", "0.5 12 1 False 496.0"],
        "{out}"
    );
}
