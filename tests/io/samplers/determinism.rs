//! Every sampler resumes bit for bit after SIGKILL and after SIGINT (also on another
//! thread count), and gives the same datasets on 1 and 2 threads.

use super::*;

/// Uninterrupted on 1 thread; killed (SIGKILL) after `kill_at` sweeps and interrupted
/// (SIGINT) after `int_at`, each resumed on 1 thread: the same datasets, bit for bit.
/// (The interrupted runs use 2 threads, so the resume also changes the thread count.)
/// On a loaded machine a signal may land after the end: then it is tried again earlier.
fn resumes_bit_for_bit(name: &str, scene: &Scene, kill_at: u64, int_at: u64) {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene.write(dir.path(), &format!("{name}.toml"));
    let whole = dir.path().join("whole.h5");
    run_with_threads(&scene, &whole, 1);
    for (sig, first) in [("KILL", kill_at), ("INT", int_at)] {
        let out = dir.path().join(format!("{sig}.h5"));
        let mut at = first;
        loop {
            let _ = std::fs::remove_file(&out);
            // A complete run at constant temperature (the ladders) keeps its final
            // checkpoint: left there, it would have the next try signal at once.
            let _ = std::fs::remove_file(checkpoint_of(&out));
            let code = interrupt_after(&scene, &out, at, sig);
            let status = status_of(&out);
            if status == "complete" {
                assert!(at > 100, "{name}: every {sig} landed after the end");
                at /= 2;
                continue;
            }
            if sig == "INT" {
                assert_eq!(code, Some(130), "{name}: SIGINT exits 130");
                assert_eq!(status, "interrupted");
            }
            break;
        }
        let cp = crate::common::checkpoint::decode(&std::fs::read(checkpoint_of(&out)).unwrap())
            .unwrap();
        assert!(
            cp.done >= at && cp.done <= 2000,
            "{name}: resumes from {}",
            cp.done
        );
        run_ok(&["resume", out.to_str().unwrap(), "-q", "--threads", "1"]);
        // Kept by a run at constant temperature (for --extend), removed otherwise.
        assert_eq!(
            checkpoint_of(&out).exists(),
            checkpoint_of(&whole).exists(),
            "{name}"
        );
        assert_same_datasets(&whole, &out, &format!("{name}: after {sig} and resume"));
    }
}

#[test]
fn population_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("population", &population_scene(), 700, 1300);
}

#[test]
fn population_with_hmc_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("population_hmc", &population_hmc_scene(), 400, 900);
}

#[test]
fn anneal_restarts_resume_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("anneal", &anneal_scene(3), 600, 1100);
}

#[test]
fn line_tension_ladder_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("ladder_lt", &line_tension_ladder_scene(), 500, 1200);
}

#[test]
fn theta_c_ladder_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("ladder_tc", &theta_c_ladder_scene(), 900, 300);
}

/// The kills land inside the HMC burn-in (800 sweeps), where dt still adapts, and the
/// adaptation continues across the resume as if never stopped.
#[test]
fn hmc_with_adaptation_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("hmc", &hmc_scene(), 300, 500);
}

/// The kills land between stage ends: the step and the stage's counter at its start
/// come back from the checkpoint.
#[test]
fn step_adaptation_resumes_bit_for_bit() {
    let _s = SERIAL.hold();
    resumes_bit_for_bit("step_adapt", &step_adapt_scene(), 500, 1100);
}

#[test]
fn population_and_ladders_are_independent_of_the_thread_count() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    for (name, scene) in [
        ("population", population_scene()),
        ("ladder_lt", line_tension_ladder_scene()),
        ("ladder_tc", theta_c_ladder_scene()),
        ("hmc", hmc_scene()),
        ("population_hmc", population_hmc_scene()),
        ("step_adapt", step_adapt_scene()),
    ] {
        let scene = scene.write(dir.path(), &format!("{name}.toml"));
        let one = dir.path().join(format!("{name}1.h5"));
        let two = dir.path().join(format!("{name}2.h5"));
        run_with_threads(&scene, &one, 1);
        run_with_threads(&scene, &two, 2);
        assert_same_datasets(&one, &two, &format!("{name}: 1 against 2 threads"));
    }
}
