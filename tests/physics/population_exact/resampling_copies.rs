//! Resampling exactness of `copies`: exactly R copies, each replica's count the floor or
//! ceiling of its expected number and unbiased over repeated draws, and the two schemes'
//! different joint laws.

use vesica::rng::stream;
use vesica::sampler::population::copies;
use vesica::sampler::Resampling;

#[test]
fn resampling_keeps_r_and_is_unbiased() {
    // Expected copies m_i = R w_i / sum w with assorted fractional parts, a zero weight,
    // one replica owning several copies, and a total R different from the replica count.
    let w = [0.3, 2.45, 0.0, 0.05, 1.0, 0.71, 3.9, 0.12, 0.47, 1.0];
    let draws = 40_000;
    for r in [10usize, 7] {
        let total: f64 = w.iter().sum();
        let m: Vec<f64> = w.iter().map(|x| r as f64 * x / total).collect();
        for how in [Resampling::Systematic, Resampling::Nearest] {
            let mut rng = stream(3, 0);
            let mut sum = vec![0.0; w.len()];
            let mut both_01 = 0usize; // replicas 0 and 1 each above their floor
            for _ in 0..draws {
                let n = copies(&w, r, how, &mut rng);
                assert_eq!(n.iter().sum::<usize>(), r, "{how:?}: not exactly R");
                for i in 0..w.len() {
                    let k = n[i] as f64;
                    assert!(
                        k == m[i].floor() || k == m[i].ceil(),
                        "{how:?}: {k} copies of replica {i} (expected {})",
                        m[i]
                    );
                    sum[i] += k;
                }
                if n[0] as f64 > m[0].floor() && n[1] as f64 > m[1].floor() {
                    both_01 += 1;
                }
            }
            let mut worst: f64 = 0.0;
            for i in 0..w.len() {
                let f = m[i] - m[i].floor();
                // n_i - floor is Bernoulli(frac): its mean has this standard error.
                let se = (f * (1.0 - f) / draws as f64).sqrt();
                let mean = sum[i] / draws as f64;
                assert!(
                    (mean - m[i]).abs() <= 5.0 * se + 1e-12,
                    "{how:?}, R = {r}: replica {i} mean copies {mean} vs {}",
                    m[i]
                );
                worst = worst.max((mean - m[i]).abs() / se.max(1e-300));
            }
            println!(
                "{how:?}, R = {r}: worst |mean - m| = {worst:.2} SE; P(0 and 1 both up) = {:.3}",
                both_01 as f64 / draws as f64
            );
            // Power: plain rounding to the nearest integer would be off by far more.
            let rounding_bias = m.iter().map(|x| (x.round() - x).abs()).fold(0.0, f64::max);
            assert!(rounding_bias > 0.2);
        }
    }
    // Four replicas with m = 0.5 each, R = 2: systematic gives replicas {0, 2} or {1, 3}
    // (pointers u and u + 1), never two neighbours; nearest picks any pair equally
    // often (each pair with probability 1/6 under the random order).
    let w = [1.0; 4];
    let draws = 20_000;
    for how in [Resampling::Systematic, Resampling::Nearest] {
        let mut rng = stream(4, 0);
        let mut adjacent = 0;
        for _ in 0..draws {
            let n = copies(&w, 2, how, &mut rng);
            assert_eq!(n.iter().sum::<usize>(), 2);
            assert!(n.iter().all(|&k| k <= 1));
            if n[0] == 1 && n[1] == 1 {
                adjacent += 1;
            }
        }
        let p = adjacent as f64 / draws as f64;
        println!("{how:?}: P(replicas 0 and 1 both copied) = {p:.4}");
        match how {
            Resampling::Systematic => assert_eq!(adjacent, 0),
            Resampling::Nearest => {
                let se = (1.0 / 6.0 * 5.0 / 6.0 / draws as f64).sqrt();
                assert!((p - 1.0 / 6.0).abs() < 5.0 * se, "{p}");
            }
        }
    }
}
