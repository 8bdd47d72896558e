//! Statistics of correlated samples for the exact tests: batch-means errors and
//! variance inflation, a chi-square over bins fixed by the exact distribution and
//! corrected for autocorrelation, and its pass threshold.

/// Number of batches for batch-means error estimates.
const BATCHES: usize = 50;

/// Batch-means estimate of the variance inflation 2*tau_int of the mean of `x` (1 for
/// uncorrelated samples), with BATCHES batches (each far longer than any tau here).
fn inflation(x: &[f64]) -> f64 {
    let l = x.len() / BATCHES;
    let x = &x[..l * BATCHES];
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    if var == 0.0 {
        return 1.0;
    }
    let bm: Vec<f64> = x
        .chunks(l)
        .map(|c| c.iter().sum::<f64>() / l as f64)
        .collect();
    let vb = bm.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
    l as f64 * vb / var
}

/// Standard error of the mean of `x` by batch means.
pub(super) fn batch_se(x: &[f64]) -> f64 {
    let l = x.len() / BATCHES;
    let bm: Vec<f64> = x[..l * BATCHES]
        .chunks(l)
        .map(|c| c.iter().sum::<f64>() / l as f64)
        .collect();
    let mean = bm.iter().sum::<f64>() / BATCHES as f64;
    let vb = bm.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (BATCHES - 1) as f64;
    (vb / BATCHES as f64).sqrt()
}

/// Consecutive energy levels pooled so that every bin expects at least this many raw
/// samples (with inflation up to ~100, still >= 5 effective samples per bin).
const MIN_EXPECTED: f64 = 500.0;

/// Bins (sets of levels) from the exact distribution and the sample count only.
fn bins_for(p: &[f64], n: f64) -> Vec<Vec<usize>> {
    let mut bins: Vec<Vec<usize>> = Vec::new();
    let mut cur = Vec::new();
    let mut acc = 0.0;
    for (k, &pk) in p.iter().enumerate() {
        if pk == 0.0 {
            continue;
        }
        cur.push(k);
        acc += pk * n;
        if acc >= MIN_EXPECTED {
            bins.push(std::mem::take(&mut cur));
            acc = 0.0;
        }
    }
    if !cur.is_empty() {
        match bins.last_mut() {
            Some(b) => b.extend(cur),
            None => bins.push(cur),
        }
    }
    bins
}

pub(super) struct Chi2 {
    /// Raw Pearson statistic.
    pub(super) raw: f64,
    pub(super) dof: usize,
    /// Largest inflation 2*tau_int among the bins' indicator series.
    pub(super) g: f64,
}

impl Chi2 {
    /// The statistic corrected for autocorrelation.
    pub(super) fn corrected(&self) -> f64 {
        self.raw / self.g
    }
}

/// Pearson chi-square of `samples` against `p`, over bins fixed by `bins_for(p)`. The
/// inflation g is measured on the bins' indicator series.
pub(super) fn chi2(samples: &[u8], p: &[f64]) -> Chi2 {
    let n = samples.len() as f64;
    let bins = bins_for(p, n);
    let mut bin_of = vec![usize::MAX; p.len()];
    for (b, levels) in bins.iter().enumerate() {
        for &k in levels {
            bin_of[k] = b;
        }
    }
    let mut counts = vec![0.0; bins.len()];
    let mut outside = 0.0;
    for &e in samples {
        match bin_of.get(e as usize) {
            Some(&b) if b != usize::MAX => counts[b] += 1.0,
            _ => outside += 1.0,
        }
    }
    assert_eq!(outside, 0.0, "sampled an energy the model cannot have");
    let mut raw = 0.0;
    for (b, levels) in bins.iter().enumerate() {
        let e = n * levels.iter().map(|&k| p[k]).sum::<f64>();
        raw += (counts[b] - e).powi(2) / e;
    }
    let g = (0..bins.len())
        .map(|b| {
            let ind: Vec<f64> = samples
                .iter()
                .map(|&e| if bin_of[e as usize] == b { 1.0 } else { 0.0 })
                .collect();
            inflation(&ind)
        })
        .fold(1.0, f64::max);
    Chi2 {
        raw,
        dof: bins.len() - 1,
        g,
    }
}

/// (mean sampled energy - exact mean) / batch-means standard error.
pub(super) fn mean_energy_z(samples: &[u8], p: &[f64]) -> f64 {
    let x: Vec<f64> = samples.iter().map(|&e| f64::from(e)).collect();
    let exact: f64 = p.iter().enumerate().map(|(e, q)| e as f64 * q).sum();
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    (mean - exact) / batch_se(&x)
}

/// Bound on |z| of the mean energy (z from batch means, so autocorrelation is included).
pub(super) const Z_MAX: f64 = 5.0;

/// Upper quantile of chi-square(dof) at the standard-normal z (Wilson-Hilferty).
pub(crate) fn chi2_quantile(dof: usize, z: f64) -> f64 {
    let k = dof as f64;
    let h = 2.0 / (9.0 * k);
    k * (1.0 - h + z * h.sqrt()).powi(3)
}

/// Pass threshold for the corrected statistic: the 1 - 3e-7 quantile (z = 5).
pub(super) fn threshold(dof: usize) -> f64 {
    chi2_quantile(dof, 5.0)
}

// The autocorrelation argument. Successive rounds are strongly correlated: at the cold
// end a slot's energy only changes well when a replica that crossed the barrier near the
// hot end is exchanged down, so the bin indicators there have 2*tau_int ~ 50-100 rounds;
// at the hot end ~5. With correlated samples the counts' variances are inflated by each
// bin's 2*tau_int, so X^2 is (roughly) a sum of chi-square(1) terms scaled by those
// factors, each at most g = max over bins. X^2 / g is therefore stochastically no larger
// than chi-square(dof) (conservative; at the hot end, where the slow mode hardly shows in
// the bins, X^2/g comes out well below dof). g is measured per run and per slot by batch
// means (50 batches of 4000 rounds, far longer than tau). The z = 5 quantile leaves room
// for the ~20 % error of g. The test still discriminates: the same samples against the
// NEIGHBOURING slot's exact distribution give X^2/g of several hundred to thousands,
// far above every threshold (asserted below), and gross errors in the exchange rule
// fail by factors of 20 to 3000. Being conservative, the chi-square resolves the cold
// slot's well weights only to about +-0.06; the mean energy, whose batch-means standard
// error includes the autocorrelation exactly (no max over bins), is the sharper check and
// also catches an exponent off by a factor of 0.8.
