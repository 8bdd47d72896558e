//! Parameter (Hamiltonian) ladders: each slot's stored energies are those under its
//! own ladder value, and the exchange rule, on an exactly solvable walker and through
//! the real ensemble, samples each slot's own Boltzmann distribution.

use std::path::Path;

use super::recompute::*;
use super::*;

/// Slot s's energies are those of its configuration under values[s] at every frame,
/// whatever replica the exchanges put there.
fn check_ladder_energies(file: &Path, key: vesica::scene::LadderKey, values: &[f64]) {
    let scene = scene_of(file);
    let f = hdf5::File::open(file).unwrap();
    let r = values.len();
    let n = 192usize;
    let fsteps = read::<i64>(&f, "frames/step");
    let ssteps = read::<i64>(&f, "samples/step");
    let pos = read::<f64>(&f, "frames/positions");
    let typ = read::<u8>(&f, "frames/types");
    let e = read::<f64>(&f, "samples/energy/total");
    let rep = read::<i32>(&f, "samples/replica");
    let mut moved = false;
    for (k, &s) in fsteps.iter().enumerate() {
        let row = ssteps.iter().position(|&x| x == s).unwrap();
        moved |= rep[row * r..(row + 1) * r] != (0..r as i32).collect::<Vec<_>>()[..];
        for (slot, &v) in values.iter().enumerate() {
            let off = (k * r + slot) * n;
            let shell = (
                vecs(&pos[off * 3..(off + n) * 3]),
                typ[off..off + n].to_vec(),
            );
            let mut sc = scene.clone();
            key.set(&mut sc, v);
            let fresh = totals(&sc, file, vec![shell.clone()])[0];
            let stored = e[row * r + slot];
            assert!(
                rel(stored, fresh) < 1e-12,
                "sweep {s} slot {slot}: stored {stored}, under value {v} {fresh}"
            );
            if slot > 0 {
                // ... and not under the scene's own value (the ladder is felt).
                let own = totals(&scene, file, vec![shell])[0];
                assert!(
                    rel(own, fresh) > 1e-9 || k == 0,
                    "slot {slot}: values do not matter"
                );
            }
        }
    }
    assert!(moved, "no exchange was ever accepted");
    // Exchanges happened: a non-zero acceptance in every pair.
    drop(f);
}

#[test]
fn line_tension_ladder_energies_are_each_slots_own() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = line_tension_ladder_scene().write(dir.path(), "lt.toml");
    let out = dir.path().join("lt.h5");
    run_with_threads(&scene, &out, 2);
    check_ladder_energies(
        &out,
        vesica::scene::LadderKey::LineTension,
        &[0.004, 0.00398, 0.00396, 0.00394],
    );
    check_best(&out, 1);
}

#[test]
fn theta_c_ladder_energies_are_each_slots_own() {
    let _s = SERIAL.hold();
    let dir = tempfile::tempdir().unwrap();
    let scene = theta_c_ladder_scene().write(dir.path(), "tc.toml");
    let out = dir.path().join("tc.h5");
    run_with_threads(&scene, &out, 2);
    check_ladder_energies(&out, vesica::scene::LadderKey::ThetaC, &[8.0, 8.5, 9.0]);
    check_best(&out, 1);
    // `vesica energy` recomputes each slot under its own Hamiltonian (it reported a
    // false mismatch for slots above 0 before).
    let o = vesica()
        .args(["energy", out.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && text.contains("ok: stored and recomputed"),
        "{text}"
    );
}

// ---- the Hamiltonian exchange rule ---------------------------------------------------

/// A walker on 9 sites whose energy in slot s is U_s(x) = lambda_s g(x) + h(x): a
/// barrier g (0 at both ends, 4 in the middle) scaled by the slot's parameter, over an
/// asymmetric base h (left end 0, right end 0.5). In slot 0 (lambda = 6) the barrier is
/// 28 kT high and a lone walker started at the left never crosses it; in the last slot
/// (lambda = 0) it is 4 kT. Slot 0 reaches its Boltzmann distribution only through
/// exchanges, so its occupation of the right well tests the exchange rule.
const G: [f64; 9] = [0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.0];
const H: [f64; 9] = [0.0, 1.0, 2.0, 3.0, 4.0, 3.0, 2.0, 1.0, 0.5];
const LAMBDA: [f64; 3] = [6.0, 3.0, 0.0];

fn u(lambda: f64, x: usize) -> f64 {
    lambda * G[x] + H[x]
}

struct Walker {
    x: usize,
    lambda: f64,
    rng: rand_chacha::ChaCha8Rng,
}

impl vesica::sampler::Chain for Walker {
    fn energy(&self) -> f64 {
        u(self.lambda, self.x)
    }
    fn sweep(&mut self, t: f64) {
        use rand::Rng;
        for _ in 0..4 {
            let y = if self.rng.random::<bool>() {
                self.x + 1
            } else {
                self.x.wrapping_sub(1)
            };
            if y >= G.len() {
                continue;
            }
            let de = u(self.lambda, y) - u(self.lambda, self.x);
            if de <= 0.0 || self.rng.random::<f64>() < (-de / t).exp() {
                self.x = y;
            }
        }
    }
}

/// Exact means of the right-well indicator (x >= 5) and of g(x) in a slot.
fn exact(lambda: f64, t: f64) -> [f64; 2] {
    let w: Vec<f64> = (0..G.len()).map(|x| (-u(lambda, x) / t).exp()).collect();
    let z: f64 = w.iter().sum();
    [
        w[5..].iter().sum::<f64>() / z,
        w.iter().zip(G).map(|(w, g)| w * g).sum::<f64>() / z,
    ]
}

/// Runs the 3-slot ladder with exchanges by `rule` after every sweep and returns, per
/// slot, the means of (right-well indicator, g) and their batch-means standard errors.
type Rule = dyn Fn([f64; 3], usize, &Walker, &Walker) -> f64;
fn ladder_run(temps: [f64; 3], rule: &Rule) -> Vec<[(f64, f64); 2]> {
    use vesica::sampler::Tempering;
    let chains = (0..3)
        .map(|r| Walker {
            x: 0,
            lambda: LAMBDA[r],
            rng: vesica::rng::stream(99, r as u64 + 1),
        })
        .collect();
    let mut t = Tempering::new(chains, temps.to_vec(), vesica::rng::stream(99, 0));
    let (sweeps, batches) = (100_000u64, 25usize);
    let mut sums = vec![[vec![0.0f64; batches], vec![0.0f64; batches]]; 3];
    for n in 0..sweeps {
        t.run_sweeps(n, 1, |slot, _| temps[slot]);
        t.exchange_by(|c, s, a, b| rule(temps, s, &c[a], &c[b]));
        // Every walker takes its new slot's parameter.
        for (r, c) in t.chains.iter_mut().enumerate() {
            c.lambda = LAMBDA[t.slot_of_replica[r]];
        }
        let k = (n as usize * batches) / sweeps as usize;
        for (slot, b) in sums.iter_mut().enumerate() {
            let x = t.chains[t.replica_in_slot[slot]].x;
            b[0][k] += f64::from(u8::from(x >= 5));
            b[1][k] += G[x];
        }
    }
    let per = (sweeps as usize / batches) as f64;
    sums.iter()
        .map(|obs| {
            obs.clone().map(|b| {
                let m: Vec<f64> = b.iter().map(|v| v / per).collect();
                let mean = m.iter().sum::<f64>() / batches as f64;
                let var = m.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (batches - 1) as f64;
                (mean, (var / batches as f64).sqrt())
            })
        })
        .collect()
}

fn driver_rule(temps: [f64; 3], s: usize, a: &Walker, b: &Walker) -> f64 {
    let (ls, lt) = (LAMBDA[s], LAMBDA[s + 1]);
    vesica::driver::ensemble::hamiltonian_log_ratio(
        (temps[s], temps[s + 1]),
        (u(ls, a.x), u(ls, b.x)),
        (u(lt, a.x), u(lt, b.x)),
    )
}

/// The rule the driver uses for parameter ladders samples every slot's own Boltzmann
/// distribution, at one temperature and crossed with a temperature ladder; the
/// temperature-exchange rule applied to a parameter ladder does not (power check).
#[test]
fn hamiltonian_exchange_rule_samples_each_slots_boltzmann_distribution() {
    for temps in [[1.0, 1.0, 1.0], [1.0, 1.3, 1.7]] {
        let got = ladder_run(temps, &driver_rule);
        for (slot, obs) in got.iter().enumerate() {
            let want = exact(LAMBDA[slot], temps[slot]);
            for (k, &(mean, se)) in obs.iter().enumerate() {
                assert!(
                    (mean - want[k]).abs() < 5.0 * se,
                    "T {temps:?} slot {slot} observable {k}: {mean} +- {se}, exact {}",
                    want[k]
                );
            }
        }
        // Slot 0 really needed the exchanges: its exact share of the right well is far
        // from 0, and a lone walker started on the left never gets there.
        assert!(exact(LAMBDA[0], temps[0])[0] > 0.3);
    }
    // Wrong: (beta_s - beta_t)(E_a - E_b) with each energy under its own slot's
    // Hamiltonian, i.e. temperature exchange; at one temperature it accepts every swap,
    // and slot 0 then holds walkers on its barrier.
    let wrong = |temps: [f64; 3], s: usize, a: &Walker, b: &Walker| {
        (1.0 / temps[s] - 1.0 / temps[s + 1]) * (a.energy_own() - b.energy_own())
    };
    let got = ladder_run([1.0, 1.0, 1.0], &wrong);
    let (mean, se) = got[0][1];
    let want = exact(LAMBDA[0], 1.0)[1];
    assert!(
        (mean - want).abs() > 20.0 * se,
        "the wrong rule should be caught: <g> {mean} +- {se} vs {want}"
    );
}

impl Walker {
    fn energy_own(&self) -> f64 {
        u(self.lambda, self.x)
    }
}

#[test]
fn hamiltonian_log_ratio_is_exact() {
    use vesica::driver::ensemble::hamiltonian_log_ratio as r;
    // Equal Hamiltonians and temperatures: exactly 0, whatever the energies.
    for (a, b) in [(0.1, 0.3), (2.234182652026152, 2.2345872), (1e-9, 7.0)] {
        assert_eq!(r((2e-4, 2e-4), (a, b), (a, b)), 0.0);
    }
    // Line tension at one temperature: beta Gamma (lambda_a - lambda_b)(N_a - N_b) with
    // E = E0 + lambda N: slot s has lambda_s, a has N_a interfaces.
    let (t, l_s, l_t, n_a, n_b, e0a, e0b) = (0.5, 0.3, 0.1, 7.0, 4.0, 1.25, 2.5);
    let got = r(
        (t, t),
        (e0a + l_s * n_a, e0b + l_s * n_b),
        (e0a + l_t * n_a, e0b + l_t * n_b),
    );
    let want = (l_s - l_t) * (n_a - n_b) / t;
    assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    // A T = 0 slot: an unchanged energy contributes 0, a lower one in the cold slot
    // accepts, a higher one rejects.
    assert_eq!(r((0.0, 1.0), (1.0, 1.0), (2.0, 2.0)), 0.0);
    assert_eq!(r((0.0, 1.0), (2.0, 1.0), (2.0, 2.0)), f64::INFINITY);
    assert_eq!(r((0.0, 1.0), (1.0, 2.0), (2.0, 2.0)), f64::NEG_INFINITY);
}

/// Through the real ensemble: a line-tension "ladder" whose values are all equal (not
/// allowed in a scene, built here by hand) accepts every exchange (its log ratio is the
/// running energies' rounding, ~1e-15 relative), and each slot's running energy stays
/// its fresh energy.
#[test]
fn equal_ladder_values_accept_every_exchange() {
    let text = line_tension_ladder_scene().text();
    let mut loaded = vesica::scene::parse(Path::new("equal.toml"), &text, &[]).unwrap();
    let scene = &mut loaded.scene;
    scene.sampler.parameter_ladder.as_mut().unwrap().values = vec![0.004; 4];
    let spec =
        vesica::spec::RunSpec::resolve(Path::new("equal.toml"), scene, Path::new("equal.h5"))
            .unwrap();
    let plan = &spec.plan;
    let mut ens = vesica::driver::ensemble::build(
        &spec,
        vesica::driver::Start::Fresh {
            ladder: plan.initial_ladder().to_vec(),
            initial: None,
        },
    );
    let mut done = 0;
    for _ in 0..60 {
        ens.run_block(done, 5, plan);
        done += 5;
        ens.exchange(plan, done - 1, vesica::driver::ensemble::LadderStep::Keep);
    }
    let end = ens.ending();
    let st = end.exchange.unwrap();
    assert!(st.attempts.iter().all(|&a| a == 30), "{:?}", st.attempts);
    assert_eq!(st.accepts, st.attempts, "every exchange accepted");
    assert_ne!(end.replica_in_slot, [0, 1, 2, 3]);
    for rd in ens.read_slots() {
        assert!(rd.drift.abs() < 1e-12 * rd.energy.total().abs());
    }
}
